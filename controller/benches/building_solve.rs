//! One warm-started DecMPC building solve (SPEC §3.2), the paper's
//! building A in the scarcity scenario after one step, with its QPs on
//! Clarabel (DecMPC's default) and on the dense interior point (ALADIN's
//! local steps' default).
// A benchmark binary has no API; `criterion_group!` defines an undocumented
// `pub fn benches` that no doc comment can reach.
#![allow(missing_docs)]

use controller::nmpc::{QpSolver, Sqp};
use controller::{BuildingInstance, DecMpcTuning};
use criterion::{criterion_group, criterion_main, Criterion};
use models::Network;

fn instance() -> BuildingInstance {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/networks/paper-3.json"
    );
    let network = Network::from_file(path.as_ref()).expect("paper network");
    BuildingInstance {
        water: network.water,
        building: network.buildings[0].clone(),
        sample_time_s: 900.0,
        measured_k: [344.0, 330.0, 288.4, 330.0],
        supply_temp_k: 345.0,
        ambient_k: vec![268.15; 5],
        setpoint_k: vec![291.15; 4],
        tuning: DecMpcTuning::default(),
        initial_guess: None,
    }
}

fn bench_solve(c: &mut Criterion) {
    let mut cold = instance();
    let mut sqp = Sqp::new();
    let first = cold.solve(&mut sqp).expect("solves");
    // The warm start: the previous plan shifted by one step, the state moved.
    let z = &first.sqp.z;
    let mut guess: Vec<f64> = z[4..16].to_vec();
    guess.extend_from_slice(&z[12..16]);
    guess.extend_from_slice(&z[17..20]);
    guess.push(z[19]);
    cold.measured_k = [z[0], z[1], z[2], z[3]];
    cold.initial_guess = Some(guess);
    for (name, solver) in [("clarabel", QpSolver::Clarabel), ("dense", QpSolver::Dense)] {
        let mut warm = cold.clone();
        warm.tuning.sqp.qp_solver = solver;
        let mut sqp = Sqp::new();
        c.bench_function(&format!("decmpc building solve (warm, {name} QPs)"), |b| {
            b.iter(|| warm.solve(&mut sqp).expect("solves"))
        });
        let result = warm.solve(&mut sqp).expect("solves");
        eprintln!(
            "warm solve, {name} QPs: {:?} after {} SQP iterations, {} QP iterations",
            result.sqp.termination, result.sqp.iterations, result.sqp.qp_iterations
        );
    }
}

criterion_group!(benches, bench_solve);
criterion_main!(benches);
