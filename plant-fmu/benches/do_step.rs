//! One 900 s `fmi2DoStep` of the 3-building paper network through the C
//! API: (a) with the flow requests changed every step (the MPC case: the
//! propagator cache misses), (b) with the inputs unchanged (cache hit).
#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Fmu, Inst};
use criterion::{criterion_group, criterion_main, Criterion};
use plant_fmu::ffi::{fmi2CoSimulation, fmi2Status};

const STEP_S: f64 = 900.0;

fn started(fmu: &Fmu) -> Inst {
    let inst = Inst::new(fmu, fmi2CoSimulation);
    let inputs = [
        ("T_amb", 270.15),
        ("HP.T_supply_set", 343.15),
        ("HP.m_flow_set", 12.0),
        ("A.m_flow_set", 3.0),
        ("B.m_flow_set", 4.0),
        ("C.m_flow_set", 3.0),
    ];
    assert_eq!(inst.set_reals(fmu, &inputs), fmi2Status::fmi2OK);
    inst.initialize();
    inst
}

fn do_step(c: &mut Criterion) {
    let fmu = Fmu::paper();
    let requests = [fmu.vr("A.m_flow_set"), fmu.vr("B.m_flow_set")];

    let inst = started(&fmu);
    let mut t = 0.0;
    let mut k = 0_u32;
    c.bench_function("fmi2DoStep 900 s, inputs changed every step", |b| {
        b.iter(|| {
            k += 1;
            // Alternate between two sets of requests: the cache keeps four
            // propagators, so add a drift that makes every step new.
            let v = 2.0 + f64::from(k % 2) + 1e-6 * f64::from(k);
            let values = [v, 5.0 - v];
            // SAFETY: two value references, two values.
            let s =
                unsafe { plant_fmu::fmi2SetReal(inst.c, requests.as_ptr(), 2, values.as_ptr()) };
            assert_eq!(s, fmi2Status::fmi2OK);
            assert_eq!(inst.do_step(t, STEP_S), fmi2Status::fmi2OK);
            t += STEP_S;
        });
    });

    let inst = started(&fmu);
    let mut t = 0.0;
    c.bench_function("fmi2DoStep 900 s, inputs unchanged", |b| {
        b.iter(|| {
            assert_eq!(inst.do_step(t, STEP_S), fmi2Status::fmi2OK);
            t += STEP_S;
        });
    });
}

criterion_group!(benches, do_step);
criterion_main!(benches);
