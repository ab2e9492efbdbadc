//! One warm CMPC step (SPEC §6.2) at N = 3, 10, 30, 100 buildings: the
//! centralized problem recorded at t = 8 h 45 min of the scarcity scenario
//! (`dmpc-10h` as CMPC for N = 3, `scenarios/scale/cmpc-line-N.json`
//! otherwise, written by `dhn run --dump-instances`), solved by a solver
//! that has just solved the previous step (its multipliers warm), as in a
//! closed-loop run. Only the second solve is timed.
// criterion_group! generates a public function that cannot carry a doc
// comment.
#![allow(missing_docs)]

use std::time::{Duration, Instant};

use controller::nmpc::Sqp;
use controller::CmpcInstance;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

fn instance(buildings: usize, step: usize) -> CmpcInstance {
    let path = format!(
        "{}/benches/data/cmpc-{buildings}-step-{step}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("a recorded instance");
    serde_json::from_str(&text).expect("a valid instance")
}

fn cmpc_solve(c: &mut Criterion) {
    let mut group = c.benchmark_group("cmpc_solve");
    group.sample_size(10);
    for n in [3usize, 10, 30, 100] {
        let (previous, current) = (instance(n, 34), instance(n, 35));
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let mut sqp = Sqp::new();
                    previous.solve(&mut sqp).expect("solves");
                    let clock = Instant::now();
                    let solved = current.solve(&mut sqp).expect("solves");
                    total += clock.elapsed();
                    assert!(solved.sqp.termination.is_converged());
                }
                total
            });
        });
    }
    group.finish();
}

criterion_group!(benches, cmpc_solve);
criterion_main!(benches);
