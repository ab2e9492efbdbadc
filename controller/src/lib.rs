//! Controllers of the district heating plant (SPEC §3).
//!
//! * [`Controller`] — what the co-simulation master drives: at every
//!   sampling instant it hands over a [`Measurement`] (full state feedback,
//!   SPEC §3) and applies the returned [`Decision`] over the next interval.
//! * [`Profile`] — a known signal of time (ambient temperature, set-points,
//!   schedules): controllers see them exactly over their horizon.
//! * [`OpenLoop`] — scheduled set-points, no feedback.
//!
//! * [`DecMpc`] — every building alone (SPEC §3.2).
//! * [`Dmpc`] — buildings coordinated by ADMM (SPEC §3.3), module [`dmpc`].
//! * [`Cmpc`] — one NLP over the network (SPEC §3.4), also the oracle
//!   [`CentralizedProblem`] that tests ADMM.
//! * [`stop`] — asking the solves in progress to stop at their next
//!   iteration (the master's answer to a signal).
#![forbid(unsafe_code)]

mod building;
mod cmpc;
mod decmpc;
pub mod dmpc;
mod error;
mod network;
pub mod nmpc;
mod open_loop;
mod profile;
pub mod stop;

pub use building::{
    termination_code, BuildingInstance, BuildingSolution, DecMpcTuning, MAX_HORIZON_STEPS,
};
pub use cmpc::{CentralizedProblem, Cmpc, CmpcInstance, CmpcSolution, OracleGap};
pub use decmpc::DecMpc;
pub use dmpc::{AdmmSettings, Dmpc, DmpcTuning};
pub use error::{problem_bytes, ControllerError, MAX_PROBLEM_BYTES};
pub use network::{
    ControlNetwork, ControlNode, DrawForecast, MeasuredState, NodeKind, NodePipes, Substation,
};
pub use open_loop::OpenLoop;
pub use profile::{Profile, ProfileError};

/// What the controller measures at t_k (every temperature, SPEC §3).
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// t_k \[s\].
    pub time_s: f64,
    /// Every plant temperature in [`ControlNetwork::measured`] order \[K\]
    /// (a paper network's is [`models::StateLayout`]'s): per building F,
    /// S1, S2, b, S3, R (another node's F, R); then every leaf's bypass;
    /// then the producer's supply temperature (lag).
    pub temps_k: Vec<f64>,
    /// Supply temperature delivered by the producer \[K\].
    pub supply_temp_k: f64,
    /// Producer flow [kg/s].
    pub producer_flow_kg_s: f64,
    /// User flow of every building [kg/s].
    pub user_flows_kg_s: Vec<f64>,
    /// Flow through every leaf's bypass, in [`models::Topology::leaves`]
    /// order [kg/s].
    pub bypass_flows_kg_s: Vec<f64>,
}

/// The moves applied over [t_k, t_k+1).
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Requested supply temperature \[K\] (used in setpoint mode).
    pub supply_temp_set_k: f64,
    /// Requested producer flow [kg/s] (used in setpoint mode).
    pub producer_flow_set_kg_s: f64,
    /// Valve flow request of every building [kg/s].
    pub flow_requests_kg_s: Vec<f64>,
    /// Diagnostics, one per name of [`Controller::diagnostic_names`].
    pub diagnostics: Vec<f64>,
    /// How the decision came about: solves, their outcomes, fallbacks.
    pub health: DecisionHealth,
}

/// What went into a decision, for a run's summary to count: a run whose
/// solves failed or fell back must not look like a clean one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecisionHealth {
    /// Optimization problems solved for this decision (NLP solves, one per
    /// building and coordination round for DMPC).
    pub solves: usize,
    /// Solves that stopped without meeting their stopping rule but left a
    /// usable point (iteration or line-search limit).
    pub unconverged: usize,
    /// Solves that failed (no usable result).
    pub failed: usize,
    /// Moves of this decision that came from a previous plan instead of
    /// this step's solution (per building, or the whole decision).
    pub fallbacks: usize,
    /// Whether a coordination (DMPC) stopped at its round limit instead of
    /// its stopping rule.
    pub coordination_unconverged: bool,
    /// Whether a coordination (DMPC) could not go on before its round
    /// limit (a coupled step that failed; the best round's plans stand).
    pub coordination_failed: bool,
    /// Buildings whose agent (another process) did not answer in time: its
    /// previous valve request (and for the root the producer's previous
    /// set-points) stood in.
    pub missing_agents: usize,
}

/// Checks what every MPC is built from: a valid network, a positive
/// sampling time and one set-point profile per building.
pub(crate) fn check_controller_inputs(
    network: &ControlNetwork,
    sample_time_s: f64,
    setpoints_k: &[Profile],
) -> Result<(), ControllerError> {
    network.validate()?;
    error::positive("sample_time_s", sample_time_s)?;
    let n = network.building_nodes().len();
    if setpoints_k.len() == n {
        Ok(())
    } else {
        Err(ControllerError::size(
            "set-point profiles",
            setpoints_k.len(),
            n,
        ))
    }
}

/// Checks that a measurement holds `temperatures` finite temperatures.
pub(crate) fn check_measurement(
    m: &Measurement,
    temperatures: usize,
) -> Result<(), ControllerError> {
    if m.temps_k.len() != temperatures {
        return Err(ControllerError::size(
            "measurement: temperatures",
            m.temps_k.len(),
            temperatures,
        ));
    }
    error::all_finite("measurement.temps_k", &m.temps_k)
}

/// A controller the co-simulation master can drive.
pub trait Controller {
    /// A short name for logs and summaries.
    fn name(&self) -> &str;

    /// Names of the diagnostics this controller reports with each decision
    /// (written as `ctrl.<name>` columns); fixed for the whole run.
    fn diagnostic_names(&self) -> Vec<String>;

    /// The moves for [t_k, t_k+1) given the measurement at t_k.
    fn decide(&mut self, measurement: &Measurement) -> Result<Decision, ControllerError>;

    /// The optimization problems solved by the last decision, as
    /// (label, JSON) pairs that `dhn solve` can replay; none by default.
    fn last_problems(&self) -> Vec<(String, String)> {
        Vec::new()
    }
}
