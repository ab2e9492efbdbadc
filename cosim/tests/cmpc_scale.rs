//! CMPC at scale (SPEC §6.2): the centralized problem of `line-10` under
//! scarcity, solved by the interior-point method with the sweep along the
//! buildings, ends `Converged` on at least 95 % of the steps of the 10 h
//! scale scenario, through the plant FMU.

use std::fs;

use cosim::RunOptions;

mod common;
use common::repo;

/// The `ctrl.status` column of a run's `results.csv` (the last row has
/// none: no decision at the final time).
fn statuses(results: &str) -> Vec<f64> {
    let mut lines = results.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "ctrl.status")
        .expect("a ctrl.status column");
    lines
        .filter_map(|l| l.split(',').nth(col).and_then(|v| v.parse().ok()))
        .collect()
}

#[test]
fn cmpc_converges_on_almost_every_step_of_line_10() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let options = RunOptions {
        quiet: true,
        ..RunOptions::default()
    };
    let scenario = repo().join("scenarios/scale/cmpc-line-10.json");
    cosim::run_scenario(&scenario, tmp.path(), &options).expect("the run completes");
    let results = fs::read_to_string(tmp.path().join("results.csv")).expect("results");
    let status = statuses(&results);
    assert_eq!(status.len(), 40);
    let converged = status.iter().filter(|s| **s == 0.0).count();
    assert!(
        converged * 100 >= 95 * status.len(),
        "{converged} of {} steps converged: {status:?}",
        status.len()
    );
    // The closed loop shares the scarce flow: nobody starves (SPEC §6.1's
    // reference: worst discomfort ≈ 10 K h, largest fall < 1 K).
    let summary: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(tmp.path().join("summary.json")).expect("summary"),
    )
    .expect("JSON");
    let metrics = &summary["metrics"];
    let fall = metrics["max_fall_below_initial_k"]
        .as_f64()
        .expect("largest fall");
    let worst = metrics["max_discomfort_k_h"]
        .as_f64()
        .expect("worst discomfort");
    assert!(fall < 1.5, "largest fall {fall} K");
    assert!(worst < 15.0, "worst discomfort {worst} K h");
}
