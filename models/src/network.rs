//! The network as data (SPEC §1.1, §1.5, §6.4): water properties, the
//! producer, the buildings with their pipe segments and their parents, and
//! the bypass every leaf owns. Loaded from JSON with serde and validated
//! before use.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::file::{read_bounded_text, MAX_NETWORK_FILE_BYTES};
use crate::graph::PipeModel;
use crate::limits::ParamKind;
use crate::number::shortest;
use crate::topology::Topology;

/// Offset between the Celsius and Kelvin scales.
pub const CELSIUS_OFFSET_K: f64 = 273.15;

/// Converts a temperature in °C (an edge unit) to K.
pub const fn celsius_to_kelvin(temp_c: f64) -> f64 {
    temp_c + CELSIUS_OFFSET_K
}

/// Converts a temperature in K to °C (for display at the edges only).
pub fn kelvin_to_celsius(temp_k: f64) -> f64 {
    temp_k - CELSIUS_OFFSET_K
}

/// A district heating network: a producer feeding a tree of buildings (a
/// line when no building names a parent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Network {
    /// Properties of the water, shared by every pipe.
    pub water: Water,
    /// The heat producer at the head of the line.
    pub producer: Producer,
    /// The buildings. Without any `parent` they form a line in file order
    /// (the first is next to the producer); otherwise each names its parent.
    pub buildings: Vec<Building>,
    /// The bypass pipe B that closes the loop after every leaf (a leaf may
    /// override it with its own `bypass`).
    pub bypass: Pipe,
    /// How the water of the supply and return segments F and R is modelled
    /// (SPEC §7.5; default one mixed volume, §1.3).
    #[serde(default, skip_serializing_if = "PipeModel::is_default")]
    pub pipe_model: PipeModel,
}

/// Global water properties (paper Table I).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Water {
    /// Density ρ [kg/m³].
    pub density_kg_m3: f64,
    /// Specific heat c_p [J/(kg K)].
    pub specific_heat_j_kg_k: f64,
    /// Darcy friction factor f of every pipe [-].
    pub friction_factor: f64,
}

/// How the producer sets its supply temperature and flow (SPEC §1.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProducerMode {
    /// Delivers the requested supply temperature and flow, clamped.
    #[default]
    Setpoint,
    /// Runs its own proportional controllers on return temperature and
    /// bypass flow, with a first-order lag on the supply temperature.
    Reactive,
    /// The pump follows the network: the producer's flow is what the
    /// substations draw (and the bypass set-points ask), up to its limit;
    /// the supply temperature follows its set-point (SPEC §7.3).
    Demand,
}

impl ProducerMode {
    /// The mode's name in files: `setpoint`, `reactive`, `demand`.
    pub fn name(self) -> &'static str {
        match self {
            ProducerMode::Setpoint => "setpoint",
            ProducerMode::Reactive => "reactive",
            ProducerMode::Demand => "demand",
        }
    }
}

/// The heat producer (SPEC §1.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Producer {
    /// The mode the plant starts in; the FMU lets an importer override it.
    #[serde(default)]
    pub mode: ProducerMode,
    /// Maximum producer flow ṁ_HP^max [kg/s].
    pub max_flow_kg_s: f64,
    /// Lowest supply temperature \[K\].
    pub min_supply_temp_k: f64,
    /// Highest supply temperature \[K\].
    pub max_supply_temp_k: f64,
    /// Gains of the reactive mode.
    pub reactive: ReactiveProducer,
}

/// The producer's own controllers in reactive mode (SPEC §1.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactiveProducer {
    /// Nominal supply temperature T_nom \[K\].
    pub nominal_supply_temp_k: f64,
    /// Return temperature set-point T_ret^set \[K\].
    pub return_temp_setpoint_k: f64,
    /// Proportional gain K_T from return temperature error to supply command [-].
    pub temp_gain: f64,
    /// Time constant τ_HP of the supply temperature lag \[s\].
    pub time_constant_s: f64,
    /// Nominal producer flow ṁ_nom [kg/s].
    pub nominal_flow_kg_s: f64,
    /// Bypass flow set-point ṁ_B^nom [kg/s].
    pub nominal_bypass_flow_kg_s: f64,
    /// Proportional gain K_m from bypass flow error to producer flow [-].
    pub flow_gain: f64,
}

/// One lumped, perfectly mixed pipe segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipe {
    /// Length L \[m\].
    pub length_m: f64,
    /// Inner diameter D \[m\].
    pub diameter_m: f64,
    /// Heat-transfer coefficient h to the surroundings (for S2: to the
    /// building) [W/(m² K)].
    pub heat_transfer_w_m2_k: f64,
}

impl Pipe {
    /// Checks its length, diameter and heat-transfer coefficient against
    /// their plausible ranges; errors name the field as `<at>.<field>`.
    pub fn validate(&self, at: &str) -> Result<(), ModelError> {
        validate_pipe(at, self)
    }

    /// Water volume V = π D² L / 4 \[m³\].
    pub fn volume_m3(&self) -> f64 {
        std::f64::consts::PI * self.diameter_m * self.diameter_m * self.length_m / 4.0
    }

    /// Heat-exchanging surface A = π D L \[m²\].
    pub fn surface_m2(&self) -> f64 {
        std::f64::consts::PI * self.diameter_m * self.length_m
    }

    /// Thermal conductance h A [W/K].
    pub fn conductance_w_k(&self) -> f64 {
        self.heat_transfer_w_m2_k * self.surface_m2()
    }
}

/// The five pipe segments a building owns (SPEC §1.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingPipes {
    /// Supply main segment from the previous node (or the producer).
    #[serde(rename = "F")]
    pub supply: Pipe,
    /// Hot service pipe through the valve.
    #[serde(rename = "S1")]
    pub service_supply: Pipe,
    /// Heat exchanger inside the building.
    #[serde(rename = "S2")]
    pub exchanger: Pipe,
    /// Cold service pipe to the return node.
    #[serde(rename = "S3")]
    pub service_return: Pipe,
    /// Return main segment towards the previous node (or the producer).
    #[serde(rename = "R")]
    pub ret: Pipe,
}

/// A building: its pipes, its thermal mass and its valve limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Building {
    /// Name used in FMU variable names (`<name>.T_b`): an identifier.
    pub name: String,
    /// The building's pipe segments.
    pub pipes: BuildingPipes,
    /// Heat capacity C_b of the building [J/K].
    pub heat_capacity_j_k: f64,
    /// Envelope area A_b \[m²\].
    pub envelope_area_m2: f64,
    /// Envelope heat-transfer coefficient h_b [W/(m² K)].
    pub envelope_coefficient_w_m2_k: f64,
    /// Maximum differential pressure Δp_max available over the service
    /// line \[Pa\] (limits ṁ_U through S2, SPEC §1.2).
    pub max_differential_pressure_pa: f64,
    /// The building whose supply node feeds this one's F segment (SPEC
    /// §6.4); absent for the root. A network in which no building names a
    /// parent is a line in file order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// This leaf's own bypass pipe, instead of the network's `bypass`
    /// (only a building without children owns a bypass).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bypass: Option<Pipe>,
    /// Position on the map \[m\] (`[x, y]`), if known; for plots only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f64; 2]>,
}

impl Building {
    /// Envelope conductance h_b A_b [W/K].
    pub fn envelope_conductance_w_k(&self) -> f64 {
        self.envelope_coefficient_w_m2_k * self.envelope_area_m2
    }
}

/// Names a building may not take: they would collide with other variables.
pub(crate) const RESERVED_NAMES: [&str; 3] = ["HP", "bypass", "time"];

impl Network {
    /// Reads and validates a network file (a regular file of at most
    /// [`MAX_NETWORK_FILE_BYTES`]). Errors name the file, and for JSON
    /// errors the line and column.
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let io = |source| ModelError::Io {
            path: path.display().to_string(),
            source,
        };
        let text = read_bounded_text(path, MAX_NETWORK_FILE_BYTES).map_err(io)?;
        Self::from_json(&text).map_err(|err| err.in_file(path))
    }

    /// Parses and validates a network from JSON text.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let network: Network = serde_json::from_str(text).map_err(|err| ModelError::Json {
            file: None,
            line: err.line(),
            column: err.column(),
            message: err.to_string(),
        })?;
        network.validate()?;
        Ok(network)
    }

    /// The network as pretty JSON (the form shipped in the FMU's resources).
    pub fn to_json(&self) -> String {
        // Serializing plain data with finite numbers cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Number of buildings N.
    pub fn building_count(&self) -> usize {
        self.buildings.len()
    }

    /// Index of the building with this name.
    pub fn building_index(&self, name: &str) -> Option<usize> {
        self.buildings.iter().position(|b| b.name == name)
    }

    /// Who feeds whom: the line in file order when no building names a
    /// parent, otherwise the tree of the `parent` fields. Errors name the
    /// building and the problem (an unknown parent, a cycle, no root or two
    /// roots).
    pub fn topology(&self) -> Result<Topology, ModelError> {
        if self.buildings.iter().all(|b| b.parent.is_none()) {
            return Ok(Topology::line(self.buildings.len()));
        }
        let parents = self
            .buildings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b.parent
                    .as_ref()
                    .map(|name| {
                        self.building_index(name).ok_or_else(|| {
                            ModelError::invalid(
                                &format!("buildings[{i}].parent"),
                                &format!("{name:?}"),
                                &format!(
                                    "the name of a building of this network ({} names a parent that is not one)",
                                    b.name
                                ),
                            )
                        })
                    })
                    .transpose()
            })
            .collect::<Result<Vec<_>, _>>()?;
        Topology::from_named_parents(&parents, &|i| format!("{:?}", self.buildings[i].name))
    }

    /// The prefix of the FMU variables of bypass `j` (in
    /// [`Topology::leaves`] order): `bypass` on a line (the paper's names),
    /// `<leaf>.bypass` on a tree (SPEC §6.4).
    pub fn bypass_prefix(&self, topology: &Topology, j: usize) -> String {
        if topology.is_line() {
            "bypass".to_owned()
        } else {
            format!("{}.bypass", self.buildings[topology.leaves()[j]].name)
        }
    }

    /// The bypass pipe of building `leaf`: its own, or the network's.
    pub fn bypass_of(&self, leaf: usize) -> &Pipe {
        self.buildings[leaf].bypass.as_ref().unwrap_or(&self.bypass)
    }

    /// Checks every value against its plausible range
    /// ([`ParamKind::range`]), the producer's temperature limits for order,
    /// the names for unique identifiers, and that there is a building.
    /// Errors name the field, the value and the range.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.buildings.is_empty() {
            return Err(ModelError::invalid(
                "buildings",
                "[]",
                "at least one building",
            ));
        }
        self.water.validate("water")?;
        if let Some(cells) = self.pipe_model.cells().filter(|&n| n != 1) {
            return Err(ModelError::invalid(
                "pipe_model.cells",
                &cells.to_string(),
                "1 in the paper's form (one volume per segment, or \"kind\": \"plug_flow\"); write the network as a graph (`nodes`) for more cells",
            ));
        }

        let p = &self.producer;
        check(
            "producer.max_flow_kg_s",
            p.max_flow_kg_s,
            ParamKind::ProducerMaxFlow,
        )?;
        check(
            "producer.min_supply_temp_k",
            p.min_supply_temp_k,
            ParamKind::Temperature,
        )?;
        check(
            "producer.max_supply_temp_k",
            p.max_supply_temp_k,
            ParamKind::Temperature,
        )?;
        if p.min_supply_temp_k > p.max_supply_temp_k {
            return Err(ModelError::invalid(
                "producer.max_supply_temp_k",
                &shortest(p.max_supply_temp_k),
                "a value not below producer.min_supply_temp_k",
            ));
        }
        validate_reactive(&p.reactive)?;

        validate_pipe("bypass", &self.bypass)?;
        for (i, b) in self.buildings.iter().enumerate() {
            let at = format!("buildings[{i}]");
            if !is_identifier(&b.name) {
                return Err(ModelError::invalid(
                    &format!("{at}.name"),
                    &format!("{:?}", b.name),
                    "an identifier: a letter or '_' followed by letters, digits or '_'",
                ));
            }
            if RESERVED_NAMES.contains(&b.name.as_str()) {
                return Err(ModelError::invalid(
                    &format!("{at}.name"),
                    &format!("{:?}", b.name),
                    "a name other than HP, bypass or time",
                ));
            }
            if self.buildings[..i].iter().any(|o| o.name == b.name) {
                return Err(ModelError::invalid(
                    &format!("{at}.name"),
                    &format!("{:?}", b.name),
                    "a name no other building has",
                ));
            }
            b.validate(&at)?;
        }
        let topology = self.topology()?;
        for (i, b) in self.buildings.iter().enumerate() {
            if let Some(pipe) = &b.bypass {
                if !topology.is_leaf(i) {
                    return Err(ModelError::invalid(
                        &format!("buildings[{i}].bypass"),
                        "a pipe",
                        "no bypass: only a building without children owns one",
                    ));
                }
                validate_pipe(&format!("buildings[{i}].bypass"), pipe)?;
            }
        }
        Ok(())
    }
}

impl Water {
    /// Checks every field against its plausible range
    /// ([`ParamKind::range`]); errors name the field as `<at>.<field>`
    /// (`at`: where the water sits, e.g. `water`).
    pub fn validate(&self, at: &str) -> Result<(), ModelError> {
        check(
            &format!("{at}.density_kg_m3"),
            self.density_kg_m3,
            ParamKind::Density,
        )?;
        check(
            &format!("{at}.specific_heat_j_kg_k"),
            self.specific_heat_j_kg_k,
            ParamKind::SpecificHeat,
        )?;
        check(
            &format!("{at}.friction_factor"),
            self.friction_factor,
            ParamKind::FrictionFactor,
        )
    }
}

impl Building {
    /// Checks its pipes and thermal data against their plausible ranges
    /// ([`ParamKind::range`]; the name is the network's to check); errors
    /// name the field as `<at>.<field>` (`at`: e.g. `buildings[2]`).
    pub fn validate(&self, at: &str) -> Result<(), ModelError> {
        let b = self;
        let pipes = [
            ("F", &b.pipes.supply),
            ("S1", &b.pipes.service_supply),
            ("S2", &b.pipes.exchanger),
            ("S3", &b.pipes.service_return),
            ("R", &b.pipes.ret),
        ];
        for (key, pipe) in pipes {
            validate_pipe(&format!("{at}.pipes.{key}"), pipe)?;
        }
        validate_thermal(
            at,
            [
                b.heat_capacity_j_k,
                b.envelope_area_m2,
                b.envelope_coefficient_w_m2_k,
                b.max_differential_pressure_pa,
            ],
        )?;
        Ok(())
    }
}

pub(crate) fn validate_pipe(at: &str, pipe: &Pipe) -> Result<(), ModelError> {
    check(
        &format!("{at}.length_m"),
        pipe.length_m,
        ParamKind::PipeLength,
    )?;
    check(
        &format!("{at}.diameter_m"),
        pipe.diameter_m,
        ParamKind::PipeDiameter,
    )?;
    check(
        &format!("{at}.heat_transfer_w_m2_k"),
        pipe.heat_transfer_w_m2_k,
        ParamKind::PipeHeatTransfer,
    )
}

/// Checks the reactive producer's gains against their plausible ranges;
/// errors name the field as `producer.reactive.<field>`.
pub(crate) fn validate_reactive(r: &ReactiveProducer) -> Result<(), ModelError> {
    for (field, value, kind) in [
        (
            "nominal_supply_temp_k",
            r.nominal_supply_temp_k,
            ParamKind::Temperature,
        ),
        (
            "return_temp_setpoint_k",
            r.return_temp_setpoint_k,
            ParamKind::Temperature,
        ),
        ("temp_gain", r.temp_gain, ParamKind::ReactiveGain),
        (
            "time_constant_s",
            r.time_constant_s,
            ParamKind::TimeConstant,
        ),
        (
            "nominal_flow_kg_s",
            r.nominal_flow_kg_s,
            ParamKind::NominalFlow,
        ),
        (
            "nominal_bypass_flow_kg_s",
            r.nominal_bypass_flow_kg_s,
            ParamKind::NominalFlow,
        ),
        ("flow_gain", r.flow_gain, ParamKind::ReactiveGain),
    ] {
        check(&format!("producer.reactive.{field}"), value, kind)?;
    }
    Ok(())
}

/// Checks a building's heat capacity, envelope area, envelope coefficient
/// and Δp_max (in this order) against their plausible ranges; errors name
/// the field as `<at>.<field>`.
pub(crate) fn validate_thermal(at: &str, values: [f64; 4]) -> Result<(), ModelError> {
    let fields = [
        ("heat_capacity_j_k", ParamKind::HeatCapacity),
        ("envelope_area_m2", ParamKind::EnvelopeArea),
        (
            "envelope_coefficient_w_m2_k",
            ParamKind::EnvelopeCoefficient,
        ),
        (
            "max_differential_pressure_pa",
            ParamKind::DifferentialPressure,
        ),
    ];
    for ((field, kind), value) in fields.into_iter().zip(values) {
        check(&format!("{at}.{field}"), value, kind)?;
    }
    Ok(())
}

/// `value` must lie in the plausible range of its kind.
/// Checks `value` against the plausible range of `kind`; the error names
/// `field`, the value and the range.
pub fn check(field: &str, value: f64, kind: ParamKind) -> Result<(), ModelError> {
    let range = kind.range();
    if range.contains(value) {
        Ok(())
    } else {
        Err(ModelError::invalid(
            field,
            &shortest(value),
            &range.expected(),
        ))
    }
}

pub(crate) fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
