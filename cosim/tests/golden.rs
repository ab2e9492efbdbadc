//! Regression at fixed step: the three paper scenarios re-run through the
//! binary against the golden `results.csv` kept in `tests/golden/<name>/`.
//!
//! The same machine and build give the same bytes (the loop, the plant and
//! the controllers are deterministic and `results.csv` holds no wall-clock
//! figure). Where the bytes differ (another CPU, compiler or libm), the
//! files are compared cell by cell: the same header and rows; counts and
//! codes (`ctrl.` columns ending in `iterations`, `converged`, `status` or
//! `fallback`) exactly; every other number within a relative tolerance of
//! [`RELATIVE_TOLERANCE`] (|a − b| ≤ 1e-9 · max(|a|, |b|), with
//! [`ABSOLUTE_FLOOR`] for values at zero). A failure names the first cell
//! that differs: row, column and both values.
//!
//! After an intended change (the solver, the tuning, the plant), refresh
//! the goldens with `scripts/refresh-goldens.sh` and review the diff.
//! Release builds only: the DMPC runs take tens of seconds each in release
//! and several minutes in a debug build.

use std::fs;
use std::path::Path;

mod common;
use common::{dhn, repo, text};

/// Relative tolerance on every number that is not a count or a code.
const RELATIVE_TOLERANCE: f64 = 1e-9;
/// Absolute tolerance near zero.
const ABSOLUTE_FLOOR: f64 = 1e-12;

/// The paper scenarios with a golden `results.csv`.
const GOLDEN: [&str; 3] = ["decmpc-10h", "dmpc-10h", "dmpc-24h"];

/// Whether a column holds counts or codes, compared exactly.
fn exact(column: &str) -> bool {
    column.starts_with("ctrl.")
        && ["iterations", "converged", "status", "fallback"]
            .iter()
            .any(|s| column.ends_with(s))
}

fn cells_agree(column: &str, golden: &str, got: &str) -> bool {
    if golden == got {
        return true;
    }
    match (golden.parse::<f64>(), got.parse::<f64>()) {
        (Ok(a), Ok(b)) if !exact(column) => {
            (a.is_nan() && b.is_nan())
                || (a - b).abs() <= (RELATIVE_TOLERANCE * a.abs().max(b.abs())).max(ABSOLUTE_FLOOR)
        }
        (Ok(a), Ok(b)) => a == b || (a.is_nan() && b.is_nan()),
        _ => false,
    }
}

/// None if `got` matches `golden` (CSV text), else the first difference.
fn compare(golden: &str, got: &str) -> Option<String> {
    if golden == got {
        return None;
    }
    let records = |text: &str| -> Vec<csv::StringRecord> {
        csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes())
            .records()
            .map(|r| r.expect("a CSV row"))
            .collect()
    };
    let (golden, got) = (records(golden), records(got));
    let (Some(header), Some(got_header)) = (golden.first(), got.first()) else {
        return Some("an empty file".to_owned());
    };
    if header != got_header {
        return Some(format!(
            "the header differs:\n golden {:?}\n got    {:?}",
            header.iter().collect::<Vec<_>>(),
            got_header.iter().collect::<Vec<_>>()
        ));
    }
    for (row, (a, b)) in golden.iter().zip(&got).enumerate().skip(1) {
        for (i, column) in header.iter().enumerate() {
            let (x, y) = (a.get(i).unwrap_or(""), b.get(i).unwrap_or(""));
            if !cells_agree(column, x, y) {
                return Some(format!(
                    "row {row} (time {}), column `{column}`: golden {x:?}, got {y:?}",
                    a.get(0).unwrap_or("?")
                ));
            }
        }
    }
    if golden.len() != got.len() {
        // Rows after the header.
        return Some(format!(
            "{} rows in the golden file, {} now",
            golden.len() - 1,
            got.len() - 1
        ));
    }
    None
}

fn check(name: &str) {
    let golden_path = repo().join("tests/golden").join(name).join("results.csv");
    let golden = fs::read_to_string(&golden_path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; generate it with scripts/refresh-goldens.sh",
            golden_path.display()
        )
    });
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = repo().join("scenarios/paper").join(format!("{name}.json"));
    let run = dhn(&[
        "run",
        scenario.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
        "--quiet",
    ]);
    assert!(run.status.success(), "{name}: {}", text(&run.stderr));
    let got = fs::read_to_string(dir.path().join("results.csv")).expect("results.csv");
    if let Some(difference) = compare(&golden, &got) {
        panic!(
            "{name}: results.csv differs from {} (relative tolerance {RELATIVE_TOLERANCE}, counts exact): {difference}\n\
             if the change is intended, run scripts/refresh-goldens.sh and review the diff",
            golden_path.display()
        );
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "release only: cargo test --release")]
fn decmpc_10h_matches_its_golden_results() {
    check(GOLDEN[0]);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "release only: cargo test --release")]
fn dmpc_10h_matches_its_golden_results() {
    check(GOLDEN[1]);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "release only: cargo test --release")]
fn dmpc_24h_matches_its_golden_results() {
    check(GOLDEN[2]);
}

#[test]
fn every_golden_scenario_exists() {
    for name in GOLDEN {
        let scenario = repo().join("scenarios/paper").join(format!("{name}.json"));
        assert!(Path::new(&scenario).is_file(), "{}", scenario.display());
    }
}

#[test]
fn the_comparison_tolerates_rounding_and_names_the_first_difference() {
    let golden = "time,A.T_b,ctrl.admm.iterations\n0,290.1,12\n900,290.2,11\n";
    assert_eq!(compare(golden, golden), None);
    let rounded = "time,A.T_b,ctrl.admm.iterations\n0,290.10000000001,12\n900,290.2,11\n";
    assert_eq!(compare(golden, rounded), None);
    let drifted = "time,A.T_b,ctrl.admm.iterations\n0,290.1,12\n900,290.2001,11\n";
    assert_eq!(
        compare(golden, drifted).as_deref(),
        Some("row 2 (time 900), column `A.T_b`: golden \"290.2\", got \"290.2001\"")
    );
    let count = "time,A.T_b,ctrl.admm.iterations\n0,290.1,12.000000000001\n900,290.2,11\n";
    assert!(compare(golden, count)
        .expect("a count differs")
        .contains("`ctrl.admm.iterations`"));
    let short = "time,A.T_b,ctrl.admm.iterations\n0,290.1,12\n";
    assert!(compare(golden, short)
        .expect("a row is missing")
        .contains("2 rows in the golden file, 1 now"));
    let renamed = "time,B.T_b,ctrl.admm.iterations\n0,290.1,12\n900,290.2,11\n";
    assert!(compare(golden, renamed)
        .expect("the header differs")
        .contains("header"));
}
