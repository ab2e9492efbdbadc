//! The `controller` object of a scenario: one variant per `kind`, each with
//! its own tuning struct, and the controller built from it for a run.
//!
//! ```json
//! "controller": { "kind": "dmpc", "tuning": { "admm": { "max_iterations": 40 } } }
//! ```
//!
//! Every tuning field is optional (the defaults are SPEC §3's); unknown
//! fields are rejected with their path, and the values are checked at load
//! ([`check_tuning`]), errors naming `controller.tuning.<field>`.

use std::path::Path;

use controller::{
    Cmpc, Controller, ControllerError, DecMpc, DecMpcTuning, Dmpc, DmpcTuning, OpenLoop,
};
use serde::Deserialize;

use super::signal::{self, PerBuilding, Signal};
use super::{Scenario, ScenarioError};

/// The controller, tagged by `kind`; each kind carries its own tuning in
/// its own struct (a new controller is a new variant and a new arm in
/// [`ControllerSpec::KINDS`] and its `Deserialize`).
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerSpec {
    /// `"kind": "open_loop"`.
    OpenLoop(OpenLoopSpec),
    /// `"kind": "decmpc"`.
    DecMpc(DecMpcSpec),
    /// `"kind": "dmpc"`.
    Dmpc(DmpcSpec),
    /// `"kind": "cmpc"`.
    Cmpc(DmpcSpec),
}

impl ControllerSpec {
    /// The `kind` of every controller.
    pub const KINDS: [&'static str; 4] = ["open_loop", "decmpc", "dmpc", "cmpc"];

    /// This controller's `kind`.
    pub fn kind(&self) -> &'static str {
        match self {
            ControllerSpec::OpenLoop(_) => "open_loop",
            ControllerSpec::DecMpc(_) => "decmpc",
            ControllerSpec::Dmpc(_) => "dmpc",
            ControllerSpec::Cmpc(_) => "cmpc",
        }
    }
}

/// Reads `kind`, then the rest of the object as that kind's struct, with
/// the field paths kept (serde's internally tagged enums lose them).
impl<'de> Deserialize<'de> for ControllerSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let mut value = serde_json::Value::deserialize(deserializer)?;
        let kinds = ControllerSpec::KINDS
            .iter()
            .map(|k| format!("`{k}`"))
            .collect::<Vec<_>>()
            .join(", ");
        let kind = match value.as_object_mut().map(|o| o.remove("kind")) {
            Some(Some(serde_json::Value::String(kind))) => kind,
            Some(Some(other)) => {
                return Err(D::Error::custom(format!(
                    "at `kind`: {other}: expected one of {kinds}"
                )))
            }
            Some(None) => {
                return Err(D::Error::custom(format!(
                    "missing field `kind`: expected one of {kinds}"
                )))
            }
            None => {
                return Err(D::Error::custom(format!(
                    "{value}: expected an object with a `kind` ({kinds})"
                )))
            }
        };
        match kind.as_str() {
            "open_loop" => signal::from_value_tracked(value).map(ControllerSpec::OpenLoop),
            "decmpc" => signal::from_value_tracked(value).map(ControllerSpec::DecMpc),
            "dmpc" => signal::from_value_tracked(value).map(ControllerSpec::Dmpc),
            "cmpc" => signal::from_value_tracked(value).map(ControllerSpec::Cmpc),
            other => Err(D::Error::custom(format!(
                "at `kind`: unknown controller `{other}`: expected one of {kinds}"
            ))),
        }
    }
}

/// Scheduled set-points, no feedback ([`controller::OpenLoop`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopSpec {
    /// Requested supply temperature [°C].
    pub supply_temp_c: Signal,
    /// Requested producer flow [kg/s].
    pub producer_flow_kg_s: Signal,
    /// Valve flow requests [kg/s]: one signal for all or by building
    /// (default: none).
    #[serde(default)]
    pub flow_requests_kg_s: Option<PerBuilding<Signal>>,
}

/// Every building alone ([`controller::DecMpc`], SPEC §3.2); the producer
/// should be in reactive mode.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecMpcSpec {
    /// Weights, horizon, discretization and SQP settings (paper Table IV by
    /// default).
    #[serde(default)]
    pub tuning: DecMpcTuning,
}

/// DMPC ([`controller::Dmpc`], SPEC §3.3) or CMPC ([`controller::Cmpc`],
/// SPEC §3.4, which ignores `tuning.coordination`, so that a DMPC scenario
/// whose `kind` is changed to `cmpc` runs as it is: the comparison of the
/// two at the same tuning); the producer must be in setpoint mode (the
/// first building plans its supply temperature and flow).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DmpcSpec {
    /// Weights, rate limits, horizon, discretization, SQP and coordination
    /// settings (SPEC §3.3 by default; `{"coordination": {"kind": …, …}}`
    /// overrides single fields of the method).
    #[serde(default)]
    pub tuning: DmpcTuning,
}

/// The controller of a scenario, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerConfig {
    /// Scheduled set-points.
    OpenLoop(OpenLoop),
    /// DecMPC with its tuning.
    DecMpc(DecMpcTuning),
    /// DMPC with its tuning.
    Dmpc(DmpcTuning),
    /// CMPC with its tuning (its coordination unused).
    Cmpc(DmpcTuning),
}

/// A controller built for a run: the concrete [`Dmpc`] is kept as such so
/// that the master can read its ADMM history and snapshot, which the
/// [`Controller`] trait does not expose.
pub enum BuiltController {
    /// Any controller, driven through the trait only.
    Boxed(Box<dyn Controller>),
    /// DMPC.
    Dmpc(Box<Dmpc>),
}

impl std::fmt::Debug for BuiltController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BuiltController::Boxed(c) => f.debug_tuple("Boxed").field(&c.name()).finish(),
            BuiltController::Dmpc(d) => f.debug_tuple("Dmpc").field(d).finish(),
        }
    }
}

impl BuiltController {
    /// The controller as the master drives it.
    pub fn as_controller(&mut self) -> &mut dyn Controller {
        match self {
            BuiltController::Boxed(c) => c.as_mut(),
            BuiltController::Dmpc(d) => d.as_mut(),
        }
    }

    /// The DMPC, if that is what this is.
    pub fn dmpc(&self) -> Option<&Dmpc> {
        match self {
            BuiltController::Boxed(_) => None,
            BuiltController::Dmpc(d) => Some(d),
        }
    }
}

/// Checks a tuning at load: an invalid field `<name>` of the tuning is
/// reported as `controller.tuning.<prefix><name>`.
pub(super) fn check_tuning(
    file: &Path,
    prefix: &str,
    validate: impl FnOnce() -> Result<(), ControllerError>,
) -> Result<(), ScenarioError> {
    validate().map_err(|e| match e {
        ControllerError::Invalid {
            field,
            value,
            expected,
        } => ScenarioError::Invalid {
            file: file.to_owned(),
            field: format!("controller.tuning.{prefix}{field}"),
            value,
            expected,
        },
        other => ScenarioError::Invalid {
            file: file.to_owned(),
            field: "controller.tuning".to_owned(),
            value: other.to_string(),
            expected: "a valid tuning".to_owned(),
        },
    })
}

impl Scenario {
    /// A fresh controller for a run of this scenario.
    pub fn build_controller(&self) -> Result<BuiltController, ScenarioError> {
        let invalid = |why: ControllerError| ScenarioError::Invalid {
            file: self.path.clone(),
            field: "controller".to_owned(),
            value: why.to_string(),
            expected: "a controller that fits the network".to_owned(),
        };
        let initial_producer = (
            self.producer.initial_supply_temp_k,
            self.producer.initial_flow_kg_s,
        );
        let network = || self.control_network();
        Ok(match &self.controller {
            ControllerConfig::OpenLoop(open_loop) => {
                BuiltController::Boxed(Box::new(open_loop.clone()))
            }
            ControllerConfig::DecMpc(tuning) => BuiltController::Boxed(Box::new(
                DecMpc::new(
                    network()?,
                    self.sample_time_s,
                    self.ambient_k.clone(),
                    self.setpoints_k.clone(),
                    *tuning,
                    initial_producer,
                )
                .map_err(invalid)?,
            )),
            ControllerConfig::Dmpc(tuning) => BuiltController::Dmpc(Box::new(
                Dmpc::new(
                    network()?,
                    self.sample_time_s,
                    self.ambient_k.clone(),
                    self.setpoints_k.clone(),
                    *tuning,
                    initial_producer,
                )
                .map_err(invalid)?,
            )),
            ControllerConfig::Cmpc(tuning) => BuiltController::Boxed(Box::new(
                Cmpc::new(
                    network()?,
                    self.sample_time_s,
                    self.ambient_k.clone(),
                    self.setpoints_k.clone(),
                    *tuning,
                    initial_producer,
                )
                .map_err(invalid)?,
            )),
        })
    }
}
