//! Trees end to end (SPEC §6.4): a line written with explicit `parent`
//! fields runs bit for bit as the line, and a tree runs under DecMPC with
//! a bypass per leaf and its branches reported.

use std::fs;
use std::path::Path;

mod common;
use common::{repo, run_quiet};

/// Runs `scenario` into `out` and returns `results.csv`'s bytes.
fn run(scenario: &Path, out: &Path) -> Vec<u8> {
    run_quiet(scenario, out, &[]);
    fs::read(out.join("results.csv")).expect("results.csv")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).expect("readable")).expect("json")
}

/// Runs each scenario as committed and with its network's buildings
/// naming their parents (each the one before it): the same bytes.
fn same_with_parents(network: &str, scenarios: &[&str]) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut with_parents = json(&repo().join(format!("scenarios/networks/{network}.json")));
    let buildings = with_parents["buildings"].as_array_mut().expect("buildings");
    let names: Vec<serde_json::Value> = buildings.iter().map(|b| b["name"].clone()).collect();
    for (b, parent) in buildings.iter_mut().skip(1).zip(names) {
        b["parent"] = parent;
    }
    let network_path = tmp.path().join(format!("{network}-parents.json"));
    fs::write(&network_path, with_parents.to_string()).expect("written");
    for name in scenarios {
        let original = repo().join(format!("scenarios/{name}.json"));
        let mut scenario = json(&original);
        scenario["network"] = network_path.to_str().expect("utf-8").into();
        let rewired = tmp.path().join("scenario.json");
        fs::write(&rewired, scenario.to_string()).expect("written");
        let a = run(
            &original,
            &tmp.path().join(format!("{}-line", name.replace('/', "-"))),
        );
        let b = run(
            &rewired,
            &tmp.path()
                .join(format!("{}-parents", name.replace('/', "-"))),
        );
        assert!(a == b, "{name}: results.csv differs with explicit parents");
    }
}

#[test]
fn a_line_with_explicit_parents_runs_as_the_line() {
    // ADMM (both variants) and DecMPC on paper-3, ALADIN and CMPC on line-10.
    same_with_parents(
        "paper-3",
        &[
            "paper/dmpc-10h",
            "paper/dmpc-10h-paper-admm",
            "paper/decmpc-10h",
        ],
    );
    same_with_parents("line-10", &["scale/line-10", "scale/cmpc-line-10"]);
}

#[test]
fn a_tree_runs_under_decmpc_with_a_bypass_per_leaf() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("run");
    let results = run(&repo().join("scenarios/tree/decmpc-10h.json"), &out);
    let header = String::from_utf8_lossy(&results)
        .lines()
        .next()
        .expect("a header")
        .to_owned();
    for column in [
        "D.bypass.T",
        "G.bypass.T",
        "D.bypass.m_flow",
        "G.bypass.m_flow",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "{column} in {header}"
        );
    }
    assert!(!header.split(',').any(|c| c == "bypass.T"));
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["status"], "completed");
    let branches = summary["metrics"]["branches"].as_array().expect("branches");
    let roots: Vec<&str> = branches
        .iter()
        .map(|b| b["root"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(roots, ["B", "E"]);
    assert_eq!(branches[0]["buildings"], serde_json::json!(["B", "C", "D"]));
}
