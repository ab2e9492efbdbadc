//! `modelDescription.xml` of FMI 2.0 as typed structs (FMI 2.0.4 §2.2),
//! read by the private `parse` module.
//!
//! The reader is lenient where the standard is: attributes in any order,
//! optional elements and attributes absent (defaults as in the schema),
//! comments, a byte-order mark, unknown elements and attributes (vendor
//! annotations) ignored. It is strict where a mistake would make the FMU
//! unusable: a malformed number, a variable without exactly one type
//! element, an enumeration variable whose type is not defined, a
//! ModelStructure index out of range. Every error names the line, the
//! element, the attribute and the value.

use std::collections::HashMap;
use std::path::Path;

use super::xml;
use super::{FmiError, UnknownItem};

mod parse;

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
    /// Position in `variables` by name, for [`ModelDescription::variable`]
    /// (a scan per lookup made wiring a large plant quadratic).
    by_name: HashMap<String, usize>,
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
    /// `startTime` \[s\].
    pub start_time: Option<f64>,
    /// `stopTime` \[s\].
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize` \[s\].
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
        parse::from_root(&root).map_err(error)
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

    /// The variable called `name`. Looked up in the index of names made
    /// when parsing; should `variables` have been changed since, by a scan.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        let indexed = self
            .by_name
            .get(name)
            .and_then(|&i| self.variables.get(i))
            .filter(|v| v.name == name);
        indexed.or_else(|| self.variables.iter().find(|v| v.name == name))
    }

    /// The index of variable names (their positions in `variables`).
    fn index_names(variables: &[ScalarVariable]) -> HashMap<String, usize> {
        variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect()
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

    /// The value of the item called `item` of the Enumeration variable
    /// `variable`: the `value` attribute of the `<Item>` in the variable's
    /// declared type (FMI 2.0.4 §2.2.3: unique within the type; in FMI 2.0
    /// it is not the item's position, as it was in FMI 1.0). An importer
    /// sets an enumeration by this value, so it must read it from the FMU
    /// it loaded: another FMU may number the same items differently.
    pub fn enumeration_value(&self, variable: &str, item: &str) -> Result<i32, FmiError> {
        let var = self
            .variable(variable)
            .ok_or_else(|| FmiError::UnknownVariable {
                name: variable.to_owned(),
            })?;
        let VariableType::Enumeration { declared_type, .. } = &var.value else {
            return Err(FmiError::NotEnumeration {
                name: var.name.clone(),
                type_name: var.value.type_name(),
            });
        };
        let items = match self.simple_type(declared_type).map(|t| &t.kind) {
            Some(SimpleTypeKind::Enumeration { items, .. }) => items.as_slice(),
            _ => &[],
        };
        items
            .iter()
            .find(|i| i.name == item)
            .map(|i| i.value)
            .ok_or_else(|| {
                FmiError::UnknownItem(Box::new(UnknownItem {
                    variable: var.name.clone(),
                    declared_type: declared_type.clone(),
                    item: item.to_owned(),
                    items: items.iter().map(|i| (i.name.clone(), i.value)).collect(),
                }))
            })
    }

    fn with_causality(&self, causality: Causality) -> Vec<&ScalarVariable> {
        self.variables
            .iter()
            .filter(|v| v.causality == causality)
            .collect()
    }
}
