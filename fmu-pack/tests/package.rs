//! Packing the FMU: deterministic bytes, the expected entries, clear errors.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use fmu_pack::{write_fmu, PackageError};

fn benchmark_network() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/networks/paper-3.json")
}

/// A stand-in for the plant library: packing does not look inside it.
fn fake_library(dir: &Path) -> PathBuf {
    let path = dir.join("libplant_fmu.so");
    fs::write(&path, b"\x7fELF not really a shared library").expect("write the fake library");
    path
}

fn entries(fmu: &Path) -> Vec<(String, Option<u32>, Vec<u8>)> {
    let file = fs::File::open(fmu).expect("the FMU exists");
    let mut zip = zip::ZipArchive::new(file).expect("a zip archive");
    (0..zip.len())
        .map(|i| {
            let mut entry = zip.by_index(i).expect("an entry");
            let mut bytes = Vec::new();
            entry.read_to_end(&mut bytes).expect("readable entry");
            (entry.name().to_owned(), entry.unix_mode(), bytes)
        })
        .collect()
}

#[test]
fn same_network_gives_identical_fmu_with_the_expected_entries() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let library = fake_library(dir.path());
    let first = dir.path().join("a/dhn_plant.fmu");
    let second = dir.path().join("b/dhn_plant.fmu");
    let packed = write_fmu(&benchmark_network(), &first, Some(&library)).expect("packs");
    write_fmu(&benchmark_network(), &second, Some(&library)).expect("packs again");
    assert_eq!(
        fs::read(&first).expect("first FMU"),
        fs::read(&second).expect("second FMU"),
        "byte-identical archives"
    );

    let entries = entries(&first);
    let names: Vec<&str> = entries.iter().map(|(n, _, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "modelDescription.xml",
            "binaries/linux64/dhn_plant.so",
            "resources/network.json"
        ]
    );
    let modes: Vec<Option<u32>> = entries
        .iter()
        .map(|(_, m, _)| m.map(|m| m & 0o777))
        .collect();
    assert_eq!(modes, [Some(0o644), Some(0o755), Some(0o644)]);

    let xml = String::from_utf8(entries[0].2.clone()).expect("UTF-8 XML");
    let json = String::from_utf8(entries[2].2.clone()).expect("UTF-8 JSON");
    assert_eq!(entries[1].2, fs::read(&library).expect("library bytes"));
    // The GUID is that of the shipped network text, and the XML declares it.
    assert_eq!(packed.guid, plant_fmu::guid(&json));
    assert!(xml.contains(&format!("guid=\"{}\"", packed.guid)));
    let network = models::Network::from_json(&json).expect("the shipped network loads");
    assert_eq!(network.to_json(), json, "the shipped network is canonical");
    assert_eq!(xml, plant_fmu::model_description(&network, &json));
}

#[test]
fn missing_network_is_named() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let library = fake_library(dir.path());
    let missing = dir.path().join("no-such-network.json");
    let err = write_fmu(&missing, &dir.path().join("x.fmu"), Some(&library))
        .expect_err("no network, no FMU");
    assert!(matches!(err, PackageError::NetworkNotFound(ref p) if *p == missing));
    assert!(err.to_string().contains("no-such-network.json"));
}

#[test]
fn missing_library_says_how_to_build_it() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let missing = dir.path().join("libplant_fmu.so");
    let err = write_fmu(
        &benchmark_network(),
        &dir.path().join("x.fmu"),
        Some(&missing),
    )
    .expect_err("no library, no FMU");
    assert!(matches!(err, PackageError::LibraryNotFound { .. }));
    assert!(err.to_string().contains("cargo build --release"));
    assert!(!dir.path().join("x.fmu").exists());
}

#[test]
fn invalid_network_is_an_error() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let library = fake_library(dir.path());
    let bad = dir.path().join("bad.json");
    fs::write(&bad, "{ \"water\": 1 }").expect("write");
    let err = write_fmu(&bad, &dir.path().join("x.fmu"), Some(&library)).expect_err("invalid");
    assert!(matches!(err, PackageError::Network { .. }));
}
