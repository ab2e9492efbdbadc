//! One coordination round of the paper's three-building network, for each
//! method: an ADMM iteration (SPEC §3.3: three warm-started subproblem
//! solves in Gauss–Seidel order and the multiplier update) and an ALADIN
//! round (SPEC §6.3: the local solves, the sensitivities and the coupled
//! step's sweeps), from the state recorded after four closed-loop steps of
//! the scarcity scenario (SPEC §5.3).
//!
//! Each measured round continues from the previous one's plans and
//! multipliers (near the step's converged point), so it is the cost of a
//! late round; early rounds of a step take more SQP steps.
// A benchmark binary has no API; `criterion_group!` defines an undocumented
// `pub fn benches` that no doc comment can reach.
#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;
use common::measure;

use controller::dmpc::{AdmmSettings, AladinSettings, Coordination};
use controller::{Controller, Dmpc, DmpcTuning, Profile};
use criterion::{criterion_group, criterion_main, Criterion};
use models::{Inputs, Network, Plant, Segment, Stepper};

const C: f64 = 273.15;

fn recorded(coordination: Coordination) -> Dmpc {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/networks/paper-3.json"
    );
    let network = Network::from_file(path.as_ref()).expect("paper network");
    let plant = Plant::new(network.clone()).expect("plant");
    let l = plant.layout();
    let mut x = plant.uniform_state(C + 50.0, C + 16.0);
    for (i, t) in [15.0, 16.0, 17.0].iter().enumerate() {
        x[l.at(i, Segment::Building)] = C + t;
        x[l.at(i, Segment::R)] = C + 30.0;
    }
    x[l.bypass(0)] = C + 30.0;
    let mut ctrl = Dmpc::new(
        network,
        900.0,
        Profile::constant(C - 5.0),
        vec![Profile::constant(C + 18.0); 3],
        DmpcTuning {
            coordination,
            ..DmpcTuning::default()
        },
        (C + 50.0, 15.0),
    )
    .expect("controller");
    let mut applied = Inputs {
        ambient_temp_k: C - 5.0,
        supply_temp_set_k: C + 50.0,
        producer_flow_set_kg_s: 15.0,
        flow_requests_kg_s: vec![0.0; 3],
        bypass_flow_sets_kg_s: vec![0.0],
    };
    let mut stepper = Stepper::new();
    for k in 0..5 {
        let m = measure(&plant, &x, &applied, k as f64 * 900.0);
        let d = ctrl.decide(&m).expect("decision");
        applied.supply_temp_set_k = d.supply_temp_set_k;
        applied.producer_flow_set_kg_s = d.producer_flow_set_kg_s;
        applied.flow_requests_kg_s = d.flow_requests_kg_s;
        if k < 4 {
            stepper.step(&plant, &mut x, &applied, 900.0).expect("step");
        }
    }
    ctrl
}

fn bench_round(c: &mut Criterion) {
    for (name, coordination) in [
        ("admm", Coordination::Admm(AdmmSettings::default())),
        ("aladin", Coordination::Aladin(AladinSettings::default())),
    ] {
        let mut ctrl = recorded(coordination);
        c.bench_function(&format!("{name} round, 3 buildings (warm)"), |b| {
            b.iter(|| ctrl.extra_round().expect("round"))
        });
        let report = ctrl.extra_round().expect("round");
        eprintln!(
            "{name}: last round {:?}, SQP iterations per building {:?}",
            report.rounds.last(),
            report.work.sqp_iterations
        );
    }
}

criterion_group!(benches, bench_round);
criterion_main!(benches);
