//! The paper's claims for DMPC (SPEC §5.1, §5.3; issue "DMPC with ADMM and
//! its centralized oracle"), checked on the runs themselves: the 24 h run
//! through its golden `results.csv` (which `golden.rs` proves equal to a
//! fresh run), the 10 h runs of DMPC and DecMPC through `dhn run`.

use std::collections::HashMap;
use std::path::Path;

mod common;
use common::{dhn, repo, text};

/// `results.csv` as named columns (empty cells as NaN).
fn columns(path: &Path) -> HashMap<String, Vec<f64>> {
    let mut reader = csv::Reader::from_path(path).expect("results.csv");
    let header = reader.headers().expect("header").clone();
    let mut cols: HashMap<String, Vec<f64>> =
        header.iter().map(|h| (h.to_owned(), Vec::new())).collect();
    for row in reader.records() {
        let row = row.expect("row");
        for (h, v) in header.iter().zip(row.iter()) {
            cols.get_mut(h)
                .expect("column")
                .push(v.parse().unwrap_or(f64::NAN));
        }
    }
    cols
}

/// Runs a paper scenario into a temporary directory and returns it.
fn run(name: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = repo().join(format!("scenarios/paper/{name}.json"));
    let out = dhn(&[
        "run",
        scenario.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
        "--quiet",
    ]);
    assert!(out.status.success(), "{name}: {}", text(&out.stderr));
    dir
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    serde_json::from_str(&text).expect("json")
}

/// Share of steps from t ≥ 1 h whose ADMM stopped before i_max, and the
/// mean iterations over them.
fn admm_after_first_hour(c: &HashMap<String, Vec<f64>>) -> (f64, f64) {
    let n = c["time"].len() - 1;
    let late: Vec<usize> = (0..n).filter(|&k| c["time"][k] >= 3600.0).collect();
    let stopped = late
        .iter()
        .filter(|&&k| c["ctrl.admm.converged"][k] == 1.0)
        .count() as f64
        / late.len() as f64;
    let mean = late
        .iter()
        .map(|&k| c["ctrl.admm.iterations"][k])
        .sum::<f64>()
        / late.len() as f64;
    (stopped, mean)
}

#[test]
fn dmpc_24h_anticipates_tracks_and_converges() {
    let c = columns(&repo().join("tests/golden/dmpc-24h/results.csv"));
    let time_h: Vec<f64> = c["time"].iter().map(|t| t / 3600.0).collect();
    let heat: Vec<f64> = (0..time_h.len())
        .map(|k| {
            ["A", "B", "C"]
                .iter()
                .map(|b| c[&format!("{b}.Q_b")][k])
                .sum()
        })
        .collect();
    let at = |h: f64| {
        time_h
            .iter()
            .position(|t| (t - h).abs() < 1e-9)
            .expect("a communication point")
    };
    // Anticipation: the heat to the buildings rises before 06:00 and falls
    // before 18:00.
    let night_low = heat[at(3.0)..=at(4.5)]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    assert!(
        heat[at(5.75)] > night_low * 1.1,
        "no rise before 06:00: {heat:?}"
    );
    assert!(
        heat[at(17.75)] < heat[at(17.0)] * 0.8,
        "no fall before 18:00: {heat:?}"
    );
    // Tracking bands: within 0.5 K of the set-point.
    for (from, to) in [(3.0, 5.5), (10.0, 17.0), (22.0, 24.0)] {
        for k in at(from)..=at(to) {
            let set = if (6.0..18.0).contains(&time_h[k]) {
                23.0
            } else {
                18.0
            };
            for b in ["A", "B", "C"] {
                let tb = c[&format!("{b}.T_b")][k] - 273.15;
                assert!((tb - set).abs() <= 0.5, "{b} at {} h: {tb} °C", time_h[k]);
            }
        }
    }
    let (stopped, mean) = admm_after_first_hour(&c);
    assert!(stopped >= 0.85, "ADMM stopped before i_max on {stopped}");
    assert!(mean <= 18.0, "mean ADMM iterations {mean}");
}

#[test]
fn dmpc_10h_shares_the_flow_and_is_fairer_than_decmpc() {
    let dmpc = run("dmpc-10h");
    let decmpc = run("decmpc-10h");
    let c = columns(&dmpc.path().join("results.csv"));
    // The flow over the first interval is the plant's flow at T_s.
    assert!(
        c["C.m_U"][1] >= 1.0,
        "C over the first interval: {}",
        c["C.m_U"][1]
    );
    let s = summary(dmpc.path());
    let fall = s["metrics"]["max_fall_below_initial_k"]
        .as_f64()
        .expect("fall");
    assert!(
        fall <= 0.6,
        "largest fall below an initial temperature: {fall} K"
    );
    let worst = |s: &serde_json::Value| s["metrics"]["max_discomfort_k_h"].as_f64().expect("worst");
    let dec = summary(decmpc.path());
    assert!(
        worst(&s) < worst(&dec),
        "worst discomfort DMPC {} K h, DecMPC {} K h",
        worst(&s),
        worst(&dec)
    );
    let (stopped, mean) = admm_after_first_hour(&c);
    assert!(stopped >= 0.9, "ADMM stopped before i_max on {stopped}");
    assert!(mean <= 15.0, "mean ADMM iterations {mean}");
}

/// Runs a paper scenario with the per-step CMPC oracle and returns the
/// share of steps whose DMPC plan is within 1 % of the centralized optimum.
fn share_within_one_percent_of_cmpc(name: &str) -> f64 {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = repo().join(format!("scenarios/paper/{name}.json"));
    let out = dhn(&[
        "run",
        scenario.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
        "--quiet",
        "--cmpc-gap",
    ]);
    assert!(out.status.success(), "{name}: {}", text(&out.stderr));
    let c = columns(&dir.path().join("results.csv"));
    let gaps = &c["ctrl.cmpc_gap"][..c["time"].len() - 1];
    assert!(gaps.iter().all(|g| g.is_finite()), "{name}: {gaps:?}");
    gaps.iter().filter(|g| **g <= 0.01).count() as f64 / gaps.len() as f64
}

#[test]
fn cmpc_from_the_dmpc_plan_is_at_most_one_percent_cheaper() {
    for name in ["dmpc-10h", "dmpc-24h"] {
        let share = share_within_one_percent_of_cmpc(name);
        assert!(
            share >= 0.9,
            "{name}: within 1 % of CMPC on {share} of the steps"
        );
    }
}
