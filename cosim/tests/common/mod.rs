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
        .env(cosim::PLANT_LIBRARY_ENV, plant_library())
        .output()
        .expect("dhn runs")
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}
