//! CMPC problems recorded along the paper's scenarios under CMPC
//! (`scenarios/paper/cmpc-24h.json` and `dmpc-10h` run as CMPC, every 8th
//! step, written by `dhn run --dump-instances`): the interior-point method
//! reaches the optimum the condensed SQP reaches from the same start.
//!
//! `destest-16-step-00068.json` is `destest/cmpc-24h` at 17:00, where the
//! shifted plan is a trap (below).
//!
//! `tests/data/cmpc/references.json` holds the condensed SQP's converged
//! cost of every instance (method `sqp`, layout `condensed`, up to 1000
//! iterations: it converges linearly on these problems, 16 to 295
//! iterations); the fastest of them are re-solved here to keep the
//! references honest.

use std::collections::BTreeMap;
use std::path::PathBuf;

use controller::nmpc::{NlpMethod, QpLayout, Sqp, SqpSettings, Termination};
use controller::{CentralizedProblem, CmpcInstance};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
struct Reference {
    cost: f64,
    sqp_iterations: usize,
}

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/cmpc")
}

fn references() -> BTreeMap<String, Reference> {
    let text = std::fs::read_to_string(data().join("references.json")).expect("references");
    serde_json::from_str(&text).expect("valid references")
}

fn instance(name: &str) -> CmpcInstance {
    let text = std::fs::read_to_string(data().join(name)).expect("instance");
    serde_json::from_str(&text).expect("valid instance")
}

/// Solves `name` with `settings` and returns its relative gap to the
/// reference cost; the solve must converge.
fn gap(name: &str, reference: &Reference, settings: impl Fn(&SqpSettings) -> SqpSettings) -> f64 {
    let inst = instance(name);
    let solved = inst
        .solve_with(&mut Sqp::new(), &settings(&inst.tuning.sqp))
        .expect("a valid instance");
    assert_eq!(solved.sqp.termination, Termination::Converged, "{name}");
    (solved.sqp.cost - reference.cost) / reference.cost.abs()
}

#[test]
fn the_interior_point_method_reaches_the_condensed_sqp_optimum() {
    let refs = references();
    assert!(refs.len() >= 15, "{} references", refs.len());
    for (name, reference) in &refs {
        let gap = gap(name, reference, |s| SqpSettings {
            method: NlpMethod::InteriorPoint,
            ..*s
        });
        assert!(gap.abs() <= 1e-6, "{name}: relative gap {gap}");
    }
}

#[test]
fn the_condensed_sqp_still_reaches_its_recorded_optimum() {
    let refs = references();
    let mut fast: Vec<(&String, &Reference)> = refs.iter().collect();
    fast.sort_by_key(|(_, r)| r.sqp_iterations);
    for (name, reference) in fast.into_iter().take(3) {
        let gap = gap(name, reference, |s| SqpSettings {
            method: NlpMethod::Sqp,
            qp_layout: QpLayout::Condensed,
            max_iterations: 1000,
            ..*s
        });
        assert!(gap.abs() <= 1e-9, "{name}: relative gap {gap}");
    }
}

/// DESTEST-16's houses at 17:00, an hour before the set-point falls from
/// 23 to 18 °C: from the shifted plan (water flowing) the interior point
/// stops at its line search, at a cost of 6.07e7, with no gradient toward
/// closing the valves; every valve closed, the second starts' last, leads
/// to 3.66e7. What CMPC's `second_start` and the `--cmpc-gap` oracle use.
#[test]
fn the_second_starts_leave_the_trap_of_flowing_water() {
    let inst = instance("destest-16-step-00068.json");
    let first = inst.solve(&mut Sqp::new()).expect("a valid instance");
    assert_ne!(first.sqp.termination, Termination::Converged);
    let problem = CentralizedProblem::new(&inst.network, inst.sample_time_s, inst.tuning)
        .expect("a valid problem");
    let best = problem
        .solve_from_starts(&inst.locals, &inst.start, &inst.tuning.sqp)
        .expect("a valid instance");
    assert!(best.sqp.is_usable(), "{:?}", best.sqp.termination);
    assert!(
        best.sqp.cost < 0.7 * first.sqp.cost,
        "{} against {} from the shifted plan",
        best.sqp.cost,
        first.sqp.cost
    );
}
