//! The building NMPC on problems recorded from `dhn run
//! scenarios/paper/decmpc-10h.json --dump-instances` (SPEC §5.2): SQP
//! reaches its KKT tolerance on every one, and the plan respects its bounds,
//! with its QPs on Clarabel or on the dense interior point alike.

use controller::nmpc::{QpSolver, Sqp, Termination};
use controller::BuildingInstance;

fn recorded() -> Vec<(String, BuildingInstance)> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/instances");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("instances folder")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("readable");
            let inst = serde_json::from_str(&text).expect("an instance");
            (p.display().to_string(), inst)
        })
        .collect()
}

#[test]
fn sqp_reaches_its_kkt_tolerance_on_every_recorded_instance() {
    let instances = recorded();
    assert!(instances.len() >= 18, "{} instances", instances.len());
    for (name, inst) in instances {
        // Cold and warm starts alike.
        for guess in [None, inst.initial_guess.clone()] {
            let mut problem = inst.clone();
            problem.initial_guess = guess;
            let sol = problem.solve(&mut Sqp::new()).expect("valid instance");
            assert_eq!(sol.sqp.termination, Termination::Converged, "{name}");
            assert!(
                sol.sqp.violation < 1e-6,
                "{name}: dynamics off by {}",
                sol.sqp.violation
            );
            for f in &sol.flows_kg_s {
                assert!(
                    (0.0..=sol.max_flow_kg_s + 1e-9).contains(f),
                    "{name}: flow {f} outside [0, {}]",
                    sol.max_flow_kg_s
                );
            }
        }
    }
}

#[test]
fn a_replayed_instance_gives_the_plan_of_the_run() {
    // Solving twice with fresh solvers is bit-identical: a dumped problem
    // can be replayed exactly.
    let (name, inst) = recorded().remove(3);
    let a = inst.solve(&mut Sqp::new()).expect("solves");
    let b = inst.solve(&mut Sqp::new()).expect("solves");
    assert_eq!(a.sqp.z, b.sqp.z, "{name}");
}

#[test]
fn the_dense_qp_solver_reaches_clarabels_plans_on_every_recorded_instance() {
    let mut dense_iterations = 0;
    let mut clarabel_iterations = 0;
    for (name, inst) in recorded() {
        let clarabel = inst.solve(&mut Sqp::new()).expect("valid instance");
        let mut dense = inst.clone();
        dense.tuning.sqp.qp_solver = QpSolver::Dense;
        let dense = dense.solve(&mut Sqp::new()).expect("valid instance");
        assert_eq!(dense.sqp.termination, Termination::Converged, "{name}");
        // The same KKT point to the SQP's tolerance (1e-6 relative): the
        // plans' temperatures [K] and flows [kg/s] within 1e-5 (they agree to
        // about 1e-7).
        for (i, (a, b)) in dense.sqp.z.iter().zip(&clarabel.sqp.z).enumerate() {
            assert!((a - b).abs() < 1e-5, "{name}: z[{i}] {a} against {b}");
        }
        let cost = (dense.sqp.cost - clarabel.sqp.cost).abs();
        assert!(
            cost <= 1e-6 * (1.0 + clarabel.sqp.cost.abs()),
            "{name}: cost off by {cost}"
        );
        dense_iterations += dense.sqp.qp_iterations;
        clarabel_iterations += clarabel.sqp.qp_iterations;
    }
    // About as many interior-point iterations as Clarabel's (each far cheaper).
    assert!(
        dense_iterations < 2 * clarabel_iterations,
        "{dense_iterations} against {clarabel_iterations}"
    );
}
