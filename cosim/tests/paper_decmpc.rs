//! The paper's DecMPC scenario through the plant FMU (SPEC §5.2, issue
//! "DecMPC: reproduce the paper's scarcity scenario"): `dhn run
//! scenarios/paper/decmpc-10h.json` and its claims.

use std::fs;

mod common;
use common::{dhn, repo, text};

/// Column `name` of `results.csv` as numbers (empty cells as NaN).
fn column(rows: &[csv::StringRecord], header: &csv::StringRecord, name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter()
        .map(|r| r[i].parse().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn decmpc_starves_the_far_end_and_settles_below_18_c() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = repo().join("scenarios/paper/decmpc-10h.json");
    let out = dhn(&[
        "run",
        scenario.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut reader = csv::Reader::from_path(dir.path().join("results.csv")).expect("results");
    let header = reader.headers().expect("header").clone();
    let rows: Vec<_> = reader.records().map(|r| r.expect("row")).collect();
    let time = column(&rows, &header, "time");
    // The flows applied over [0, T_s) are the plant's flows at T_s.
    let applied: Vec<f64> = ["A", "B", "C"]
        .iter()
        .map(|b| column(&rows, &header, &format!("{b}.m_U"))[1])
        .collect();
    for (got, paper) in applied.iter().zip([8.03, 6.97, 0.0]) {
        assert!(
            (got - paper).abs() <= 0.05,
            "applied flows at t = 0: {applied:?}"
        );
    }
    let c = column(&rows, &header, "C.T_b");
    let coldest_c = time
        .iter()
        .zip(&c)
        .filter(|(t, _)| **t <= 5400.0)
        .map(|(_, tb)| tb - 273.15)
        .fold(f64::INFINITY, f64::min);
    assert!(coldest_c < 16.0, "C within 90 min: {coldest_c} °C");
    for b in ["A", "B", "C"] {
        let end_c = column(&rows, &header, &format!("{b}.T_b"))[rows.len() - 1] - 273.15;
        assert!((17.7..=18.0).contains(&end_c), "{b} ends at {end_c} °C");
        // Every applied move is within the valve's range and every solve converged.
        let requests = column(&rows, &header, &format!("{b}.m_flow_set"));
        for r in &requests[..rows.len() - 1] {
            assert!((0.0..=8.02666).contains(r), "{b} asked for {r} kg/s");
        }
        let status = column(&rows, &header, &format!("ctrl.{b}.status"));
        assert!(
            status[..rows.len() - 1].iter().all(|s| *s == 0.0),
            "{b}: {status:?}"
        );
    }
    let summary: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(dir.path().join("summary.json")).expect("summary"),
    )
    .expect("json");
    let metrics = &summary["metrics"];
    for key in [
        "efficiency",
        "max_discomfort_k_h",
        "max_fall_below_initial_k",
    ] {
        assert!(metrics[key].is_number(), "summary lacks {key}: {metrics}");
    }
    assert!(metrics["max_fall_below_initial_k"].as_f64().unwrap_or(0.0) > 1.0);
}
