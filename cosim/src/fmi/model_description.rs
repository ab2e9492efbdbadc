//! `modelDescription.xml` of FMI 2.0 as typed structs (FMI 2.0.4 §2.2).
//!
//! The reader is lenient where the standard is: attributes in any order,
//! optional elements and attributes absent (defaults as in the schema),
//! comments, a byte-order mark, unknown elements and attributes (vendor
//! annotations) ignored. It is strict where a mistake would make the FMU
//! unusable: a malformed number, a variable without exactly one type
//! element, an enumeration variable whose type is not defined, a
//! ModelStructure index out of range. Every error names the line, the
//! element, the attribute and the value.

use std::path::Path;
use std::str::FromStr;

use super::xml::{self, Element};
use super::FmiError;

/// The parsed `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion` (`"2.0"`).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`, handed to `fmi2Instantiate`.
    pub guid: String,
    /// `description`.
    pub description: Option<String>,
    /// `author`.
    pub author: Option<String>,
    /// `version` of the model.
    pub version: Option<String>,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// `variableNamingConvention` (`flat` when absent).
    pub variable_naming_convention: String,
    /// `numberOfEventIndicators` (0 when absent).
    pub number_of_event_indicators: u32,
    /// The `<CoSimulation>` element, if the FMU supports Co-Simulation.
    pub co_simulation: Option<CoSimulation>,
    /// The `<ModelExchange>` element, if the FMU supports Model Exchange.
    pub model_exchange: Option<ModelExchange>,
    /// `<UnitDefinitions>`.
    pub units: Vec<Unit>,
    /// `<TypeDefinitions>`.
    pub types: Vec<SimpleType>,
    /// `<LogCategories>`: (name, description).
    pub log_categories: Vec<(String, Option<String>)>,
    /// `<DefaultExperiment>`.
    pub default_experiment: Option<DefaultExperiment>,
    /// `<ModelVariables>`, in document order (ModelStructure indices are
    /// 1-based positions in this list).
    pub variables: Vec<ScalarVariable>,
    /// `<ModelStructure>`.
    pub model_structure: ModelStructure,
}

/// The `<CoSimulation>` element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoSimulation {
    /// `modelIdentifier`: the shared library's file stem.
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (sic, as the standard spells it).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

/// The `<ModelExchange>` element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelExchange {
    /// `modelIdentifier`.
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `completedIntegratorStepNotNeeded`.
    pub completed_integrator_step_not_needed: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

/// A `<Unit>` of `<UnitDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// `name`, e.g. `"K"`.
    pub name: String,
    /// `<BaseUnit>`, if given.
    pub base_unit: Option<BaseUnit>,
    /// `<DisplayUnit>`s: value in display unit = factor · value + offset.
    pub display_units: Vec<DisplayUnit>,
}

/// `<BaseUnit>`: exponents of the SI base units, factor and offset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseUnit {
    /// Exponent of kg.
    pub kg: i32,
    /// Exponent of m.
    pub m: i32,
    /// Exponent of s.
    pub s: i32,
    /// Exponent of A.
    pub a: i32,
    /// Exponent of K.
    pub k: i32,
    /// Exponent of mol.
    pub mol: i32,
    /// Exponent of cd.
    pub cd: i32,
    /// Exponent of rad.
    pub rad: i32,
    /// `factor` (1 when absent).
    pub factor: f64,
    /// `offset` (0 when absent).
    pub offset: f64,
}

/// `<DisplayUnit>`.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    /// `name`, e.g. `"degC"`.
    pub name: String,
    /// `factor` (1 when absent).
    pub factor: f64,
    /// `offset` (0 when absent).
    pub offset: f64,
}

/// A `<SimpleType>` of `<TypeDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    /// `name`, referenced by variables' `declaredType`.
    pub name: String,
    /// `description`.
    pub description: Option<String>,
    /// The type element.
    pub kind: SimpleTypeKind,
}

/// The type element of a `<SimpleType>`.
#[derive(Debug, Clone, PartialEq)]
pub enum SimpleTypeKind {
    /// `<Real>`.
    Real {
        /// `quantity`.
        quantity: Option<String>,
        /// `unit`.
        unit: Option<String>,
        /// `displayUnit`.
        display_unit: Option<String>,
        /// `min`.
        min: Option<f64>,
        /// `max`.
        max: Option<f64>,
        /// `nominal`.
        nominal: Option<f64>,
    },
    /// `<Integer>`.
    Integer {
        /// `quantity`.
        quantity: Option<String>,
        /// `min`.
        min: Option<i32>,
        /// `max`.
        max: Option<i32>,
    },
    /// `<Boolean>`.
    Boolean,
    /// `<String>`.
    String,
    /// `<Enumeration>` with its items.
    Enumeration {
        /// `quantity`.
        quantity: Option<String>,
        /// `<Item>`s.
        items: Vec<EnumerationItem>,
    },
}

/// An `<Item>` of an enumeration type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumerationItem {
    /// `name`.
    pub name: String,
    /// `value`.
    pub value: i32,
    /// `description`.
    pub description: Option<String>,
}

/// `<DefaultExperiment>`: every attribute optional.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DefaultExperiment {
    /// `startTime` [s].
    pub start_time: Option<f64>,
    /// `stopTime` [s].
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize` [s].
    pub step_size: Option<f64>,
}

/// `causality` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Causality {
    /// `parameter`.
    Parameter,
    /// `calculatedParameter`.
    CalculatedParameter,
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `local` (the default).
    #[default]
    Local,
    /// `independent`.
    Independent,
}

/// `variability` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Variability {
    /// `constant`.
    Constant,
    /// `fixed`.
    Fixed,
    /// `tunable`.
    Tunable,
    /// `discrete`.
    Discrete,
    /// `continuous` (the default).
    #[default]
    Continuous,
}

/// `initial` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// `exact`.
    Exact,
    /// `approx`.
    Approx,
    /// `calculated`.
    Calculated,
}

/// A `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    /// `name`.
    pub name: String,
    /// `valueReference` (aliases share one).
    pub value_reference: u32,
    /// `description`.
    pub description: Option<String>,
    /// `causality` (`local` when absent).
    pub causality: Causality,
    /// `variability` (`continuous` when absent).
    pub variability: Variability,
    /// `initial`, if given.
    pub initial: Option<Initial>,
    /// The type element and its attributes.
    pub value: VariableType,
}

/// The type element of a `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableType {
    /// `<Real>`.
    Real {
        /// `declaredType`.
        declared_type: Option<String>,
        /// `unit`, else the declared type's unit.
        unit: Option<String>,
        /// `displayUnit`, else the declared type's.
        display_unit: Option<String>,
        /// `start`.
        start: Option<f64>,
        /// `derivative`: 1-based index of the state this is the
        /// derivative of.
        derivative: Option<u32>,
        /// `min`, else the declared type's.
        min: Option<f64>,
        /// `max`, else the declared type's.
        max: Option<f64>,
        /// `nominal`, else the declared type's.
        nominal: Option<f64>,
        /// `reinit`.
        reinit: bool,
    },
    /// `<Integer>`.
    Integer {
        /// `start`.
        start: Option<i32>,
    },
    /// `<Boolean>`.
    Boolean {
        /// `start`.
        start: Option<bool>,
    },
    /// `<String>`.
    String {
        /// `start`.
        start: Option<String>,
    },
    /// `<Enumeration>`.
    Enumeration {
        /// `declaredType` (required; an enumeration of `<TypeDefinitions>`).
        declared_type: String,
        /// `start`.
        start: Option<i32>,
    },
}

impl VariableType {
    /// The FMI type name: `Real`, `Integer`, `Boolean`, `String` or
    /// `Enumeration`.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Real { .. } => "Real",
            Self::Integer { .. } => "Integer",
            Self::Boolean { .. } => "Boolean",
            Self::String { .. } => "String",
            Self::Enumeration { .. } => "Enumeration",
        }
    }
}

/// `<ModelStructure>`: 1-based indices into [`ModelDescription::variables`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModelStructure {
    /// `<Outputs>`.
    pub outputs: Vec<Unknown>,
    /// `<Derivatives>`.
    pub derivatives: Vec<Unknown>,
    /// `<InitialUnknowns>`.
    pub initial_unknowns: Vec<Unknown>,
}

/// An `<Unknown>` of the model structure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unknown {
    /// `index` (1-based).
    pub index: u32,
    /// `dependencies` (`None` when absent: depends on everything).
    pub dependencies: Option<Vec<u32>>,
    /// `dependenciesKind`.
    pub dependencies_kind: Option<Vec<String>>,
}

impl ModelDescription {
    /// Parses the text of a `modelDescription.xml`; `path` names the file in
    /// errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FmiError> {
        let error = |message: String| FmiError::Xml {
            path: path.to_owned(),
            message,
        };
        let root = xml::parse(text).map_err(error)?;
        from_root(&root).map_err(error)
    }

    /// Reads and parses a `modelDescription.xml` file.
    pub fn from_file(path: &Path) -> Result<Self, FmiError> {
        let bytes = std::fs::read(path).map_err(|source| FmiError::Io {
            path: path.to_owned(),
            source,
        })?;
        let text = String::from_utf8(bytes).map_err(|e| FmiError::Xml {
            path: path.to_owned(),
            message: format!("not UTF-8: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The variables of causality `output`, in ModelVariables order.
    pub fn outputs(&self) -> Vec<&ScalarVariable> {
        self.with_causality(Causality::Output)
    }

    /// The variables of causality `input`, in ModelVariables order.
    pub fn inputs(&self) -> Vec<&ScalarVariable> {
        self.with_causality(Causality::Input)
    }

    /// The simple type called `name`.
    pub fn simple_type(&self, name: &str) -> Option<&SimpleType> {
        self.types.iter().find(|t| t.name == name)
    }

    fn with_causality(&self, causality: Causality) -> Vec<&ScalarVariable> {
        self.variables
            .iter()
            .filter(|v| v.causality == causality)
            .collect()
    }
}

type Parsed<T> = Result<T, String>;

fn from_root(root: &Element) -> Parsed<ModelDescription> {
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
