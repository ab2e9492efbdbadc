//! DMPC at scale (SPEC §6.3, §6.4) under the default coordination
//! (ALADIN): the scale scenarios `line-10` and `line-30` (10 h, SPEC §6.1)
//! and the trees `tree-7` and `tree-40` with the CMPC oracle of every step
//! (`--cmpc-gap`), `line-10` and `line-30` on one and on two threads, byte
//! for byte, and their closed loops against CMPC's.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

mod common;
use common::{repo, run_quiet};

/// Runs a scenario (`scenarios/<name>.json`) with the oracle on `threads`
/// threads into `out`.
fn run(name: &str, threads: usize, out: &Path) {
    let scenario = repo().join(format!("scenarios/{name}.json"));
    let threads = threads.to_string();
    run_quiet(&scenario, out, &["--cmpc-gap", "--threads", &threads]);
}

/// The figures of issue 11 from a run's outputs, over the steps from 1 h on
/// (the last row, t_N, has no decision).
struct Figures {
    within_one_percent: f64,
    mean_rounds: f64,
    max_rounds: f64,
    method: String,
}

fn figures(out: &Path) -> Figures {
    let mut reader = csv::Reader::from_path(out.join("results.csv")).expect("results.csv");
    let header = reader.headers().expect("header").clone();
    let mut cols: HashMap<String, Vec<f64>> =
        header.iter().map(|h| (h.to_owned(), Vec::new())).collect();
    for row in reader.records() {
        for (h, v) in header.iter().zip(row.expect("row").iter()) {
            cols.get_mut(h)
                .expect("column")
                .push(v.parse().unwrap_or(f64::NAN));
        }
    }
    let n = cols["time"].len() - 1;
    let all_rounds = &cols["ctrl.aladin.rounds"][..n];
    let late: Vec<usize> = (0..n).filter(|&k| cols["time"][k] >= 3600.0).collect();
    let gaps: Vec<f64> = late.iter().map(|&k| cols["ctrl.cmpc_gap"][k]).collect();
    assert!(gaps.iter().all(|g| g.is_finite()), "{gaps:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    Figures {
        within_one_percent: gaps.iter().filter(|g| **g <= 0.01).count() as f64 / gaps.len() as f64,
        mean_rounds: late.iter().map(|&k| all_rounds[k]).sum::<f64>() / late.len() as f64,
        max_rounds: all_rounds.iter().copied().fold(0.0, f64::max),
        method: summary["coordination"]["method"]
            .as_str()
            .unwrap_or("")
            .to_owned(),
    }
}

/// What SPEC §6.3 asks of the coordination at every N: within 1 % of the
/// centralized optimum on 95 % of the steps after the first hour, no step
/// ending at the limit of 30 rounds and at most `mean_rounds` on average
/// after the first hour (issue 11: 10; measured 3.8 at N = 10 and at
/// N = 30). (With σ lowered only after a round that cut the level by 4,
/// the trees' worst steps crept to the limit.)
fn check(name: &str, f: &Figures, mean_rounds: f64) {
    eprintln!(
        "{name}: within 1 % of CMPC on {:.1} % of the steps after 1 h, mean rounds {:.2}, most {}",
        100.0 * f.within_one_percent,
        f.mean_rounds,
        f.max_rounds
    );
    assert_eq!(f.method, "aladin", "{name}: the default coordination");
    assert!(
        f.within_one_percent >= 0.95,
        "{name}: within 1 % of CMPC on {} of the steps",
        f.within_one_percent
    );
    assert!(f.max_rounds < 30.0, "{name}: {} rounds", f.max_rounds);
    assert!(
        f.mean_rounds <= mean_rounds,
        "{name}: mean {} rounds",
        f.mean_rounds
    );
}

/// Runs `name` on one thread and on two into `dir`, checks that
/// `results.csv` and `coordination.csv` are the same byte for byte, and
/// returns the one-thread run's folder.
fn on_one_and_two_threads(name: &str, dir: &Path) -> std::path::PathBuf {
    let (one, two) = (dir.join("one"), dir.join("two"));
    run(name, 1, &one);
    run(name, 2, &two);
    for file in ["results.csv", "coordination.csv"] {
        let read = |dir: &Path| fs::read(dir.join(file)).expect("an output");
        assert!(
            read(&one) == read(&two),
            "{name}: {file} differs between --threads 1 and --threads 2"
        );
    }
    one
}

#[test]
fn line_10_reaches_the_centralized_optimum_on_any_thread_count() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let one = on_one_and_two_threads("scale/line-10", tmp.path());
    check("line-10", &figures(&one), 10.0);

    as_good_as_cmpc("scale/cmpc-line-10", &one, tmp.path());
}

/// Closed loop: the worst building's discomfort of the DMPC run in `dmpc`
/// within 5 % of the CMPC run of the same scenario (`scenarios/<cmpc>.json`,
/// run into `dir`); returns the DMPC run's summary.
fn as_good_as_cmpc(cmpc_name: &str, dmpc: &Path, dir: &Path) -> serde_json::Value {
    let name = cmpc_name;
    let cmpc = dir.join("cmpc");
    run_quiet(
        &repo().join(format!("scenarios/{cmpc_name}.json")),
        &cmpc,
        &[],
    );
    let summary = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json")
    };
    let worst = |s: &serde_json::Value| {
        s["metrics"]["max_discomfort_k_h"]
            .as_f64()
            .expect("discomfort")
    };
    let (dmpc, centralized) = (summary(dmpc), summary(&cmpc));
    let (dmpc_worst, cmpc_worst) = (worst(&dmpc), worst(&centralized));
    eprintln!("{name}: worst discomfort DMPC {dmpc_worst} K h, CMPC {cmpc_worst} K h");
    assert!(
        dmpc_worst <= 1.05 * cmpc_worst,
        "{name}: worst discomfort DMPC {dmpc_worst} K h, CMPC {cmpc_worst} K h"
    );
    dmpc
}

#[test]
fn line_30_reaches_the_centralized_optimum_on_any_thread_count() {
    // From 24 buildings on, the coupled step's two halves run on threads.
    let tmp = tempfile::tempdir().expect("temp dir");
    let one = on_one_and_two_threads("scale/line-30", tmp.path());
    check("line-30", &figures(&one), 10.0);
    as_good_as_cmpc("scale/cmpc-line-30", &one, tmp.path());
}

/// A tree DMPC run against its CMPC run, and no building starving: every
/// branch's largest fall below its initial temperature (reported per
/// branch in `summary.json`) under `fall_k`.
fn tree(name: &str, cmpc: &str, mean_rounds: f64, fall_k: f64) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("dmpc");
    run(name, 2, &out);
    check(name, &figures(&out), mean_rounds);
    let summary = as_good_as_cmpc(cmpc, &out, tmp.path());
    let branches = summary["metrics"]["branches"]
        .as_array()
        .expect("a tree's summary reports its branches");
    assert!(!branches.is_empty());
    for b in branches {
        let fall = b["max_fall_below_initial_k"].as_f64().expect("fall");
        eprintln!("{name}: branch {} falls at most {fall} K", b["root"]);
        assert!(fall < fall_k, "{name}: branch {b}");
    }
}

#[test]
fn tree_7_reaches_the_centralized_optimum() {
    // Measured: 100 % within 1 %, 4.1 rounds (13 at most), largest fall 0.30 K.
    tree("tree/dmpc-10h", "tree/cmpc-10h", 10.0, 1.0);
}

#[test]
fn tree_40_reaches_the_centralized_optimum() {
    // Measured: 100 % within 1 %, 5.3 rounds (23 at most), largest fall 0.38 K.
    tree("tree/dmpc-40-10h", "tree/cmpc-40-10h", 10.0, 1.0);
}
