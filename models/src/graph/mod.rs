//! A real network as a graph (SPEC §7.1–7.3): one source (the producer),
//! junctions, and substations attached to nodes; one pipe pair (supply and
//! return) from every node's parent to the node.
//!
//! [`Graph`] is the one model the plant reads. The paper's networks (SPEC
//! §1, §6.4: every node a building with its own five segments) are a
//! special case: [`Graph::from`] a [`Network`](crate::Network) gives a node
//! per building whose pipe is the building's F (supply) and R (return)
//! segment and whose substation is a [`Consumer::Building`] (S1, S2, the
//! thermal mass, S3), with the bypass a [`Graph`] bypass at every leaf and
//! the producer as the source. [`Graph::to_paper`] goes back when the
//! paper's form can say everything the graph says.
//!
//! * [`HeatLoss`] — a pipe's loss to the ground in one of four forms
//!   (U' directly, insulation, a thermal resistance, the paper's surface
//!   coefficient); [`Wall`] — the pipe wall's heat capacity; [`Friction`]
//!   — a fixed Darcy factor or a roughness (Swamee–Jain).
//! * [`Consumer`] — `building` (the paper's), `demand` (a heat demand at a
//!   fixed ΔT or return temperature) or `flow` (a drawn flow returned at a
//!   given temperature); a bypass is a pipe that short-cuts supply to
//!   return at a node.
//!
//! The JSON form is in the `file` module; errors name the file, the node
//! and the field.

mod file;
mod model;
mod paper;
mod pipe;
mod validate;

use crate::error::ModelError;
use crate::network::{Pipe, Producer};
use crate::topology::Topology;

pub use file::{
    default_reactive, DEFAULT_PUMP_EFFICIENCY, DEFAULT_ROUGHNESS_M, DEFAULT_VISCOSITY_M2_S,
};
pub(crate) use file::{parse, to_json};
pub use model::{Cells, PipeModel, AUTO_CELLS, AUTO_SPREAD, MAX_CELLS};
pub use paper::PAPER_SOURCE;
pub use pipe::{pressure_drop_pa, swamee_jain, wall_capacity_per_length_j_m_k};

/// Names a node may not take: they would collide with other variables.
pub const RESERVED_NODE_NAMES: [&str; 5] = ["HP", "network", "water", "time", "bypass"];

/// Properties of the water of a graph network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    /// Density ρ [kg/m³].
    pub density_kg_m3: f64,
    /// Specific heat c_p [J/(kg K)].
    pub specific_heat_j_kg_k: f64,
    /// Kinematic viscosity ν [m²/s] (for the Reynolds number of a pipe
    /// with a roughness).
    pub kinematic_viscosity_m2_s: f64,
}

/// How a pipe's friction factor is found (SPEC §7.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Friction {
    /// A fixed Darcy factor f [-] (the paper's).
    Factor(f64),
    /// A wall roughness ε \[m\]: f from the Reynolds number, 64/Re below
    /// 2300, Swamee–Jain above 4000, linear in Re between.
    Roughness(f64),
}

/// A pipe's heat loss to the ground, in one of the forms of SPEC §7.1;
/// each gives a loss coefficient per length U' [W/(m K)].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeatLoss {
    /// U' itself [W/(m K)].
    PerLength(f64),
    /// Insulation of thickness s \[m\] and conductivity λ [W/(m K)]:
    /// U' = 2πλ / ln((D/2 + s) / (D/2)).
    Insulation {
        /// Thickness s \[m\].
        thickness_m: f64,
        /// Conductivity λ [W/(m K)].
        conductivity_w_m_k: f64,
    },
    /// A thermal resistance per length R [m K/W]: U' = 1/R.
    Resistance(f64),
    /// A surface coefficient h [W/(m² K)] on the inner surface (the
    /// paper's form): U' = h π D.
    Surface(f64),
}

/// The pipe wall, whose heat capacity per length is
/// ρ_w c_w π((D/2 + t_w)² − (D/2)²) (SPEC §7.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Thickness t_w \[m\].
    pub thickness_m: f64,
    /// Density ρ_w [kg/m³].
    pub density_kg_m3: f64,
    /// Specific heat c_w [J/(kg K)].
    pub specific_heat_j_kg_k: f64,
}

/// One side (supply or return) of a node's pipe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipeSide {
    /// Length L \[m\].
    pub length_m: f64,
    /// Inner diameter D \[m\].
    pub diameter_m: f64,
    /// Its loss to the ground.
    pub heat_loss: HeatLoss,
}

/// The pipe of a node: a supply pipe from the parent's supply node to the
/// node and a return pipe back (SPEC §7.1). In a graph file both sides
/// share length and diameter; a paper building's F and R may differ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodePipe {
    /// The supply pipe (the paper's F).
    pub supply: PipeSide,
    /// The return pipe (the paper's R).
    pub ret: PipeSide,
    /// The wall, if its heat capacity is modelled.
    pub wall: Option<Wall>,
    /// Its own friction model, instead of the network's.
    pub friction: Option<Friction>,
    /// Its own water model, instead of the network's.
    pub model: Option<PipeModel>,
}

/// The paper's building as a substation (SPEC §1.1, §7.2): the hot service
/// pipe S1, the exchanger S2, the thermal mass, the cold service pipe S3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildingSubstation {
    /// Hot service pipe S1.
    pub service_supply: Pipe,
    /// Heat exchanger S2.
    pub exchanger: Pipe,
    /// Cold service pipe S3.
    pub service_return: Pipe,
    /// Heat capacity C_b [J/K].
    pub heat_capacity_j_k: f64,
    /// Envelope area A_b \[m²\].
    pub envelope_area_m2: f64,
    /// Envelope coefficient h_b [W/(m² K)].
    pub envelope_coefficient_w_m2_k: f64,
    /// Δp_max over the service line \[Pa\] (limits the user flow through S2).
    pub max_differential_pressure_pa: f64,
    /// Darcy factor of S2 for that limit [-].
    pub friction_factor: f64,
}

/// How a demand substation returns its water (SPEC §7.2): in the plant,
/// the controllers' forecasts and the scenario's consumers alike.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DemandReturn {
    /// At the supply temperature less ΔT \[K\]: ṁ = Q / (c_p ΔT).
    DeltaT(f64),
    /// At a fixed temperature T_r \[K\]: ṁ = Q / (c_p (T_s − T_r)), and
    /// ṁ_max when T_s − T_r < 5 K.
    Fixed(f64),
}

/// A substation that takes a heat demand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemandSubstation {
    /// How it returns its water.
    pub rule: DemandReturn,
    /// The most it draws [kg/s].
    pub max_flow_kg_s: f64,
}

/// What a node's consumer is (SPEC §7.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Consumer {
    /// The paper's building, controlled through its valve's flow request.
    Building(BuildingSubstation),
    /// A heat demand, served at a fixed ΔT or return temperature.
    Demand(DemandSubstation),
    /// A drawn flow returned at a given temperature.
    Flow,
}

impl Consumer {
    /// The name of its kind in the network file: `building`, `demand`,
    /// `flow`.
    pub fn kind(&self) -> &'static str {
        match self {
            Consumer::Building(_) => "building",
            Consumer::Demand(_) => "demand",
            Consumer::Flow => "flow",
        }
    }
}

/// A node: the source, a junction, or a node with substations.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Name used in FMU variable names (`<name>.T_supply`): an identifier.
    pub name: String,
    /// The node feeding this one (absent for the source).
    pub parent: Option<String>,
    /// Position on the map \[m\], if known.
    pub position_m: Option<[f64; 2]>,
    /// The pipe from the parent (absent for the source).
    pub pipe: Option<NodePipe>,
    /// Its consumer, if any.
    pub consumer: Option<Consumer>,
    /// Its bypass pipe from supply to return, if any (the paper's B).
    pub bypass: Option<Pipe>,
}

/// A network as a tree of nodes and pipes rooted at the source (SPEC §7).
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    /// The water.
    pub water: Fluid,
    /// The friction model of every pipe without its own.
    pub friction: Friction,
    /// The water model of every pipe without its own (SPEC §7.5).
    pub pipe_model: PipeModel,
    /// The producer at the source.
    pub producer: Producer,
    /// The pump's efficiency η [-] (`HP.P_pump` = ṁ Δp / (ρ η)).
    pub pump_efficiency: f64,
    /// The name of the source node.
    pub source: String,
    /// The nodes, in file order.
    pub nodes: Vec<Node>,
}

/// A producer that follows the network (`demand` mode) up to
/// `max_flow_kg_s`, between 30 and 95 °C, with SPEC §1.4's reactive gains
/// scaled to its limit: what an imported or generated network gets.
pub fn demand_producer(max_flow_kg_s: f64) -> Producer {
    Producer {
        mode: crate::network::ProducerMode::Demand,
        max_flow_kg_s,
        min_supply_temp_k: crate::network::celsius_to_kelvin(30.0),
        max_supply_temp_k: crate::network::celsius_to_kelvin(95.0),
        reactive: default_reactive(max_flow_kg_s),
    }
}

impl Graph {
    /// Index of the node with this name.
    pub fn node_index(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }

    /// Index of the source node (a validated graph has one).
    pub fn source_index(&self) -> usize {
        self.node_index(&self.source).unwrap_or(0)
    }

    /// Who feeds whom: the tree of the nodes' `parent` fields rooted at
    /// the source. Errors name the node and the problem (an unknown
    /// parent, a loop, a node without a path to the source, a second
    /// root).
    pub fn topology(&self) -> Result<Topology, ModelError> {
        validate::topology(self)
    }

    /// The nodes with a consumer, in node order.
    pub fn consumers(&self) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&i| self.nodes[i].consumer.is_some())
            .collect()
    }

    /// The water model of node `i`'s pipe: its own, or the network's.
    pub fn model_of(&self, i: usize) -> PipeModel {
        self.nodes[i]
            .pipe
            .and_then(|p| p.model)
            .unwrap_or(self.pipe_model)
    }

    /// Whether any pipe carries plug flow (the plant then steps by a sweep
    /// in flow order, and its FMU is Co-Simulation only).
    pub fn has_plug_flow(&self) -> bool {
        (0..self.nodes.len())
            .any(|i| self.nodes[i].pipe.is_some() && self.model_of(i) == PipeModel::PlugFlow)
    }

    /// Whether any node has a bypass (the setpoint and reactive modes need
    /// one: what the users leave of the producer's flow goes there).
    pub fn has_bypass(&self) -> bool {
        self.nodes.iter().any(|n| n.bypass.is_some())
    }

    /// Checks every value against its plausible range, the names, the tree
    /// and the substations. Errors name the node and the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        validate::graph(self)
    }
}
