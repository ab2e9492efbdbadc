//! Physics of a district heating network (SPEC §1, §6.4): a heat producer
//! feeding a tree of buildings (a line in the paper) through supply and
//! return mains.
//!
//! * [`Network`] — the paper's network (buildings on a line or tree) as
//!   data, loaded from JSON and validated; [`Graph`] — a real network of
//!   nodes, pipes and substations (SPEC §7), the one model the plant reads
//!   (a paper network is a special case); [`AnyNetwork`] — a network file
//!   in either form; [`Topology`] — who feeds whom (parents, children,
//!   leaves, pre-order).
//! * [`hydraulics`] — upstream-first flow allocation and ṁ_U^max (§1.2),
//!   the reactive producer's flow (§1.4).
//! * [`thermal`] — the mixed-volume heat balance every segment obeys (§1.3)
//!   and the layout of the state vector.
//! * [`Plant`] — the network's ODEs, both producer modes and the derived
//!   quantities (§1.6).
//! * [`limits`] — the plausible range of every parameter kind and
//!   temperature, one table for the network, the FMU and the scenarios.
//! * [`Stepper`] — exact advance over a step with inputs held, for any step
//!   size (the system is stiff).
//! * [`file`](mod@file) — reading an input file with bounds (regular files only, a
//!   size cap): the network file's reader, which `dhn` reuses for its other
//!   inputs; [`number`] — numbers in messages in their shortest form.
//! * [`generate`] — generated networks (SPEC §6.1): `line-N` from a
//!   template network.
//!
//! Everything is in SI units (K, kg/s, W, J, m, Pa, s).
#![forbid(unsafe_code)]

mod any;
mod assembly;
mod building;
mod energy;
mod error;
mod expm;
pub mod file;
pub mod generate;
pub mod graph;
pub mod hydraulics;
pub mod limits;
mod network;
pub mod number;
mod plant;
mod sparse;
mod step;
mod structure;
pub mod thermal;
mod topology;
mod transport;

pub use any::AnyNetwork;
pub use building::{BuildingCoefficients, BuildingFlows, SegmentTemps, Station};
pub use energy::StepEnergy;
pub use error::ModelError;
pub use graph::Graph;
pub use hydraulics::Flows;
pub use limits::{ParamKind, Range};
pub use network::{
    celsius_to_kelvin, check as check_param, kelvin_to_celsius, Building, BuildingPipes, Network,
    Pipe, Producer, ProducerMode, ReactiveProducer, Water, CELSIUS_OFFSET_K,
};
pub use number::{shortest, Num};
pub use plant::{
    Inputs, Layout, NodeStates, Plant, Quantities, Saturation, SideStates, MAX_PARCELS,
    MIN_DEMAND_DELTA_T_K,
};
pub use sparse::{SparseMatrix, SparseReport, SparseSettings, SparseStepper};
pub use step::{StepReport, Stepper};
pub use thermal::{Segment, StateLayout};
pub use topology::Topology;
pub use transport::MAX_SUBSTEP_S as SWEEP_SUBSTEP_S;
