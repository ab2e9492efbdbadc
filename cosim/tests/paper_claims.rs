//! The paper's claims for DMPC (SPEC §5.1, §5.3; issue "DMPC with ADMM and
//! its centralized oracle"), checked on the runs themselves: the 24 h run
//! through its golden `results.csv` (which `golden.rs` proves equal to a
//! fresh run), the 10 h runs of DMPC and DecMPC through `dhn run`. The
//! paper's scenarios coordinate by ADMM; every claim is checked under
//! ALADIN too (SPEC §6.3: the same scenario with
//! `controller.tuning.coordination` set to `{"kind": "aladin"}`).

use std::collections::HashMap;
use std::path::Path;

mod common;
use common::{dhn_run, repo, run_quiet, scenario_copy, text};

/// The coordination methods: the paper's scenarios as they are (ADMM), and
/// the same under ALADIN.
#[derive(Clone, Copy, PartialEq)]
enum Method {
    Admm,
    Aladin,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Admm => "admm",
            Method::Aladin => "aladin",
        }
    }

    /// The column of `results.csv` counting a step's rounds.
    fn rounds_column(self) -> &'static str {
        match self {
            Method::Admm => "ctrl.admm.iterations",
            Method::Aladin => "ctrl.aladin.rounds",
        }
    }

    /// The paper scenario `name` under this method: its own file, or a copy
    /// in `dir`.
    fn scenario(self, dir: &Path, name: &str) -> std::path::PathBuf {
        let relative = format!("scenarios/paper/{name}.json");
        match self {
            Method::Admm => repo().join(relative),
            Method::Aladin => scenario_copy(dir, &relative, |s| {
                s["controller"]["tuning"]["coordination"] = serde_json::json!({ "kind": "aladin" });
            }),
        }
    }
}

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

/// Runs a paper scenario under `method` into a temporary directory and
/// returns it.
fn run(name: &str, method: Method) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = method.scenario(dir.path(), name);
    let out = dhn_run(&scenario, &dir.path().join("out"), &[]);
    assert!(out.status.success(), "{name}: {}", text(&out.stderr));
    dir
}

/// The outputs of a run made by [`run`].
fn outputs(dir: &tempfile::TempDir) -> std::path::PathBuf {
    dir.path().join("out")
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    serde_json::from_str(&text).expect("json")
}

/// Share of steps from t ≥ 1 h whose coordination stopped by its rule
/// before the limit, and the mean rounds over them.
fn after_first_hour(c: &HashMap<String, Vec<f64>>, method: Method) -> (f64, f64) {
    let n = c["time"].len() - 1;
    let late: Vec<usize> = (0..n).filter(|&k| c["time"][k] >= 3600.0).collect();
    let stopped = late
        .iter()
        .filter(|&&k| c[&format!("ctrl.{}.converged", method.name())][k] == 1.0)
        .count() as f64
        / late.len() as f64;
    let mean = late
        .iter()
        .map(|&k| c[method.rounds_column()][k])
        .sum::<f64>()
        / late.len() as f64;
    (stopped, mean)
}

#[test]
fn dmpc_24h_anticipates_tracks_and_converges() {
    let c = columns(&repo().join("tests/golden/dmpc-24h/results.csv"));
    anticipates_tracks_and_converges(&c, Method::Admm, None);
}

/// Under ALADIN the bands are those of the centralized optimum: its
/// closed loop (CMPC on the same scenario) is itself 0.70 K below the
/// set-point at 22:00 (C, still coming back from the set-back: with a 1 h
/// horizon the controller lets the buildings cool to about 17 °C before it
/// heats again). ALADIN must track within 0.5 K, or within 0.1 K of
/// CMPC's largest deviation in that band.
#[test]
fn dmpc_24h_under_aladin_anticipates_tracks_and_converges() {
    let dir = run("dmpc-24h", Method::Aladin);
    let c = columns(&outputs(&dir).join("results.csv"));
    let cmpc = tempfile::tempdir().expect("temp dir");
    let scenario = scenario_copy(cmpc.path(), "scenarios/paper/dmpc-24h.json", |s| {
        s["controller"]["kind"] = serde_json::json!("cmpc");
    });
    let out = cmpc.path().join("out");
    run_quiet(&scenario, &out, &[]);
    let reference = columns(&out.join("results.csv"));
    anticipates_tracks_and_converges(&c, Method::Aladin, Some(&reference));
}

/// The largest deviation of a building from its set-point (23 °C from
/// 06:00 to 18:00, else 18 °C) between `from` and `to` [h], and where.
fn largest_deviation(c: &HashMap<String, Vec<f64>>, from: f64, to: f64) -> (f64, String) {
    let mut worst = (0.0, String::new());
    for (k, t) in c["time"].iter().enumerate() {
        let h = t / 3600.0;
        if h < from - 1e-9 || h > to + 1e-9 {
            continue;
        }
        let set = if (6.0..18.0).contains(&h) { 23.0 } else { 18.0 };
        for b in ["A", "B", "C"] {
            let tb = c[&format!("{b}.T_b")][k] - 273.15;
            if (tb - set).abs() > worst.0 {
                worst = ((tb - set).abs(), format!("{b} at {h} h: {tb} °C"));
            }
        }
    }
    worst
}

fn anticipates_tracks_and_converges(
    c: &HashMap<String, Vec<f64>>,
    method: Method,
    reference: Option<&HashMap<String, Vec<f64>>>,
) {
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
    // Tracking bands: within 0.5 K of the set-point (or of the reference's
    // largest deviation there + 0.1 K).
    for (from, to) in [(3.0, 5.5), (10.0, 17.0), (22.0, 24.0)] {
        let (deviation, at) = largest_deviation(c, from, to);
        let allowed = reference.map_or(0.5, |r| largest_deviation(r, from, to).0.max(0.4) + 0.1);
        assert!(
            deviation <= allowed,
            "{from}–{to} h: {at}, {deviation} K from the set-point (allowed {allowed} K)"
        );
    }
    let (stopped, mean) = after_first_hour(c, method);
    assert!(stopped >= 0.85, "stopped by the rule on {stopped}");
    assert!(mean <= 18.0, "mean rounds {mean}");
}

#[test]
fn dmpc_10h_shares_the_flow_and_is_fairer_than_decmpc() {
    shares_the_flow_and_is_fairer_than_decmpc(Method::Admm);
}

#[test]
fn dmpc_10h_under_aladin_shares_the_flow_and_is_fairer_than_decmpc() {
    shares_the_flow_and_is_fairer_than_decmpc(Method::Aladin);
}

fn shares_the_flow_and_is_fairer_than_decmpc(method: Method) {
    let dmpc = run("dmpc-10h", method);
    let decmpc = run("decmpc-10h", Method::Admm);
    let c = columns(&outputs(&dmpc).join("results.csv"));
    // The flow over the first interval is the plant's flow at T_s.
    assert!(
        c["C.m_U"][1] >= 1.0,
        "C over the first interval: {}",
        c["C.m_U"][1]
    );
    let s = summary(&outputs(&dmpc));
    let fall = s["metrics"]["max_fall_below_initial_k"]
        .as_f64()
        .expect("fall");
    assert!(
        fall <= 0.6,
        "largest fall below an initial temperature: {fall} K"
    );
    let worst = |s: &serde_json::Value| s["metrics"]["max_discomfort_k_h"].as_f64().expect("worst");
    let dec = summary(&outputs(&decmpc));
    assert!(
        worst(&s) < worst(&dec),
        "worst discomfort DMPC {} K h, DecMPC {} K h",
        worst(&s),
        worst(&dec)
    );
    let (stopped, mean) = after_first_hour(&c, method);
    assert!(stopped >= 0.9, "stopped by the rule on {stopped}");
    assert!(mean <= 15.0, "mean rounds {mean}");
}

/// Runs a paper scenario with the per-step CMPC oracle and returns the
/// share of steps whose DMPC plan is within 1 % of the centralized optimum.
fn share_within_one_percent_of_cmpc(name: &str, method: Method) -> f64 {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = method.scenario(dir.path(), name);
    let out = dhn_run(&scenario, &dir.path().join("out"), &["--cmpc-gap"]);
    assert!(out.status.success(), "{name}: {}", text(&out.stderr));
    let c = columns(&dir.path().join("out/results.csv"));
    let gaps = &c["ctrl.cmpc_gap"][..c["time"].len() - 1];
    assert!(gaps.iter().all(|g| g.is_finite()), "{name}: {gaps:?}");
    gaps.iter().filter(|g| **g <= 0.01).count() as f64 / gaps.len() as f64
}

#[test]
fn cmpc_from_the_dmpc_plan_is_at_most_one_percent_cheaper() {
    for (method, names) in [
        (Method::Admm, &["dmpc-10h", "dmpc-24h"][..]),
        (Method::Aladin, &["dmpc-10h", "dmpc-24h"][..]),
    ] {
        for &name in names {
            let share = share_within_one_percent_of_cmpc(name, method);
            assert!(
                share >= 0.9,
                "{name} under {}: within 1 % of CMPC on {share} of the steps",
                method.name()
            );
        }
    }
}
