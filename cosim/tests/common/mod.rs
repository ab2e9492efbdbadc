//! Helpers of the end-to-end tests: the repository, the plant library
//! next to the test binaries, and the `dhn` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn plant_library() -> PathBuf {
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    let path = repo().join("target").join(profile).join("libplant_fmu.so");
    assert!(
        path.is_file(),
        "{} is missing: run `cargo build --workspace{}` first",
        path.display(),
        if cfg!(debug_assertions) {
            ""
        } else {
            " --release"
        }
    );
    path
}

pub fn dhn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dhn"))
        .args(args)
        .env(fmu_pack::PLANT_LIBRARY_ENV, plant_library())
        .output()
        .expect("dhn runs")
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The repository's scenario `relative` (e.g. `scenarios/paper/dmpc-10h.json`)
/// with its network path made absolute and `edit` applied, written into
/// `dir` as `scenario.json`.
pub fn scenario_copy(
    dir: &Path,
    relative: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> PathBuf {
    let source = repo().join(relative);
    let text = std::fs::read_to_string(&source).expect("the scenario");
    let mut value: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let network = value["network"]
        .as_str()
        .expect("a network path")
        .to_owned();
    let parent = source.parent().expect("a scenario directory");
    value["network"] = serde_json::Value::String(parent.join(network).display().to_string());
    edit(&mut value);
    let path = dir.join("scenario.json");
    std::fs::write(&path, serde_json::to_string_pretty(&value).expect("JSON")).expect("write");
    path
}

/// The whole error chain of loading an invalid scenario.
pub fn load_error(path: &Path) -> String {
    let err: cosim::ScenarioError = cosim::Scenario::load(path).expect_err("an invalid scenario");
    let mut message = err.to_string();
    let mut source = std::error::Error::source(&err);
    while let Some(s) = source {
        message.push_str(&format!(": {s}"));
        source = s.source();
    }
    message
}
