//! Issue 8, item 8: runs that are degraded say so: a run whose every
//! solve failed reports it in `summary.json` and on stderr (even with
//! `--quiet`), not as a clean "completed".
//!
//! Each case runs the real `dhn` under resource limits.

use std::fs;
use std::path::Path;

mod common;
use common::limited::{run_limited, Limits};
use common::{scenario_copy, text};

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).expect("summary.json"))
        .expect("valid summary")
}

fn run_args<'a>(scenario: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "run",
        scenario.to_str().expect("UTF-8"),
        "--out",
        out.to_str().expect("UTF-8"),
        "--quiet",
    ]
}

// Item 8.

#[test]
fn a_run_whose_every_solve_fails_says_so_even_when_quiet() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for (relative, tuning) in [
        (
            "scenarios/paper/dmpc-10h.json",
            serde_json::json!({"weights": {"comfort": 1e300}}),
        ),
        (
            "scenarios/paper/decmpc-10h.json",
            serde_json::json!({"comfort_weight": 1e300}),
        ),
    ] {
        let path = scenario_copy(tmp.path(), relative, |s| {
            s["controller"]["tuning"] = tuning;
            s["output"]["plots"] = false.into();
        });
        let out = tmp.path().join("out");
        let output = run_limited(&run_args(&path, &out), &Limits::default());
        let stderr = text(&output.stderr);
        assert!(output.status.success(), "{relative}: {stderr}");
        let fell_back = "40 of 40 steps fell back on the previous plan";
        assert!(
            stderr.contains(&format!("dhn: warning: {fell_back}")),
            "{relative}: {stderr}"
        );
        assert!(stderr.contains("optimization solves failed"), "{stderr}");
        let s = summary(&out);
        assert_eq!(s["status"], "completed");
        let health = &s["controller_health"];
        assert_eq!(health["decisions"], 40, "{health}");
        assert_eq!(health["steps_with_fallbacks"], 40, "{health}");
        assert!(health["failed"].as_u64().expect("failed") > 0, "{health}");
        let warnings = s["warnings"].as_array().expect("warnings");
        assert!(
            warnings
                .iter()
                .any(|w| w.as_str().is_some_and(|w| w.starts_with(fell_back))),
            "{warnings:?}"
        );
    }
}

#[test]
fn a_clean_dmpc_run_counts_its_inexact_solves_without_warning() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let path = scenario_copy(tmp.path(), "scenarios/paper/dmpc-10h.json", |s| {
        s["duration_s"] = 3600.into();
        s["output"]["plots"] = false.into();
    });
    let out = tmp.path().join("out");
    let output = run_limited(&run_args(&path, &out), &Limits::default());
    let stderr = text(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let s = summary(&out);
    let health = &s["controller_health"];
    assert_eq!(health["decisions"], 4, "{health}");
    assert!(
        health["unconverged"].as_u64().expect("unconverged") > 0,
        "{health}"
    );
    assert_eq!(health["failed"], 0, "{health}");
    assert_eq!(s["warnings"], serde_json::json!([]));
}
