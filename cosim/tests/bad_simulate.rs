//! Issue 8, items 2 (`dhn simulate`) and 15: a step below the time
//! resolution or an absurd step count is refused before anything runs, a
//! negative step is read as a number and refused as negative, numbers in
//! messages are in their shortest form, and messages say each thing once.
//!
//! Every case runs the real `dhn` under memory, file-size and time limits
//! ([`common::limited`]): a regression that runs for ever or writes
//! gigabytes fails the test instead of filling the disk.

use std::fs;
use std::path::Path;
use std::process::Output;
use std::time::Duration;

mod common;
mod importer_support;
use common::limited::{run_limited, Limits};
use common::{assert_short_numbers, text};
use importer_support::{signals_fmu, toy_fmu};

/// 16 MiB per file, a minute: far more than any case here needs.
fn tight() -> Limits {
    Limits {
        file_bytes: 16 << 20,
        wall: Duration::from_secs(60),
        ..Limits::default()
    }
}

/// `dhn simulate FMU --out DIR/out.csv ARGS…` under [`tight`] limits.
fn simulate(fmu: &Path, args: &[&str]) -> Output {
    let out = fmu.with_file_name("out.csv");
    let mut all = vec![
        "simulate",
        fmu.to_str().expect("UTF-8"),
        "--out",
        out.to_str().expect("UTF-8"),
    ];
    all.extend(args);
    run_limited(&all, &tight())
}

/// A refusal: exit status 1, the needle on stderr, no number of 20 digits
/// or more, and no output file.
fn refused(fmu: &Path, args: &[&str], needle: &str) -> String {
    let output = simulate(fmu, args);
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{needle:?} not in {stderr}");
    assert_short_numbers(&stderr);
    assert!(
        !fmu.with_file_name("out.csv").exists(),
        "{args:?} wrote output"
    );
    stderr
}

#[test]
fn tiny_steps_and_absurd_step_counts_are_refused_in_short_numbers() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    refused(
        &fmu,
        &["--stop-time", "3", "--step", "1e-9"],
        "--stop-time 3 with --step 1e-9 from the start time 0 s is 3e9 steps: \
         expected at most 100000 (pass --max-steps N to allow more)",
    );
    refused(
        &fmu,
        &["--stop-time", "3", "--step", "1e-300"],
        "is 3e300 steps: expected at most 100000",
    );
    refused(
        &fmu,
        &["--stop-time", "3", "--step", "0.5", "--max-steps", "5"],
        "is 6 steps: expected at most 5",
    );
    let ok = simulate(
        &fmu,
        &["--stop-time", "3", "--step", "0.5", "--max-steps", "6"],
    );
    assert!(ok.status.success(), "{}", text(&ok.stderr));
    fs::remove_file(fmu.with_file_name("out.csv")).expect("remove the output");
    // 2^53 + 1 == 2^53: the last step would not advance the time.
    refused(
        &fmu,
        &[
            "--stop-time",
            "9007199254740992",
            "--step",
            "1",
            "--max-steps",
            "9007199254740992",
        ],
        "--step 1: expected a step above the time resolution at t = 9007199254740992 s \
         (t + step == t there)",
    );
}

#[test]
fn a_negative_step_is_read_as_a_number_and_refused() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    refused(
        &fmu,
        &["--stop-time", "3", "--step", "-900"],
        "--step -900: expected a positive number of seconds",
    );
    refused(
        &fmu,
        &["--stop-time", "-3", "--step", "1"],
        "--stop-time -3: expected a time at or after the start time 0 s",
    );
}

#[test]
fn a_discarded_step_is_said_once_with_the_fmu_log_once() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = signals_fmu(dir.path(), true);
    let output = simulate(
        &fmu,
        &[
            "--stop-time",
            "3",
            "--step",
            "1",
            "--start",
            "discard_at=1.5",
        ],
    );
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "cannot simulate {}: the run failed at t = 1 s after 2 output rows"
                .replace("{}", &fmu.display().to_string())
                .as_str()
        ),
        "{stderr}"
    );
    for once in [
        "fmi2DoStep returned Discard",
        "[Discard] logStatusDiscard: cannot step past t = 1.5 s",
    ] {
        assert_eq!(stderr.matches(once).count(), 1, "{once:?} once in {stderr}");
    }
}

#[test]
fn an_empty_input_file_says_so() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    let input = dir.path().join("empty.csv");
    fs::write(&input, "").expect("write");
    refused(
        &fmu,
        &[
            "--stop-time",
            "3",
            "--step",
            "1",
            "--input",
            input.to_str().expect("UTF-8"),
        ],
        "the file is empty: expected a header line `time,<input name>,…`",
    );
}
