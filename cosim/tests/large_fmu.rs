//! A plant of 1000 buildings through the importer: its modelDescription
//! (tens of thousands of elements) loads, every variable the plant
//! declares is found by name, and the line numbers of elements deep in the
//! file are right (they are counted as the reader goes, not from the file's
//! start for every element).

mod importer_support;

use std::fs;
use std::path::Path;

use cosim::fmi::{Causality, Fmu, ModelDescription};
use importer_support::{benchmark_network, plant_library};

/// Buildings of the large plant.
const BUILDINGS: usize = 1000;

/// The benchmark network with its first building copied `n` times (named
/// `H0001`, `H0002`, …), written into `dir`.
fn large_network(dir: &Path, n: usize) -> std::path::PathBuf {
    let text = fs::read_to_string(benchmark_network()).expect("the benchmark network");
    let mut network: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let template = network["buildings"][0].clone();
    let buildings: Vec<serde_json::Value> = (1..=n)
        .map(|i| {
            let mut b = template.clone();
            b["name"] = serde_json::Value::String(format!("H{i:04}"));
            b
        })
        .collect();
    network["buildings"] = serde_json::Value::Array(buildings);
    // The producer must be able to feed them all.
    network["producer"]["max_flow_kg_s"] = serde_json::json!(1000.0);
    let path = dir.join(format!("line-{n}.json"));
    fs::write(&path, serde_json::to_string(&network).expect("JSON")).expect("write the network");
    path
}

#[test]
fn a_thousand_building_plant_loads_with_every_variable() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let network = large_network(dir.path(), BUILDINGS);
    let fmu_path = dir.path().join("large.fmu");
    fmu_pack::write_fmu(&network, &fmu_path, Some(&plant_library())).expect("packs");

    let fmu = Fmu::open(&fmu_path).expect("the large FMU loads");
    let md = fmu.model_description();
    let inputs: Vec<&str> = md.inputs().iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        inputs.len(),
        4 + BUILDINGS,
        "T_amb, two producer set-points, a flow per building, the bypass's flow set-point"
    );
    assert!(inputs.contains(&"bypass.m_flow_set"));
    for i in 1..=BUILDINGS {
        let b = format!("H{i:04}");
        let flow = md
            .variable(&format!("{b}.m_flow_set"))
            .unwrap_or_else(|| panic!("{b}.m_flow_set"));
        assert_eq!(flow.causality, Causality::Input);
        for output in ["T_F", "T_S1", "T_S2", "T_b", "T_S3", "T_R", "m_U", "Q_b"] {
            let v = md
                .variable(&format!("{b}.{output}"))
                .unwrap_or_else(|| panic!("{b}.{output}"));
            assert_eq!(v.causality, Causality::Output, "{b}.{output}");
        }
        assert!(md.variable(&format!("{b}.C")).is_some(), "{b}.C");
    }
    // Value references are the positions in the table, all distinct.
    let mut vrs: Vec<u32> = md.variables.iter().map(|v| v.value_reference).collect();
    vrs.sort_unstable();
    vrs.dedup();
    assert_eq!(vrs.len(), md.variables.len());
    let outputs = md.outputs().len();
    assert_eq!(
        md.model_structure.outputs.len(),
        outputs,
        "every output in <ModelStructure>"
    );

    // The instance runs: the library and the description agree.
    let mut instance = fmu.instantiate("large").expect("instantiates");
    instance.setup_experiment(0.0, None).expect("setup");
    instance.enter_initialization_mode().expect("enter");
    instance.exit_initialization_mode().expect("exit");
    let vr = md
        .variable("H1000.T_b")
        .expect("the last building")
        .value_reference;
    let mut t_b = [0.0];
    instance.get_real(&[vr], &mut t_b).expect("reads");
    assert!(t_b[0] > 200.0, "a temperature in K: {}", t_b[0]);
}

#[test]
fn an_error_deep_in_a_large_description_names_its_line() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let network = large_network(dir.path(), 200);
    let fmu_path = dir.path().join("large.fmu");
    fmu_pack::write_fmu(&network, &fmu_path, Some(&plant_library())).expect("packs");
    let fmu = Fmu::open(&fmu_path).expect("loads");
    let xml = fs::read_to_string(fmu.unpacked_dir().join("modelDescription.xml")).expect("XML");
    // Break the valueReference of the last variable's element.
    let marker = "name=\"H0200.Q_b\"";
    let at = xml.find(marker).expect("the last building's heat output");
    let line = xml[..at].matches('\n').count() + 1;
    let broken = xml.replacen(
        &format!("{marker} valueReference=\""),
        &format!("{marker} valueReference=\"x"),
        1,
    );
    assert_ne!(broken, xml, "the fixture found the attribute to break");
    let e = ModelDescription::parse(&broken, Path::new("large.xml"))
        .expect_err("a malformed value reference")
        .to_string();
    assert!(
        e.starts_with(&format!(
            "large.xml: line {line}: <ScalarVariable name=\"H0200.Q_b\">"
        )),
        "{e}"
    );
}
