//! Issue 8, item 9 (the abort path): a controller that panics is a failed
//! run with the panic's message, its summary written, and the unpacked
//! FMU removed from the temporary directory, not an abort.
//!
//! Alone in its test binary: it points `TMPDIR` at a folder of its own
//! (the environment is the process's).

use std::fs;

use cosim::{RunError, RunOptions, Scenario};

mod common;
use common::{error_chain, packed_fmu, repo, twisted_open_loop};

#[test]
fn a_panicking_controller_fails_the_run_with_its_message_and_cleans_up() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let tmpdir = tmp.path().join("tmp");
    fs::create_dir(&tmpdir).expect("TMPDIR");
    // The only test of this binary: no other thread reads the environment.
    std::env::set_var("TMPDIR", &tmpdir);
    assert_eq!(std::env::temp_dir(), tmpdir, "unpacked FMUs go to TMPDIR");
    let scenario = Scenario::load(&repo().join("scenarios/open-loop/24h.json")).expect("valid");
    let out = tmp.path().join("out");
    let options = RunOptions {
        fmu: Some(packed_fmu(tmp.path())),
        quiet: true,
        ..RunOptions::default()
    };
    let controller = twisted_open_loop(&scenario, "fragile", |m, _| {
        assert!(m.time_s < 3600.0, "min > max, or either was NaN");
    });
    let err = cosim::run_with_controller(&scenario, controller, &out, &options)
        .expect_err("a failed run");
    let message = error_chain(&err);
    assert!(
        matches!(err, RunError::Failed { steps_done: 4, .. }),
        "{message}"
    );
    assert!(
        message
            .contains("controller `fragile` panicked at t = 3600 s: min > max, or either was NaN"),
        "{message}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("JSON");
    assert_eq!(summary["status"], "failed");
    assert!(
        summary["error"]
            .as_str()
            .is_some_and(|e| e.contains("panicked at t = 3600 s")),
        "{summary}"
    );
    let rows = fs::read_to_string(out.join("results.csv")).expect("results");
    assert_eq!(rows.lines().count(), 1 + 5, "rows t_0 … t_4");
    let left: Vec<_> = fs::read_dir(&tmpdir).expect("TMPDIR").collect();
    assert!(left.is_empty(), "temporary folders left: {left:?}");
}
