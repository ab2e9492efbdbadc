//! The building NMPC on problems recorded from `dhn run
//! scenarios/paper/decmpc-10h.json --dump-instances` (SPEC §5.2): SQP
//! reaches its KKT tolerance on every one, and the plan respects its bounds.

use controller::nmpc::{Sqp, Termination};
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
