//! The reader of `modelDescription.xml`: the element tree of [`super::xml`]
//! into the typed structs of [`super`], every error naming the line, the
//! element, the attribute and the value.

use std::str::FromStr;

use super::super::xml::Element;
use super::*;

type Parsed<T> = Result<T, String>;

pub(super) fn from_root(root: &Element) -> Parsed<ModelDescription> {
    if root.name != "fmiModelDescription" {
        return Err(format!(
            "line {}: the root element is <{}>, expected <fmiModelDescription>",
            root.line, root.name
        ));
    }
    let fmi_version = required(root, "fmiVersion")?;
    if !fmi_version.starts_with("2.") {
        return Err(format!(
            "line {}: <fmiModelDescription fmiVersion=\"{fmi_version}\">: expected FMI 2.0",
            root.line
        ));
    }
    let types = match root.child("TypeDefinitions") {
        Some(t) => t
            .children_named("SimpleType")
            .map(simple_type)
            .collect::<Parsed<Vec<_>>>()?,
        None => Vec::new(),
    };
    let variables = match root.child("ModelVariables") {
        Some(vars) => vars
            .children_named("ScalarVariable")
            .map(|v| scalar_variable(v, &types))
            .collect::<Parsed<Vec<_>>>()?,
        None => Vec::new(),
    };
    check_unique_names(root, &variables)?;
    let model_structure = match root.child("ModelStructure") {
        Some(s) => model_structure(s, variables.len())?,
        None => ModelStructure::default(),
    };
    Ok(ModelDescription {
        fmi_version,
        model_name: required(root, "modelName")?,
        guid: required(root, "guid")?,
        description: optional(root, "description"),
        author: optional(root, "author"),
        version: optional(root, "version"),
        generation_tool: optional(root, "generationTool"),
        variable_naming_convention: optional(root, "variableNamingConvention")
            .unwrap_or_else(|| "flat".to_owned()),
        number_of_event_indicators: parsed(root, "numberOfEventIndicators", "an unsigned integer")?
            .unwrap_or(0),
        co_simulation: root.child("CoSimulation").map(co_simulation).transpose()?,
        model_exchange: root
            .child("ModelExchange")
            .map(model_exchange)
            .transpose()?,
        units: match root.child("UnitDefinitions") {
            Some(u) => u
                .children_named("Unit")
                .map(unit)
                .collect::<Parsed<Vec<_>>>()?,
            None => Vec::new(),
        },
        types,
        log_categories: root
            .child("LogCategories")
            .map(|c| {
                c.children_named("Category")
                    .map(|c| Ok((required(c, "name")?, optional(c, "description"))))
                    .collect::<Parsed<Vec<_>>>()
            })
            .transpose()?
            .unwrap_or_default(),
        default_experiment: root
            .child("DefaultExperiment")
            .map(default_experiment)
            .transpose()?,
        by_name: ModelDescription::index_names(&variables),
        variables,
        model_structure,
    })
}

fn check_unique_names(root: &Element, variables: &[ScalarVariable]) -> Parsed<()> {
    let mut names: Vec<&str> = variables.iter().map(|v| v.name.as_str()).collect();
    names.sort_unstable();
    match names.windows(2).find(|w| w[0] == w[1]) {
        Some(w) => Err(format!(
            "line {}: <ModelVariables>: two variables are called \"{}\"; names must be unique",
            root.child("ModelVariables").map_or(root.line, |e| e.line),
            w[0]
        )),
        None => Ok(()),
    }
}

fn co_simulation(e: &Element) -> Parsed<CoSimulation> {
    Ok(CoSimulation {
        model_identifier: required(e, "modelIdentifier")?,
        needs_execution_tool: flag(e, "needsExecutionTool")?,
        can_handle_variable_communication_step_size: flag(
            e,
            "canHandleVariableCommunicationStepSize",
        )?,
        can_interpolate_inputs: flag(e, "canInterpolateInputs")?,
        max_output_derivative_order: parsed(e, "maxOutputDerivativeOrder", "an unsigned integer")?
            .unwrap_or(0),
        can_run_asynchronuously: flag(e, "canRunAsynchronuously")?,
        can_be_instantiated_only_once_per_process: flag(e, "canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: flag(e, "canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: flag(e, "canGetAndSetFMUstate")?,
        can_serialize_fmu_state: flag(e, "canSerializeFMUstate")?,
        provides_directional_derivative: flag(e, "providesDirectionalDerivative")?,
    })
}

fn model_exchange(e: &Element) -> Parsed<ModelExchange> {
    Ok(ModelExchange {
        model_identifier: required(e, "modelIdentifier")?,
        needs_execution_tool: flag(e, "needsExecutionTool")?,
        completed_integrator_step_not_needed: flag(e, "completedIntegratorStepNotNeeded")?,
        can_be_instantiated_only_once_per_process: flag(e, "canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: flag(e, "canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: flag(e, "canGetAndSetFMUstate")?,
        can_serialize_fmu_state: flag(e, "canSerializeFMUstate")?,
        provides_directional_derivative: flag(e, "providesDirectionalDerivative")?,
    })
}

fn unit(e: &Element) -> Parsed<Unit> {
    let base_unit = match e.child("BaseUnit") {
        Some(b) => {
            let exp = |name| parsed::<i32>(b, name, "an integer").map(Option::unwrap_or_default);
            Some(BaseUnit {
                kg: exp("kg")?,
                m: exp("m")?,
                s: exp("s")?,
                a: exp("A")?,
                k: exp("K")?,
                mol: exp("mol")?,
                cd: exp("cd")?,
                rad: exp("rad")?,
                factor: parsed(b, "factor", "a real number")?.unwrap_or(1.0),
                offset: parsed(b, "offset", "a real number")?.unwrap_or(0.0),
            })
        }
        None => None,
    };
    let display_units = e
        .children_named("DisplayUnit")
        .map(|d| {
            Ok(DisplayUnit {
                name: required(d, "name")?,
                factor: parsed(d, "factor", "a real number")?.unwrap_or(1.0),
                offset: parsed(d, "offset", "a real number")?.unwrap_or(0.0),
            })
        })
        .collect::<Parsed<Vec<_>>>()?;
    Ok(Unit {
        name: required(e, "name")?,
        base_unit,
        display_units,
    })
}

const TYPE_ELEMENTS: [&str; 5] = ["Real", "Integer", "Boolean", "String", "Enumeration"];

/// The single type child of a SimpleType or ScalarVariable.
fn type_child<'a>(e: &'a Element, what: &str) -> Parsed<&'a Element> {
    let mut found = e
        .children
        .iter()
        .filter(|c| TYPE_ELEMENTS.contains(&c.name.as_str()));
    match (found.next(), found.next()) {
        (Some(t), None) => Ok(t),
        (None, _) => Err(format!(
            "line {}: {what} has no type element: expected exactly one of <Real>, <Integer>, <Boolean>, <String>, <Enumeration>",
            e.line
        )),
        (Some(_), Some(second)) => Err(format!(
            "line {}: {what} has a second type element <{}>: expected exactly one",
            second.line, second.name
        )),
    }
}

fn simple_type(e: &Element) -> Parsed<SimpleType> {
    let name = required(e, "name")?;
    let what = format!("<SimpleType name=\"{name}\">");
    let t = type_child(e, &what)?;
    let kind = match t.name.as_str() {
        "Real" => SimpleTypeKind::Real {
            quantity: optional(t, "quantity"),
            unit: optional(t, "unit"),
            display_unit: optional(t, "displayUnit"),
            min: parsed(t, "min", "a real number")?,
            max: parsed(t, "max", "a real number")?,
            nominal: parsed(t, "nominal", "a real number")?,
        },
        "Integer" => SimpleTypeKind::Integer {
            quantity: optional(t, "quantity"),
            min: parsed(t, "min", "an integer")?,
            max: parsed(t, "max", "an integer")?,
        },
        "Boolean" => SimpleTypeKind::Boolean,
        "String" => SimpleTypeKind::String,
        _ => SimpleTypeKind::Enumeration {
            quantity: optional(t, "quantity"),
            items: t
                .children_named("Item")
                .map(|i| {
                    Ok(EnumerationItem {
                        name: required(i, "name")?,
                        value: parsed(i, "value", "an integer")?
                            .ok_or_else(|| missing(i, "value"))?,
                        description: optional(i, "description"),
                    })
                })
                .collect::<Parsed<Vec<_>>>()?,
        },
    };
    Ok(SimpleType {
        name,
        description: optional(e, "description"),
        kind,
    })
}

fn scalar_variable(e: &Element, types: &[SimpleType]) -> Parsed<ScalarVariable> {
    let name = required(e, "name")?;
    let what = format!("<ScalarVariable name=\"{name}\">");
    let value_reference = parsed(e, "valueReference", "an unsigned 32-bit integer")?
        .ok_or_else(|| missing(e, "valueReference"))?;
    let causality = match optional(e, "causality").as_deref() {
        None | Some("local") => Causality::Local,
        Some("parameter") => Causality::Parameter,
        Some("calculatedParameter") => Causality::CalculatedParameter,
        Some("input") => Causality::Input,
        Some("output") => Causality::Output,
        Some("independent") => Causality::Independent,
        Some(other) => {
            return Err(bad_value(
                e,
                "causality",
                other,
                "parameter, calculatedParameter, input, output, local or independent",
            ))
        }
    };
    let variability = match optional(e, "variability").as_deref() {
        None | Some("continuous") => Variability::Continuous,
        Some("constant") => Variability::Constant,
        Some("fixed") => Variability::Fixed,
        Some("tunable") => Variability::Tunable,
        Some("discrete") => Variability::Discrete,
        Some(other) => {
            return Err(bad_value(
                e,
                "variability",
                other,
                "constant, fixed, tunable, discrete or continuous",
            ))
        }
    };
    let initial = match optional(e, "initial").as_deref() {
        None => None,
        Some("exact") => Some(Initial::Exact),
        Some("approx") => Some(Initial::Approx),
        Some("calculated") => Some(Initial::Calculated),
        Some(other) => {
            return Err(bad_value(
                e,
                "initial",
                other,
                "exact, approx or calculated",
            ))
        }
    };
    let t = type_child(e, &what)?;
    let declared_type = optional(t, "declaredType");
    let declared = match &declared_type {
        Some(d) => Some(types.iter().find(|s| &s.name == d).ok_or_else(|| {
            format!(
                "line {}: {what} <{} declaredType=\"{d}\">: no such type in <TypeDefinitions>",
                t.line, t.name
            )
        })?),
        None => None,
    };
    let value = match t.name.as_str() {
        "Real" => {
            let (d_unit, d_display, d_min, d_max, d_nominal) = match declared.map(|d| &d.kind) {
                Some(SimpleTypeKind::Real {
                    unit,
                    display_unit,
                    min,
                    max,
                    nominal,
                    ..
                }) => (unit.clone(), display_unit.clone(), *min, *max, *nominal),
                Some(_) => return Err(type_mismatch(t, &what, declared_type.as_deref())),
                None => (None, None, None, None, None),
            };
            VariableType::Real {
                unit: optional(t, "unit").or(d_unit),
                display_unit: optional(t, "displayUnit").or(d_display),
                start: parsed(t, "start", "a real number")?,
                derivative: parsed(t, "derivative", "an unsigned integer")?,
                min: parsed(t, "min", "a real number")?.or(d_min),
                max: parsed(t, "max", "a real number")?.or(d_max),
                nominal: parsed(t, "nominal", "a real number")?.or(d_nominal),
                reinit: flag(t, "reinit")?,
                declared_type,
            }
        }
        "Integer" => {
            if !matches!(
                declared.map(|d| &d.kind),
                None | Some(SimpleTypeKind::Integer { .. })
            ) {
                return Err(type_mismatch(t, &what, declared_type.as_deref()));
            }
            VariableType::Integer {
                start: parsed(t, "start", "an integer")?,
            }
        }
        "Boolean" => {
            if !matches!(
                declared.map(|d| &d.kind),
                None | Some(SimpleTypeKind::Boolean)
            ) {
                return Err(type_mismatch(t, &what, declared_type.as_deref()));
            }
            VariableType::Boolean {
                start: boolean(t, "start")?,
            }
        }
        "String" => {
            if !matches!(
                declared.map(|d| &d.kind),
                None | Some(SimpleTypeKind::String)
            ) {
                return Err(type_mismatch(t, &what, declared_type.as_deref()));
            }
            VariableType::String {
                start: optional(t, "start"),
            }
        }
        _ => match (declared_type, declared.map(|d| &d.kind)) {
            (Some(d), Some(SimpleTypeKind::Enumeration { .. })) => VariableType::Enumeration {
                declared_type: d,
                start: parsed(t, "start", "an integer")?,
            },
            (None, _) => return Err(missing(t, "declaredType")),
            (Some(d), _) => return Err(type_mismatch(t, &what, Some(&d))),
        },
    };
    Ok(ScalarVariable {
        name,
        value_reference,
        description: optional(e, "description"),
        causality,
        variability,
        initial,
        value,
    })
}

fn type_mismatch(t: &Element, what: &str, declared: Option<&str>) -> String {
    format!(
        "line {}: {what} <{} declaredType=\"{}\">: the declared type is not a{} {} type",
        t.line,
        t.name,
        declared.unwrap_or_default(),
        if t.name == "Integer" || t.name == "Enumeration" {
            "n"
        } else {
            ""
        },
        t.name
    )
}

fn model_structure(e: &Element, n_variables: usize) -> Parsed<ModelStructure> {
    let list = |name: &str| -> Parsed<Vec<Unknown>> {
        match e.child(name) {
            Some(l) => l
                .children_named("Unknown")
                .map(|u| unknown(u, n_variables))
                .collect(),
            None => Ok(Vec::new()),
        }
    };
    Ok(ModelStructure {
        outputs: list("Outputs")?,
        derivatives: list("Derivatives")?,
        initial_unknowns: list("InitialUnknowns")?,
    })
}

fn unknown(e: &Element, n_variables: usize) -> Parsed<Unknown> {
    let in_range = |i: u32| usize::try_from(i).is_ok_and(|i| (1..=n_variables).contains(&i));
    let index: u32 =
        parsed(e, "index", "an unsigned integer")?.ok_or_else(|| missing(e, "index"))?;
    if !in_range(index) {
        return Err(bad_value(
            e,
            "index",
            &index.to_string(),
            &format!("a variable index from 1 to {n_variables}"),
        ));
    }
    let dependencies = match e.attr("dependencies") {
        Some(text) => {
            let deps = text
                .split_whitespace()
                .map(|d| d.parse::<u32>().ok().filter(|&i| in_range(i)))
                .collect::<Option<Vec<u32>>>()
                .ok_or_else(|| {
                    bad_value(
                        e,
                        "dependencies",
                        text,
                        &format!("variable indices from 1 to {n_variables}"),
                    )
                })?;
            Some(deps)
        }
        None => None,
    };
    Ok(Unknown {
        index,
        dependencies,
        dependencies_kind: e
            .attr("dependenciesKind")
            .map(|k| k.split_whitespace().map(str::to_owned).collect()),
    })
}

fn default_experiment(e: &Element) -> Parsed<DefaultExperiment> {
    Ok(DefaultExperiment {
        start_time: parsed(e, "startTime", "a real number")?,
        stop_time: parsed(e, "stopTime", "a real number")?,
        tolerance: parsed(e, "tolerance", "a real number")?,
        step_size: parsed(e, "stepSize", "a real number")?,
    })
}

/// `<e name="…">` for messages: the element with its `name` if it has one.
fn describe(e: &Element) -> String {
    match e.attr("name") {
        Some(name) => format!("<{} name=\"{name}\">", e.name),
        None => format!("<{}>", e.name),
    }
}

fn missing(e: &Element, attr: &str) -> String {
    format!(
        "line {}: {} lacks the required attribute {attr}",
        e.line,
        describe(e)
    )
}

fn bad_value(e: &Element, attr: &str, value: &str, expected: &str) -> String {
    format!(
        "line {}: {} attribute {attr}=\"{value}\": expected {expected}",
        e.line,
        describe(e)
    )
}

fn required(e: &Element, attr: &str) -> Parsed<String> {
    e.attr(attr)
        .map(str::to_owned)
        .ok_or_else(|| missing(e, attr))
}

fn optional(e: &Element, attr: &str) -> Option<String> {
    e.attr(attr).map(str::to_owned)
}

fn parsed<T: FromStr>(e: &Element, attr: &str, expected: &str) -> Parsed<Option<T>> {
    match e.attr(attr) {
        None => Ok(None),
        Some(text) => text
            .trim()
            .parse()
            .map(Some)
            .map_err(|_| bad_value(e, attr, text, expected)),
    }
}

/// An `xs:boolean` attribute (`true`, `false`, `1`, `0`).
fn boolean(e: &Element, attr: &str) -> Parsed<Option<bool>> {
    match e.attr(attr).map(str::trim) {
        None => Ok(None),
        Some("true" | "1") => Ok(Some(true)),
        Some("false" | "0") => Ok(Some(false)),
        Some(other) => Err(bad_value(e, attr, other, "true or false")),
    }
}

/// A capability flag: `false` when absent.
fn flag(e: &Element, attr: &str) -> Parsed<bool> {
    boolean(e, attr).map(Option::unwrap_or_default)
}
