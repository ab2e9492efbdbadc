//! `dhn run` with a plant FMU that numbers the items of `HP.mode` unlike
//! the one `dhn` packs: the master sets the mode by item name, numbered as
//! the loaded FMU's modelDescription numbers it, so the results are the
//! same.
//!
//! The renumbered FMU stands for the plant built elsewhere, as an importer
//! may meet it. Its modelDescription is the plant's with `reactive` (value
//! 10) listed before `setpoint` (value 20), its own GUID and model
//! identifier, Co-Simulation only. Its library (`renumbered.c`, compiled
//! here) loads the plant's library shipped in `resources/`, forwards every
//! call and translates `HP.mode` between the two numberings; an `HP.mode`
//! value the renumbered FMU does not declare (such as the plant's own 1 or
//! 2) is an error. The plant's binary is not touched for the test, and the
//! wrapper reads the plant's numbering from the plant FMU's
//! modelDescription, not from its Rust constants.
//!
//! Like the other end-to-end tests this needs the plant library next to
//! the test binaries (`cargo build --workspace`).

mod common;
mod importer_support;

use std::fs;
use std::path::{Path, PathBuf};

use cosim::fmi::Fmu;
use cosim::simulate::{simulate, Settings};
use importer_support::{compile_c, plant_fmu, zip_fmu};

/// The renumbered FMU's value of the item `reactive`.
const OUTER_REACTIVE: i32 = 10;
/// The renumbered FMU's value of the item `setpoint`.
const OUTER_SETPOINT: i32 = 20;
/// Its model identifier (the file stem of its library).
const MODEL_IDENTIFIER: &str = "renumbered";
/// The file name of the plant's library in its `resources/`.
const PLANT_LIBRARY: &str = "dhn_plant.so";
/// The wrapper's C source.
const RENUMBERED_C: &str = include_str!("importer_support/renumbered.c");

/// `text` with the one occurrence of `from` replaced by `to` (a test
/// fixture that no longer matches the plant's modelDescription fails here,
/// not silently).
fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "expected {from:?} exactly once in the text taken from the plant's modelDescription"
    );
    text.replacen(from, to, 1)
}

/// The line of `text` that contains `needle`.
fn line_with<'a>(text: &'a str, needle: &str) -> &'a str {
    let mut lines = text.lines().filter(|l| l.contains(needle));
    let line = lines
        .next()
        .unwrap_or_else(|| panic!("no line with {needle:?}"));
    assert!(lines.next().is_none(), "{needle:?} on more than one line");
    line
}

/// What the renumbered FMU takes from the plant's modelDescription.
#[derive(Debug)]
struct Plant {
    guid: String,
    mode_vr: u32,
    setpoint: i32,
    reactive: i32,
}

/// The plant's modelDescription `xml` made the renumbered FMU's (see the
/// module's doc), its item `setpoint` called `setpoint_name`.
fn renumbered_description(xml: &str, plant: &Plant, setpoint_name: &str) -> String {
    let item = |name: &str, to: &str, inner: i32, outer: i32| {
        let line = line_with(xml, &format!("<Item name=\"{name}\""));
        let renamed = replace_once(line, &format!("name=\"{name}\""), &format!("name=\"{to}\""));
        let renumbered = replace_once(
            &renamed,
            &format!("value=\"{inner}\""),
            &format!("value=\"{outer}\""),
        );
        (line, renumbered)
    };
    let (setpoint, new_setpoint) = item("setpoint", setpoint_name, plant.setpoint, OUTER_SETPOINT);
    let (reactive, new_reactive) = item("reactive", "reactive", plant.reactive, OUTER_REACTIVE);
    let mut xml = replace_once(
        xml,
        &format!("{setpoint}\n{reactive}"),
        &format!("{new_reactive}\n{new_setpoint}"),
    );

    let start = line_with(&xml, "<Enumeration declaredType=\"ProducerMode\"").to_owned();
    let (inner, outer) = if start.contains(&format!("start=\"{}\"", plant.setpoint)) {
        (plant.setpoint, OUTER_SETPOINT)
    } else {
        (plant.reactive, OUTER_REACTIVE)
    };
    let new_start = replace_once(
        &start,
        &format!("start=\"{inner}\""),
        &format!("start=\"{outer}\""),
    );
    xml = replace_once(&xml, &start, &new_start);
    xml = replace_once(
        &xml,
        &format!(
            "producer mode: {} setpoint, {} reactive",
            plant.setpoint, plant.reactive
        ),
        &format!("producer mode: {OUTER_REACTIVE} reactive, {OUTER_SETPOINT} {setpoint_name}"),
    );
    xml = replace_once(
        &xml,
        &format!("guid=\"{}\"", plant.guid),
        &format!("guid=\"renumbered-{}\"", plant.guid),
    );
    // Co-Simulation only, without the FMU state functions the wrapper does
    // not forward.
    xml = replace_once(
        &xml,
        &format!("{}\n", line_with(&xml, "<ModelExchange ")),
        "",
    );
    let co_simulation = line_with(&xml, "<CoSimulation ").to_owned();
    let own = [
        (
            "modelIdentifier=\"dhn_plant\"",
            format!("modelIdentifier=\"{MODEL_IDENTIFIER}\""),
        ),
        (
            "canGetAndSetFMUstate=\"true\"",
            "canGetAndSetFMUstate=\"false\"".to_owned(),
        ),
        (
            "canSerializeFMUstate=\"true\"",
            "canSerializeFMUstate=\"false\"".to_owned(),
        ),
    ];
    let new_co_simulation = own.iter().fold(co_simulation.clone(), |line, (from, to)| {
        replace_once(&line, from, to)
    });
    replace_once(&xml, &co_simulation, &new_co_simulation)
}

/// Packs the benchmark plant into `dir/dhn_plant.fmu` and builds
/// `dir/renumbered.fmu` from it (see the module's doc), its item
/// `setpoint` called `setpoint_name`. Returns both FMUs.
fn renumbered_fmu(dir: &Path, setpoint_name: &str) -> (PathBuf, PathBuf) {
    renumbered_fmu_with(dir, setpoint_name, "")
}

/// [`renumbered_fmu`] with `defines` (C `#define` lines) in front of the
/// wrapper's source.
fn renumbered_fmu_with(dir: &Path, setpoint_name: &str, defines: &str) -> (PathBuf, PathBuf) {
    let plant_path = plant_fmu(dir);
    let opened = Fmu::open(&plant_path).expect("opens the plant FMU");
    let md = opened.model_description();
    let item = |name| {
        md.enumeration_value("HP.mode", name)
            .expect("the plant declares the item")
    };
    let plant = Plant {
        guid: md.guid.clone(),
        mode_vr: md.variable("HP.mode").expect("HP.mode").value_reference,
        setpoint: item("setpoint"),
        reactive: item("reactive"),
    };
    let unpacked = opened.unpacked_dir();
    let read =
        |path: PathBuf| fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let plant_xml =
        String::from_utf8(read(unpacked.join("modelDescription.xml"))).expect("UTF-8 XML");

    let library = dir.join(format!("build/{MODEL_IDENTIFIER}.so"));
    let defines = format!(
        "#define MODE_VR {}u\n\
         #define OUTER_SETPOINT {OUTER_SETPOINT}\n#define OUTER_REACTIVE {OUTER_REACTIVE}\n\
         #define INNER_SETPOINT {}\n#define INNER_REACTIVE {}\n\
         #define OUTER_GUID \"renumbered-{}\"\n#define PLANT_GUID \"{}\"\n\
         #define PLANT_LIBRARY \"{PLANT_LIBRARY}\"\n{defines}",
        plant.mode_vr, plant.setpoint, plant.reactive, plant.guid, plant.guid
    );
    compile_c(&format!("{defines}{RENUMBERED_C}"), &library);
    let fmu = dir.join(format!("{MODEL_IDENTIFIER}.fmu"));
    zip_fmu(
        &fmu,
        &[
            (
                "modelDescription.xml",
                renumbered_description(&plant_xml, &plant, setpoint_name).into_bytes(),
            ),
            (
                &format!("binaries/linux64/{MODEL_IDENTIFIER}.so"),
                read(library),
            ),
            (
                "resources/network.json",
                read(unpacked.join("resources/network.json")),
            ),
            (
                &format!("resources/{PLANT_LIBRARY}"),
                read(unpacked.join("binaries/linux64/dhn_plant.so")),
            ),
        ],
    );
    (plant_path, fmu)
}

/// Steps of the short runs.
const STEPS: usize = 2;

/// The repository's `scenario` cut to [`STEPS`] steps, without plots,
/// written into `dir`.
fn short(dir: &Path, scenario: &str) -> PathBuf {
    fs::create_dir_all(dir).expect("a scenario directory");
    common::scenario_copy(dir, scenario, |s| {
        s["duration_s"] = serde_json::json!(STEPS * 900);
        s["sample_time_s"] = serde_json::json!(900);
        s["output"] = serde_json::json!({ "plots": false });
    })
}

/// `dhn run SCENARIO --out OUT --quiet [--fmu FMU]`.
fn dhn_run(scenario: &Path, out: &Path, fmu: Option<&Path>) -> std::process::Output {
    let extra: Vec<&str> = fmu.map_or_else(Vec::new, |fmu| {
        vec!["--fmu", fmu.to_str().expect("UTF-8 path")]
    });
    common::dhn_run(scenario, out, &extra)
}

#[test]
fn dhn_run_gives_the_same_results_through_an_fmu_that_numbers_the_modes_otherwise() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (plant, renumbered) = renumbered_fmu(dir.path(), "setpoint");
    let value = |fmu: &Path, item| {
        Fmu::open(fmu)
            .expect("opens")
            .model_description()
            .enumeration_value("HP.mode", item)
            .expect("the item")
    };
    assert_eq!(value(&renumbered, "setpoint"), OUTER_SETPOINT);
    assert_eq!(value(&renumbered, "reactive"), OUTER_REACTIVE);
    assert_ne!(value(&plant, "setpoint"), OUTER_SETPOINT);
    assert_ne!(value(&plant, "reactive"), OUTER_REACTIVE);

    // DMPC drives the producer in setpoint mode, DecMPC in reactive mode.
    for (name, scenario) in [
        ("dmpc", "scenarios/paper/dmpc-10h.json"),
        ("decmpc", "scenarios/paper/decmpc-10h.json"),
    ] {
        let scenario = short(&dir.path().join(name), scenario);
        let (packed, loaded) = (
            dir.path().join(name).join("packed"),
            dir.path().join(name).join("renumbered"),
        );
        for (out, fmu) in [(&packed, None), (&loaded, Some(renumbered.as_path()))] {
            let run = dhn_run(&scenario, out, fmu);
            assert!(
                run.status.success(),
                "{name}: dhn run failed: {}",
                common::text(&run.stderr)
            );
        }
        let results =
            |out: &Path| fs::read_to_string(out.join("results.csv")).expect("results.csv");
        let expected = results(&packed);
        assert_eq!(
            expected.lines().count(),
            1 + STEPS + 1,
            "{name}: a header and t_0 … t_{STEPS}"
        );
        assert_eq!(results(&loaded), expected, "{name}: the same results.csv");
    }
}

/// `dhn simulate` of `fmu` for an hour with `HP.mode` = `mode`: the output
/// CSV, or the error.
fn simulate_mode(dir: &Path, fmu: &Path, mode: &str) -> Result<String, String> {
    let settings = Settings {
        stop_time_s: 3600.0,
        step_s: 900.0,
        input: None,
        start_values: vec![format!("HP.mode={mode}").parse().expect("NAME=VALUE")],
        out: dir.join(format!(
            "{}-{mode}.csv",
            fmu.file_stem().unwrap_or_default().to_string_lossy()
        )),
        ..Settings::default()
    };
    simulate(fmu, &settings, &mut |_, _| {})
        .map(|_| fs::read_to_string(&settings.out).expect("the output CSV"))
        .map_err(|e| format!("{e:#}"))
}

#[test]
fn the_renumbered_fmu_translates_the_mode_and_rejects_the_plants_own_numbers() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (plant, renumbered) = renumbered_fmu(dir.path(), "setpoint");
    let run = |fmu: &Path, mode: &str| {
        simulate_mode(dir.path(), fmu, mode).unwrap_or_else(|e| panic!("HP.mode={mode}: {e}"))
    };
    let setpoint = run(&renumbered, "setpoint");
    assert_eq!(run(&renumbered, &OUTER_SETPOINT.to_string()), setpoint);
    assert_eq!(
        run(&plant, "setpoint"),
        setpoint,
        "the plant's own setpoint mode"
    );
    let reactive = run(&renumbered, "reactive");
    assert_eq!(
        run(&plant, "reactive"),
        reactive,
        "the plant's own reactive mode"
    );
    assert_ne!(reactive, setpoint, "the mode changes the outputs");

    let plants_setpoint = Fmu::open(&plant)
        .expect("opens")
        .model_description()
        .enumeration_value("HP.mode", "setpoint")
        .expect("setpoint");
    let e = simulate_mode(dir.path(), &renumbered, &plants_setpoint.to_string())
        .expect_err("the plant's number is no item of the renumbered FMU");
    assert!(
        e.contains(&format!(
            "HP.mode = {plants_setpoint} is not an item of ProducerMode"
        )),
        "{e}"
    );
}

#[test]
fn an_fmu_without_the_scenarios_mode_item_stops_the_run_before_it_starts() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (_, renamed) = renumbered_fmu(dir.path(), "follow");
    let scenario = short(&dir.path().join("dmpc"), "scenarios/paper/dmpc-10h.json");
    let out = dir.path().join("out");
    let run = dhn_run(&scenario, &out, Some(&renamed));
    assert!(!run.status.success(), "the run must fail");
    let stderr = common::text(&run.stderr);
    assert!(
        stderr.contains(&format!(
            "the enumeration ProducerMode of HP.mode has no item \"setpoint\"; its items are reactive ({OUTER_REACTIVE}), follow ({OUTER_SETPOINT})"
        )),
        "{stderr}"
    );
    assert!(!out.join("results.csv").exists(), "no step was taken");
}

#[test]
fn a_plant_that_ends_the_simulation_early_ends_the_run_with_its_own_status() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (_, stair) = renumbered_fmu_with(dir.path(), "setpoint", "#define TERMINATE_AT_S 1800.0\n");
    let scenario = common::scenario_copy(dir.path(), "scenarios/paper/dmpc-10h.json", |s| {
        s["duration_s"] = serde_json::json!(4 * 900);
        s["sample_time_s"] = serde_json::json!(900);
        s["output"] = serde_json::json!({ "plots": false });
    });
    let out = dir.path().join("out");
    let run = dhn_run(&scenario, &out, Some(&stair));
    let stderr = common::text(&run.stderr);
    assert!(run.status.success(), "not a failure: {stderr}");
    let message = "the plant FMU ended the simulation at t = 1800 s, after 2 of 4 steps \
                   (fmi2DoStep(900, 900) returned fmi2Discard with fmi2Terminated)";
    assert!(stderr.contains(message), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).expect("summary.json"))
            .expect("JSON");
    assert_eq!(summary["status"], "terminated_early");
    assert_eq!(summary["error"], serde_json::Value::Null);
    assert_eq!(summary["steps_done"], 2);
    assert_eq!(summary["warnings"][0], message);
    let results = fs::read_to_string(out.join("results.csv")).expect("results.csv");
    let times: Vec<&str> = results
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap_or_default())
        .collect();
    assert_eq!(
        times,
        ["0", "900", "1800"],
        "the row the plant reached, then no more"
    );
    let last = results.lines().last().expect("rows");
    assert!(last.ends_with(','), "the last row has no inputs: {last}");
}
