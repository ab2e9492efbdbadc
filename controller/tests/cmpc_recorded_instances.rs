//! CMPC problems recorded along the paper's scenarios under CMPC
//! (`scenarios/paper/cmpc-24h.json` and `dmpc-10h` run as CMPC, every 8th
//! step, written by `dhn run --dump-instances`): the interior-point method
//! reaches the optimum the condensed SQP reaches from the same start.
//!
//! `tests/data/cmpc/references.json` holds the condensed SQP's converged
//! cost of every instance (method `sqp`, layout `condensed`, up to 1000
//! iterations: it converges linearly on these problems, 16 to 295
//! iterations); the fastest of them are re-solved here to keep the
//! references honest.

use std::collections::BTreeMap;
use std::path::PathBuf;

use controller::nmpc::{NlpMethod, QpLayout, Sqp, SqpSettings, Termination};
use controller::CmpcInstance;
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
