//! DMPC and CMPC on real networks (SPEC §7, issue 28): the DESTEST-16
//! graph with every house a paper building (`destest/dmpc-24h`,
//! `cmpc-24h`) and with half of them demand substations drawing the house
//! profile (`mixed-24h`, `mixed-cmpc-24h`), and a generated street of 100
//! buildings under the scarcity of SPEC §6.1 (`scale/street-100-*`),
//! against the centralized optimum step by step (`--cmpc-gap`) and in
//! closed loop.

mod common;

use std::path::Path;

use common::{repo, rows, run_quiet, scenario_copy, summary};

/// What a DMPC run with the oracle gives from the first hour on: the
/// share of the steps within 1 % of CMPC, the mean
/// coordination rounds; and the run's worst discomfort [K h]. `steps` in
/// that window must carry a gap.
fn judged(out: &Path, steps: usize) -> (f64, f64, f64) {
    let window: Vec<(f64, f64)> = rows(&out.join("results.csv"))
        .iter()
        .filter(|r| r["time"] >= 3600.0)
        .filter_map(|r| Some((*r.get("ctrl.cmpc_gap")?, r["ctrl.aladin.rounds"])))
        .collect();
    assert_eq!(window.len(), steps, "steps with a gap");
    let n = window.len() as f64;
    let within = window.iter().filter(|(g, _)| *g <= 0.01).count() as f64 / n;
    let rounds = window.iter().map(|(_, r)| r).sum::<f64>() / n;
    let s = summary(out);
    (
        within,
        rounds,
        s["metrics"]["max_discomfort_k_h"]
            .as_f64()
            .expect("discomfort"),
    )
}

fn worst_discomfort(out: &Path) -> f64 {
    let s = summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    s["metrics"]["max_discomfort_k_h"]
        .as_f64()
        .expect("discomfort")
}

fn run_pair(dmpc: &str, cmpc: &str, steps: usize) -> ((f64, f64, f64), f64) {
    let dir = tempfile::tempdir().expect("temp dir");
    let (d, c) = (dir.path().join("dmpc"), dir.path().join("cmpc"));
    run_quiet(&repo().join(dmpc), &d, &["--cmpc-gap"]);
    run_quiet(&repo().join(cmpc), &c, &[]);
    (judged(&d, steps), worst_discomfort(&c))
}

/// The DESTEST day of paper buildings. From 18:00, when the set-point
/// falls, no water flows for an hour and the coordination fails on those
/// steps (the buildings' local solves stop at their iteration limit in
/// every round); each step after one that failed starts cold, and once the
/// valves open the rounds converge again. Measured: 100 % of the steps
/// within 1 % (5 steps unconverged, 17:45–18:45), 5.1 rounds, a worst
/// discomfort of 16.25 K h against CMPC's 16.2; warm-started from the
/// failed steps instead, the coordination failed until midnight (36.4 K
/// h). CMPC's own second starts (the t = 0
/// guess, then every valve closed) keep its worst discomfort at 16.2 K h
/// (21.1 with the t = 0 guess alone, 34.9 without).
#[test]
fn dmpc_on_the_destest_houses_matches_the_centralized_optimum() {
    let cmpc_worst = meets_the_criteria(
        "scenarios/destest/dmpc-24h.json",
        "scenarios/destest/cmpc-24h.json",
        92,
    );
    assert!(
        cmpc_worst < 18.0,
        "CMPC's worst discomfort {cmpc_worst} K h"
    );
}

/// Half houses, half demands, under ALADIN with proximal weights of 1e6
/// (the scenario's).
#[test]
fn dmpc_on_half_houses_half_demands_matches_the_centralized_optimum() {
    // Measured: 98.9 % of the steps, 4.4 rounds, 12.80 against 17.47 K h.
    meets_the_criteria(
        "scenarios/destest/mixed-24h.json",
        "scenarios/destest/mixed-cmpc-24h.json",
        92,
    );
}

/// Issue 28's criteria: from the first hour on, ≥ 95 % of the steps within
/// 1 % of CMPC from the same state, ≤ 10 rounds on average, and a worst
/// discomfort within 5 % of CMPC's own closed loop; CMPC's worst
/// discomfort.
fn meets_the_criteria(dmpc: &str, cmpc: &str, steps: usize) -> f64 {
    let ((within, rounds, worst), cmpc_worst) = run_pair(dmpc, cmpc, steps);
    eprintln!("{dmpc}: {within} within 1 %, {rounds} rounds, {worst} against {cmpc_worst} K h");
    assert!(within >= 0.95, "{within} of the steps within 1 %");
    assert!(rounds <= 10.0, "{rounds} rounds");
    assert!(
        worst <= 1.05 * cmpc_worst,
        "DMPC's worst discomfort {worst} K h against CMPC's {cmpc_worst}"
    );
    cmpc_worst
}

#[test]
fn dmpc_on_a_generated_street_of_100_buildings_matches_the_centralized_optimum() {
    // Measured: every step, 3.5 rounds, 15.95 against 15.95 K h.
    meets_the_criteria(
        "scenarios/scale/street-100-dmpc-10h.json",
        "scenarios/scale/street-100-cmpc-10h.json",
        36,
    );
}

/// The street of 300 (depth 23) under ALADIN with proximal weights of 1e6
/// (the scenario's): with the default 1e5 its rounds diverge from step 0.
#[test]
fn dmpc_on_a_generated_street_of_300_buildings_matches_the_centralized_optimum() {
    // Measured: every step, 3.1 rounds, 15.530 against 15.532 K h.
    meets_the_criteria(
        "scenarios/scale/street-300-dmpc-10h.json",
        "scenarios/scale/street-300-cmpc-10h.json",
        36,
    );
}

#[test]
fn decmpc_controls_the_destest_houses_each_alone() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = scenario_copy(dir.path(), "scenarios/destest/dmpc-24h.json", |s| {
        s["duration_s"] = 7200.into();
        s["controller"] = serde_json::json!({ "kind": "decmpc" });
        s["output"]["plots"] = false.into();
    });
    let out = dir.path().join("out");
    run_quiet(&scenario, &out, &[]);
    let s = summary(&out);
    assert_eq!(s["status"], "completed", "{s}");
    assert_eq!(s["controller_health"]["failed"], 0, "{s}");
    let rows = rows(&out.join("results.csv"));
    // Every house, below its set-point, asks for flow; the producer pumps
    // what they draw up to its limit (7.4 kg/s, scarce for these
    // buildings: the plant allocates it in pre-order, SPEC §7.2) and
    // every kilogram reaches a house.
    let last = &rows[rows.len() - 2];
    for b in 1..=16 {
        let asked = last[&format!("SimpleDistrict_{b}.m_flow_set")];
        assert!(asked > 0.0, "SimpleDistrict_{b} asks {asked} kg/s");
    }
    let drawn: f64 = (1..=16)
        .map(|b| last[&format!("SimpleDistrict_{b}.m_U")])
        .sum();
    let pumped = last["HP.m_flow"];
    assert!(
        (pumped - drawn).abs() < 1e-6 * pumped,
        "{pumped} pumped, {drawn} drawn"
    );
    assert!(pumped > 7.0, "{pumped} kg/s");
}
