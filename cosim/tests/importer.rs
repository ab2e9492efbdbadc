//! The FMI 2.0 importer: modelDescription files with odd but legal content,
//! the plant FMU end to end, a C FMU of its own (variadic logging,
//! warnings, errors), an FMU with a missing function, clean-up on drop.

mod importer_support;

use std::fs;
use std::path::Path;

use cosim::fmi::{
    Causality, FmiError, Fmu, Initial, ModelDescription, SimpleTypeKind, Status, StepOutcome,
    Variability, VariableType,
};
use importer_support::{compile_c, plant_fmu, toy_fmu, toy_model_description, zip_fmu};

fn parse(xml: &str) -> ModelDescription {
    ModelDescription::parse(xml, Path::new("test.xml")).expect("a legal modelDescription")
}

fn parse_err(xml: &str) -> String {
    ModelDescription::parse(xml, Path::new("odd/modelDescription.xml"))
        .expect_err("an illegal modelDescription")
        .to_string()
}

#[test]
fn no_units_anywhere_and_no_optional_elements() {
    let md = parse(
        r#"<fmiModelDescription guid="g" modelName="m" fmiVersion="2.0">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="7" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="8"><Integer start="-3"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#,
    );
    assert_eq!(md.guid, "g");
    assert_eq!(md.variable_naming_convention, "flat");
    assert!(md.units.is_empty() && md.types.is_empty());
    assert_eq!(md.default_experiment, None);
    assert_eq!(md.model_structure.outputs, []);
    let cs = md.co_simulation.as_ref().expect("CoSimulation");
    assert!(!cs.can_handle_variable_communication_step_size && !cs.can_get_and_set_fmu_state);
    assert!(md.model_exchange.is_none());
    let y = md.variable("y").expect("y");
    assert_eq!(y.value_reference, 7);
    assert_eq!(y.variability, Variability::Continuous);
    assert_eq!(y.initial, None);
    assert!(matches!(
        y.value,
        VariableType::Real {
            unit: None,
            start: None,
            ..
        }
    ));
    let k = md.variable("k").expect("k");
    assert_eq!(k.causality, Causality::Local, "the default causality");
    assert_eq!(k.value, VariableType::Integer { start: Some(-3) });
    assert_eq!(md.outputs().len(), 1);
    assert!(md.inputs().is_empty());
}

/// Units, declared types and an enumeration whose item values are not
/// their positions.
const ENUMERATIONS_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/><DisplayUnit name="degC" offset="-273.15"/></Unit>
    <Unit name="bar"><BaseUnit kg="1" m="-1" s="-2" factor="1e5"/><DisplayUnit name="mbar" factor="1000"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode" description="how">
      <Enumeration>
        <Item name="off" value="0"/>
        <Item name="heating" value="1" description="on"/>
        <Item name="cooling" value="-1"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="Temperature"><Real unit="K" min="0" quantity="ThermodynamicTemperature"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Enumeration declaredType="Mode" start="-1"/>
    </ScalarVariable>
    <ScalarVariable name="T" valueReference="1" causality="output" initial="calculated">
      <Real declaredType="Temperature"/>
    </ScalarVariable>
    <ScalarVariable name="T_own" valueReference="2" causality="input">
      <Real declaredType="Temperature" unit="degC" start="20.5" max="400"/>
    </ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="input"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="4" causality="parameter" variability="tunable"><String start="a &amp; b"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

#[test]
fn enumerations_with_items_and_declared_units() {
    let md = parse(ENUMERATIONS_XML);
    let SimpleTypeKind::Enumeration { items, .. } = &md.simple_type("Mode").expect("Mode").kind
    else {
        panic!("Mode is an enumeration");
    };
    let items: Vec<(&str, i32)> = items.iter().map(|i| (i.name.as_str(), i.value)).collect();
    assert_eq!(items, [("off", 0), ("heating", 1), ("cooling", -1)]);
    let mode = md.variable("mode").expect("mode");
    assert_eq!(
        mode.value,
        VariableType::Enumeration {
            declared_type: "Mode".to_owned(),
            start: Some(-1)
        }
    );
    assert_eq!(mode.initial, Some(Initial::Exact));
    assert_eq!(mode.variability, Variability::Fixed);
    let VariableType::Real { unit, min, .. } = &md.variable("T").expect("T").value else {
        panic!("T is Real");
    };
    assert_eq!(unit.as_deref(), Some("K"), "the declared type's unit");
    assert_eq!(*min, Some(0.0), "the declared type's min");
    let VariableType::Real {
        unit, start, max, ..
    } = &md.variable("T_own").expect("T_own").value
    else {
        panic!("T_own is Real");
    };
    assert_eq!(
        (unit.as_deref(), *start, *max),
        (Some("degC"), Some(20.5), Some(400.0))
    );
    assert_eq!(
        md.variable("on").expect("on").value,
        VariableType::Boolean { start: Some(true) }
    );
    assert_eq!(
        md.variable("label").expect("label").value,
        VariableType::String {
            start: Some("a & b".to_owned())
        }
    );
    let bar = &md.units[1];
    assert_eq!(bar.base_unit.expect("base unit").factor, 1e5);
    assert_eq!(bar.display_units[0].factor, 1000.0);
    assert_eq!(md.units[0].display_units[0].offset, -273.15);
    let inputs: Vec<&str> = md.inputs().iter().map(|v| v.name.as_str()).collect();
    assert_eq!(inputs, ["T_own", "on"]);
}

#[test]
fn an_enumeration_item_is_set_by_its_value_not_its_position() {
    let md = parse(ENUMERATIONS_XML);
    let value = |item| md.enumeration_value("mode", item).ok();
    assert_eq!(
        [value("off"), value("heating"), value("cooling")],
        [Some(0), Some(1), Some(-1)]
    );
    let e = md
        .enumeration_value("mode", "Heating")
        .expect_err("item names are case-sensitive");
    assert!(matches!(&e, FmiError::UnknownItem(u) if u.item == "Heating"));
    assert_eq!(
        e.to_string(),
        "the enumeration Mode of mode has no item \"Heating\"; its items are off (0), heating (1), cooling (-1)"
    );
    assert!(matches!(
        md.enumeration_value("T", "off"),
        Err(FmiError::NotEnumeration {
            type_name: "Real",
            ..
        })
    ));
    assert!(matches!(
        md.enumeration_value("nope", "off"),
        Err(FmiError::UnknownVariable { ref name }) if name == "nope"
    ));
}

#[test]
fn aliases_share_a_value_reference() {
    let md = parse(
        r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <ModelVariables>
    <ScalarVariable name="x" valueReference="5" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="x_alias" valueReference="5"><Real/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="6"><Real derivative="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies="" /></Outputs>
    <Derivatives><Unknown index="3" dependencies="1 2" dependenciesKind="dependent fixed"/></Derivatives>
    <InitialUnknowns><Unknown index="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#,
    );
    assert_eq!(
        md.variable("x").map(|v| v.value_reference),
        md.variable("x_alias").map(|v| v.value_reference)
    );
    let VariableType::Real { derivative, .. } = md.variables[2].value else {
        panic!("Real");
    };
    assert_eq!(derivative, Some(1));
    let s = &md.model_structure;
    assert_eq!(s.outputs[0].dependencies, Some(vec![]));
    assert_eq!(s.derivatives[0].dependencies, Some(vec![1, 2]));
    assert_eq!(
        s.derivatives[0].dependencies_kind.as_deref(),
        Some(&["dependent".to_owned(), "fixed".to_owned()][..])
    );
    assert_eq!(s.initial_unknowns[0].dependencies, None);
}

#[test]
fn a_bom_comments_vendor_annotations_and_attributes_in_any_order() {
    let md = parse(
        "\u{feff}<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- generated -->\n\
<fmiModelDescription guid=\"{1}\" fmiVersion=\"2.0\" modelName=\"m\" numberOfEventIndicators=\"2\">\n\
  <!-- a comment between elements -->\n\
  <ModelExchange modelIdentifier=\"me\" canGetAndSetFMUstate=\"1\"/>\n\
  <VendorAnnotations><Tool name=\"x\"><anything goes=\"here\"/></Tool></VendorAnnotations>\n\
  <DefaultExperiment stepSize=\"0.5\" stopTime=\"10\"/>\n\
  <ModelVariables>\n\
    <ScalarVariable causality=\"input\" valueReference=\"0\" name=\"u\">\n\
      <!-- inside a variable -->\n\
      <Real start=\"1e-3\"/>\n\
      <Annotations/>\n\
    </ScalarVariable>\n\
  </ModelVariables>\n\
</fmiModelDescription>\n",
    );
    assert_eq!(md.guid, "{1}");
    assert_eq!(md.number_of_event_indicators, 2);
    assert!(md.co_simulation.is_none());
    assert!(
        md.model_exchange
            .as_ref()
            .expect("ME")
            .can_get_and_set_fmu_state
    );
    let de = md.default_experiment.expect("DefaultExperiment");
    assert_eq!(
        (de.start_time, de.stop_time, de.step_size),
        (None, Some(10.0), Some(0.5))
    );
    assert!(matches!(
        md.variable("u").expect("u").value,
        VariableType::Real { start: Some(s), .. } if s == 1e-3
    ));
}

#[test]
fn errors_name_the_file_line_element_attribute_and_value() {
    let var = |attrs: &str, body: &str| {
        format!(
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n<ModelVariables>\n\
             <ScalarVariable name=\"v\" {attrs}>{body}</ScalarVariable>\n</ModelVariables>\n</fmiModelDescription>"
        )
    };
    let e = parse_err(&var("valueReference=\"-1\"", "<Real/>"));
    assert!(e.starts_with("odd/modelDescription.xml: line 3"), "{e}");
    assert!(
        e.contains("<ScalarVariable name=\"v\"> attribute valueReference=\"-1\""),
        "{e}"
    );
    let e = parse_err(&var("valueReference=\"1\"", "<Real start=\"warm\"/>"));
    assert!(
        e.contains("<Real> attribute start=\"warm\": expected a real number"),
        "{e}"
    );
    let e = parse_err(&var("valueReference=\"1\" causality=\"outptu\"", "<Real/>"));
    assert!(e.contains("causality=\"outptu\""), "{e}");
    let e = parse_err(&var("valueReference=\"1\"", ""));
    assert!(e.contains("no type element"), "{e}");
    let e = parse_err(&var("valueReference=\"1\"", "<Real/><Integer/>"));
    assert!(e.contains("second type element <Integer>"), "{e}");
    let e = parse_err(&var(
        "valueReference=\"1\"",
        "<Enumeration declaredType=\"Nope\"/>",
    ));
    assert!(e.contains("declaredType=\"Nope\">: no such type"), "{e}");
    let e = parse_err(&var("", "<Real/>"));
    assert!(
        e.contains("lacks the required attribute valueReference"),
        "{e}"
    );
    let e = parse_err("<fmiModelDescription fmiVersion=\"3.0\" modelName=\"m\" guid=\"g\"/>");
    assert!(e.contains("fmiVersion=\"3.0\""), "{e}");
    let e = parse_err(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\"><ModelVariables>",
    );
    assert!(e.contains("not closed") || e.contains("malformed"), "{e}");
    let e = parse_err(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\"><ModelVariables/>\
         <ModelStructure><Outputs><Unknown index=\"1\"/></Outputs></ModelStructure></fmiModelDescription>",
    );
    assert!(
        e.contains("index=\"1\": expected a variable index from 1 to 0"),
        "{e}"
    );
}

/// The plant's outputs after initialization, by name.
fn outputs(instance: &mut cosim::fmi::Instance, md: &ModelDescription) -> Vec<(String, f64)> {
    let vars = md.outputs();
    let vrs: Vec<u32> = vars.iter().map(|v| v.value_reference).collect();
    let mut values = vec![0.0; vrs.len()];
    instance.get_real(&vrs, &mut values).expect("fmi2GetReal");
    vars.iter().map(|v| v.name.clone()).zip(values).collect()
}

#[test]
fn the_plant_fmu_runs_through_the_importer_and_outlives_its_fmu_value() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = Fmu::open(&plant_fmu(dir.path())).expect("opens the plant FMU");
    let md = fmu.model_description().clone();
    assert_eq!(md.model_name, "dhn_plant");
    assert!(md.co_simulation.is_some() && md.model_exchange.is_some());
    assert!(md.variable("A.T_b").is_some());
    let unpacked = fmu.unpacked_dir().to_owned();
    assert!(unpacked.join("resources/network.json").is_file());
    assert!(fmu.resource_uri().starts_with("file:///"));

    let mut a = fmu.instantiate("a").expect("instantiates");
    let mut b = fmu
        .instantiate("b")
        .expect("a second instance in the same process");
    drop(fmu);
    assert!(unpacked.is_dir(), "the instances keep the unpacked FMU");

    let t_amb = md.variable("T_amb").expect("T_amb").value_reference;
    let mode = md.variable("HP.mode").expect("HP.mode").value_reference;
    let setpoint = md
        .enumeration_value("HP.mode", "setpoint")
        .expect("HP.mode has the item setpoint");
    for inst in [&mut a, &mut b] {
        inst.setup_experiment(0.0, Some(3600.0)).expect("setup");
        inst.set_integer(&[mode], &[setpoint])
            .expect("HP.mode = setpoint");
        inst.enter_initialization_mode().expect("enter");
        inst.exit_initialization_mode().expect("exit");
    }
    b.set_real(&[t_amb], &[250.0])
        .expect("a colder ambient for b");
    for k in 0..4 {
        let t = f64::from(k) * 900.0;
        assert_eq!(
            a.do_step(t, 900.0).expect("a steps"),
            StepOutcome::Completed
        );
        assert_eq!(
            b.do_step(t, 900.0).expect("b steps"),
            StepOutcome::Completed
        );
    }
    let (ya, yb) = (outputs(&mut a, &md), outputs(&mut b, &md));
    let tb = |y: &[(String, f64)]| y.iter().find(|(n, _)| n == "A.T_b").map(|(_, v)| *v);
    let (tba, tbb) = (tb(&ya).expect("A.T_b"), tb(&yb).expect("A.T_b"));
    assert!((273.0..373.0).contains(&tba), "A.T_b = {tba} K");
    assert!(
        tbb < tba,
        "the colder ambient cools building A: {tbb} < {tba}"
    );
    let mut mode_value = [0];
    a.get_integer(&[mode], &mut mode_value)
        .expect("read HP.mode");
    assert_eq!(mode_value, [setpoint]);
    a.terminate().expect("terminate");
    drop(a);
    assert!(unpacked.is_dir(), "b still holds the unpacked FMU");
    drop(b);
    assert!(
        !unpacked.exists(),
        "the last instance removes the unpacked FMU"
    );
}

#[test]
fn an_fmi2_error_of_the_plant_carries_its_log_and_warnings_are_kept() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = Fmu::open(&plant_fmu(dir.path())).expect("opens");
    let md = fmu.model_description();
    let t_amb = md.variable("T_amb").expect("T_amb").value_reference;
    let mut inst = fmu.instantiate("plant").expect("instantiates");
    inst.setup_experiment(0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.exit_initialization_mode().expect("exit");
    assert!(inst.take_warnings().is_empty());

    let e = inst
        .set_real(&[t_amb], &[5000.0])
        .expect_err("5000 K is no ambient");
    let FmiError::Call {
        function,
        status,
        log,
    } = &e
    else {
        panic!("a Call error, got {e:?}");
    };
    assert_eq!((*function, *status), ("fmi2SetReal", Status::Error));
    assert!(
        log.iter()
            .any(|l| l.contains("T_amb") && l.starts_with("[Error]")),
        "{log:?}"
    );
    let shown = e.to_string();
    assert!(
        shown.starts_with("fmi2SetReal returned Error; the FMU logged:"),
        "{shown}"
    );
    assert!(shown.contains("T_amb = 5000 K"), "{shown}");
    assert!(
        inst.take_warnings().is_empty(),
        "the error's lines are in the error only"
    );

    let e = inst
        .set_real(&[t_amb, 0], &[270.0])
        .expect_err("lengths differ");
    assert!(
        matches!(
            e,
            FmiError::Length {
                value_references: 2,
                values: 1,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_c_fmu_logs_formatted_messages_warns_and_fails_mid_run() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = Fmu::open(&toy_fmu(dir.path(), "")).expect("opens the toy FMU");
    let e = fmu
        .instantiate("refuse")
        .expect_err("the toy refuses that name");
    assert!(
        matches!(&e, FmiError::Instantiate { name, log } if name == "refuse"
            && log == &["[Error] logStatusError: cannot instantiate refuse: type 1, GUID {toy-guid}"]),
        "{e:?}"
    );

    let mut inst = fmu.instantiate("toy").expect("instantiates");
    inst.set_integer(&[3], &[3]).expect("fail_at = 3");
    inst.setup_experiment(0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.exit_initialization_mode().expect("exit");
    inst.set_real(&[0], &[-2.5]).expect("a warning is Ok");
    assert_eq!(
        inst.take_warnings(),
        ["[Warning] logStatusWarning: u = -2.5 is negative; the integral decreases"]
    );
    assert!(inst.take_warnings().is_empty(), "taken once");
    assert_eq!(
        inst.do_step(0.0, 0.5).expect("step 1"),
        StepOutcome::Completed
    );
    assert_eq!(
        inst.do_step(0.5, 0.5).expect("step 2"),
        StepOutcome::Completed
    );
    let e = inst.do_step(1.0, 0.5).expect_err("step 3 fails");
    assert_eq!(
        e.to_string(),
        "fmi2DoStep returned Error; the FMU logged:\n  [Error] logStatusError: step 3 from t = 1 s \
         (h = 0.5 s) fails on purpose: fail_at reached"
    );
    let (mut x, mut steps, mut positive) = ([0.0; 2], [0], [true]);
    inst.get_real(&[1, 1], &mut x).expect("x and its alias");
    inst.get_integer(&[2], &mut steps).expect("steps");
    inst.get_boolean(&[4], &mut positive).expect("positive");
    assert_eq!((x, steps, positive), ([-2.5, -2.5], [2], [false]));
    let e = inst.get_real(&[9], &mut [0.0]).expect_err("unknown VR");
    assert!(e.to_string().contains("unknown value reference 9"), "{e}");
}

#[test]
fn an_fmu_missing_a_function_is_an_error_naming_it_and_the_library() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let library = dir.path().join("build/toy.so");
    compile_c(
        "const char *fmi2GetVersion(void) { return \"2.0\"; }\n",
        &library,
    );
    let fmu = dir.path().join("partial.fmu");
    zip_fmu(
        &fmu,
        &[
            (
                "modelDescription.xml",
                toy_model_description("").into_bytes(),
            ),
            (
                "binaries/linux64/toy.so",
                fs::read(&library).expect("library"),
            ),
        ],
    );
    let e = Fmu::open(&fmu).expect_err("functions are missing");
    let FmiError::MissingFunction { library, name } = &e else {
        panic!("MissingFunction, got {e:?}");
    };
    assert_eq!(
        *name, "fmi2GetTypesPlatform",
        "the first one the importer needs"
    );
    assert!(
        library.ends_with("binaries/linux64/toy.so"),
        "{}",
        library.display()
    );
    assert!(
        e.to_string()
            .contains("does not export fmi2GetTypesPlatform"),
        "{e}"
    );
}

#[test]
fn unusable_archives_are_errors_naming_the_file_and_entry() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let missing = dir.path().join("none.fmu");
    assert!(matches!(Fmu::open(&missing), Err(FmiError::Io { path, .. }) if path == missing));

    let not_zip = dir.path().join("text.fmu");
    fs::write(&not_zip, "not a zip").expect("write");
    assert!(matches!(Fmu::open(&not_zip), Err(FmiError::Zip { .. })));

    let no_md = dir.path().join("empty.fmu");
    zip_fmu(&no_md, &[("resources/x.txt", b"x".to_vec())]);
    let e = Fmu::open(&no_md).expect_err("no modelDescription.xml");
    assert!(
        e.to_string().ends_with("has no modelDescription.xml"),
        "{e}"
    );

    let no_binary = dir.path().join("nobin.fmu");
    zip_fmu(
        &no_binary,
        &[(
            "modelDescription.xml",
            toy_model_description("").into_bytes(),
        )],
    );
    let e = Fmu::open(&no_binary).expect_err("no binary");
    assert!(
        e.to_string().ends_with("has no binaries/linux64/toy.so"),
        "{e}"
    );

    let me_only = dir.path().join("me.fmu");
    let xml = toy_model_description("")
        .replace(
            "<CoSimulation modelIdentifier=\"toy\"",
            "<ModelExchange modelIdentifier=\"toy\"",
        )
        .replace(" canHandleVariableCommunicationStepSize=\"true\"", "");
    zip_fmu(&me_only, &[("modelDescription.xml", xml.into_bytes())]);
    let fmu = Fmu::open(&me_only).expect("a Model Exchange FMU opens");
    assert!(matches!(
        fmu.instantiate("x"),
        Err(FmiError::NotCoSimulation)
    ));
}
