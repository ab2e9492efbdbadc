//! One FMU instance, without any C: the FMI 2.0 state machine over the
//! plant model (SPEC §2).
//!
//! ```text
//!                 Instantiated ──fmi2EnterInitializationMode──▶ InitializationMode
//!                                                                │ fmi2ExitInitializationMode
//!            ┌───────────────────────────────────────────────────┴────────────┐
//!      ME:   EventMode ◀──fmi2EnterEventMode──▶ ContinuousTimeMode     CS:   StepComplete ◀─┐
//!            (fmi2EnterContinuousTimeMode)                                   └─fmi2DoStep───┘
//!                  fmi2Terminate ▶ Terminated;   fmi2Reset (any state) ▶ Instantiated
//! ```
//!
//! Before fmi2ExitInitializationMode the instance holds a mutable copy of
//! the network (parameters write into it) and the start values of the
//! states; on exit the network is validated and the [`Plant`] and its
//! [`Stepper`] are built from it. Calls in the wrong state return an
//! [`Error`] and change nothing; so do rejected values. Only a panic inside
//! a call (a bug) moves the instance to [`Machine::Error`], from which
//! fmi2Reset or fmi2SetFMUstate recover.

mod snapshot;
mod values;

use std::borrow::Cow;

use models::limits::STATE_TEMP_K;
use models::{Inputs, ModelError, Network, Num, Plant, StateLayout, Stepper};

use crate::error::{Error, Warnings};
use crate::variables::{self, InputSlot, Kind, Variable};

pub use snapshot::Snapshot;

/// Relative tolerance when comparing the importer's communication point
/// with the FMU's time: |t − time| ≤ TIME_TOLERANCE · max(1, |time|).
pub const TIME_TOLERANCE: f64 = 1e-9;

/// The interface an instance was created for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmuKind {
    /// `fmi2ModelExchange`: the importer integrates the ODEs.
    ModelExchange,
    /// `fmi2CoSimulation`: the FMU steps itself with `fmi2DoStep`.
    CoSimulation,
}

/// The states of the FMI 2.0 state machine this FMU can be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Machine {
    /// After fmi2Instantiate or fmi2Reset: parameters and start values may be set.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode,
    /// Model Exchange: at an event.
    EventMode,
    /// Model Exchange: the importer integrates.
    ContinuousTimeMode,
    /// Co-Simulation: ready for the next fmi2DoStep.
    StepComplete,
    /// After fmi2Terminate: values may be read.
    Terminated,
    /// A call panicked; only reading, fmi2Reset, fmi2SetFMUstate and
    /// fmi2FreeInstance remain.
    Error,
}

impl Machine {
    /// Whether the plant has been built (after fmi2ExitInitializationMode).
    pub fn is_initialized(self) -> bool {
        matches!(
            self,
            Machine::EventMode
                | Machine::ContinuousTimeMode
                | Machine::StepComplete
                | Machine::Terminated
        )
    }
}

/// The event information of fmi2NewDiscreteStates. This FMU has no events,
/// so every flag is false.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventInfo {
    /// Another event iteration is needed.
    pub new_discrete_states_needed: bool,
    /// The FMU asks to stop.
    pub terminate_simulation: bool,
    /// The nominals of the states changed.
    pub nominals_changed: bool,
    /// The values of the states changed.
    pub values_changed: bool,
}

/// Everything of an instance that changes: what fmi2GetFMUstate saves.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Core {
    pub(crate) machine: Machine,
    /// The network with the parameters set so far (the producer mode too).
    pub(crate) network: Network,
    /// Start values of the states.
    pub(crate) starts: Vec<f64>,
    pub(crate) inputs: Inputs,
    /// The state vector (meaningful once initialized).
    pub(crate) x: Vec<f64>,
    pub(crate) time_s: f64,
    pub(crate) stop_time_s: Option<f64>,
}

/// An FMU instance (the safe core behind an `fmi2Component`).
#[derive(Debug)]
pub struct Instance {
    kind: FmuKind,
    /// The network as read from the resources (restored by fmi2Reset).
    defaults: Network,
    vars: Vec<Variable>,
    layout: StateLayout,
    core: Core,
    /// Built at fmi2ExitInitializationMode.
    plant: Option<Plant>,
    stepper: Stepper,
}

const GET_STATES: [Machine; 6] = [
    Machine::InitializationMode,
    Machine::EventMode,
    Machine::ContinuousTimeMode,
    Machine::StepComplete,
    Machine::Terminated,
    Machine::Error,
];

impl Instance {
    /// A new instance of `network` (already validated), in state
    /// Instantiated with the modelDescription's start values.
    pub fn new(kind: FmuKind, network: Network) -> Self {
        let vars = variables::variables(&network);
        let layout = StateLayout::new(network.building_count());
        let core = default_core(&network, &vars, layout);
        Instance {
            kind,
            defaults: network,
            vars,
            layout,
            core,
            plant: None,
            stepper: Stepper::new(),
        }
    }

    /// The interface of this instance.
    pub fn kind(&self) -> FmuKind {
        self.kind
    }

    /// The current state of the state machine.
    pub fn machine(&self) -> Machine {
        self.core.machine
    }

    /// The FMU's time [s].
    pub fn time_s(&self) -> f64 {
        self.core.time_s
    }

    /// The variable table (value reference = index).
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// The network with the parameters set so far.
    pub fn network(&self) -> &Network {
        &self.core.network
    }

    /// Number of continuous states (6 N + 2).
    pub fn state_count(&self) -> usize {
        self.layout.len()
    }

    /// fails unless the machine is in one of `allowed`.
    fn require(&self, function: &str, allowed: &[Machine]) -> Result<(), Error> {
        if allowed.contains(&self.core.machine) {
            Ok(())
        } else {
            Err(Error::new(format!(
                "{function} is not allowed in state {:?} (allowed in: {allowed:?})",
                self.core.machine
            )))
        }
    }

    /// fails unless the instance is of `kind`.
    fn require_kind(&self, function: &str, kind: FmuKind) -> Result<(), Error> {
        if self.kind == kind {
            Ok(())
        } else {
            Err(Error::new(format!(
                "{function} is a {kind:?} function, but this instance was instantiated for {:?}",
                self.kind
            )))
        }
    }

    /// The states as they stand: the start values until initialization
    /// ends, the state vector afterwards.
    fn current_state(&self) -> &[f64] {
        if self.core.machine.is_initialized() {
            &self.core.x
        } else {
            &self.core.starts
        }
    }

    /// The plant: the one built at initialization, or, before that, one
    /// built from the parameters set so far.
    fn plant(&self) -> Result<Cow<'_, Plant>, Error> {
        match &self.plant {
            Some(plant) if self.core.machine.is_initialized() => Ok(Cow::Borrowed(plant)),
            _ => Plant::new(self.core.network.clone())
                .map(Cow::Owned)
                .map_err(|err| self.invalid_network(&err)),
        }
    }

    /// An error naming the FMU parameter behind a network validation error.
    fn invalid_network(&self, err: &ModelError) -> Error {
        if let ModelError::Invalid {
            field,
            value,
            expected,
            ..
        } = err
        {
            if let Some(var) = self
                .vars
                .iter()
                .find(|v| matches!(v.kind, Kind::Param(p) if values::network_field(p) == *field))
            {
                return Error::new(format!(
                    "invalid parameters: {} = {value} (network field {field}): expected {expected}",
                    var.name
                ));
            }
        }
        Error::new(format!("invalid parameters: {err}"))
    }

    /// fmi2SetupExperiment. The tolerance is accepted and ignored: the
    /// plant is stepped exactly.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time_s: f64,
        stop_time_s: Option<f64>,
    ) -> Result<Warnings, Error> {
        self.require("fmi2SetupExperiment", &[Machine::Instantiated])?;
        if !start_time_s.is_finite() {
            return Err(Error::new(format!(
                "startTime = {start_time_s}: expected a finite number"
            )));
        }
        if let Some(stop) = stop_time_s {
            if !(stop.is_finite() && stop >= start_time_s) {
                return Err(Error::new(format!(
                    "stopTime = {}: expected a finite number >= startTime = {}",
                    Num(stop),
                    Num(start_time_s)
                )));
            }
        }
        let mut warnings = Vec::new();
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                warnings.push(format!(
                    "tolerance = {} is not a positive number; ignored (the plant is stepped exactly)",
                    Num(tol)
                ));
            }
        }
        self.core.time_s = start_time_s;
        self.core.stop_time_s = stop_time_s;
        Ok(warnings)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        self.require("fmi2EnterInitializationMode", &[Machine::Instantiated])?;
        self.core.machine = Machine::InitializationMode;
        Ok(())
    }

    /// fmi2ExitInitializationMode: validates the parameters, builds the
    /// plant, and sets the states to their start values.
    pub fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        self.require("fmi2ExitInitializationMode", &[Machine::InitializationMode])?;
        self.core
            .network
            .validate()
            .map_err(|err| self.invalid_network(&err))?;
        let plant =
            Plant::new(self.core.network.clone()).map_err(|err| self.invalid_network(&err))?;
        self.plant = Some(plant);
        self.core.x = self.core.starts.clone();
        self.core.machine = match self.kind {
            FmuKind::ModelExchange => Machine::EventMode,
            FmuKind::CoSimulation => Machine::StepComplete,
        };
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), Error> {
        self.require(
            "fmi2Terminate",
            &[
                Machine::EventMode,
                Machine::ContinuousTimeMode,
                Machine::StepComplete,
            ],
        )?;
        self.core.machine = Machine::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to Instantiated with the FMU's defaults.
    pub fn reset(&mut self) {
        self.core = default_core(&self.defaults, &self.vars, self.layout);
        self.plant = None;
        self.stepper = Stepper::new();
    }

    /// Records that a call panicked: the instance may be inconsistent.
    pub fn mark_error(&mut self) {
        self.core.machine = Machine::Error;
    }

    /// fmi2DoStep: advances by `step_s` with the inputs held, exactly.
    pub fn do_step(&mut self, current_time_s: f64, step_s: f64) -> Result<(), Error> {
        self.require_kind("fmi2DoStep", FmuKind::CoSimulation)?;
        self.require("fmi2DoStep", &[Machine::StepComplete])?;
        let time = self.core.time_s;
        if !current_time_s.is_finite()
            || (current_time_s - time).abs() > TIME_TOLERANCE * time.abs().max(1.0)
        {
            return Err(Error::new(format!(
                "currentCommunicationPoint = {} does not match the FMU's time {}",
                Num(current_time_s),
                Num(time)
            )));
        }
        if !(step_s.is_finite() && step_s >= 0.0) {
            return Err(Error::new(format!(
                "communicationStepSize = {}: expected a finite number >= 0",
                Num(step_s)
            )));
        }
        let plant = self
            .plant
            .as_ref()
            .ok_or_else(|| Error::new("the plant was not built at initialization"))?;
        let mut x = self.core.x.clone();
        self.stepper
            .step(plant, &mut x, &self.core.inputs, step_s)
            .map_err(|err| {
                Error::new(format!("the step from t = {} s failed: {err}", Num(time)))
            })?;
        let end = current_time_s + step_s;
        self.check_states(&x).map_err(|why| {
            Error::new(format!(
                "the step from t = {} s to {} s gives {why}; the step is not taken (the FMU stays at t = {} s)",
                Num(time),
                Num(end),
                Num(time)
            ))
        })?;
        self.core.x = x;
        self.core.time_s = end;
        Ok(())
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime) and the like: the status
    /// functions exist for asynchronous steps, which this FMU never makes.
    fn require_status(&self, function: &str) -> Result<(), Error> {
        self.require_kind(function, FmuKind::CoSimulation)?;
        self.require(
            function,
            &[Machine::StepComplete, Machine::Terminated, Machine::Error],
        )
    }

    /// The time reached by the last successful fmi2DoStep.
    pub fn last_successful_time_s(&self) -> Result<f64, Error> {
        self.require_status("fmi2GetRealStatus")?;
        Ok(self.core.time_s)
    }

    /// Whether the FMU asks to stop (never).
    pub fn terminated(&self) -> Result<bool, Error> {
        self.require_status("fmi2GetBooleanStatus")?;
        Ok(false)
    }

    /// A status kind this FMU has no value for.
    pub fn unavailable_status(&self, function: &str, kind: &str) -> Result<(), Error> {
        self.require_status(function)?;
        Err(Error::discard(format!(
            "status {kind} is not available: this FMU never returns fmi2Pending (steps are synchronous)"
        )))
    }

    /// fmi2EnterEventMode.
    pub fn enter_event_mode(&mut self) -> Result<(), Error> {
        self.require_kind("fmi2EnterEventMode", FmuKind::ModelExchange)?;
        self.require(
            "fmi2EnterEventMode",
            &[Machine::ContinuousTimeMode, Machine::EventMode],
        )?;
        self.core.machine = Machine::EventMode;
        Ok(())
    }

    /// fmi2NewDiscreteStates: this FMU has no discrete states or events.
    pub fn new_discrete_states(&mut self) -> Result<EventInfo, Error> {
        self.require_kind("fmi2NewDiscreteStates", FmuKind::ModelExchange)?;
        self.require("fmi2NewDiscreteStates", &[Machine::EventMode])?;
        Ok(EventInfo::default())
    }

    /// fmi2EnterContinuousTimeMode.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), Error> {
        self.require_kind("fmi2EnterContinuousTimeMode", FmuKind::ModelExchange)?;
        self.require("fmi2EnterContinuousTimeMode", &[Machine::EventMode])?;
        self.core.machine = Machine::ContinuousTimeMode;
        Ok(())
    }

    /// fmi2CompletedIntegratorStep: returns (enterEventMode,
    /// terminateSimulation), both always false.
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        self.require_kind("fmi2CompletedIntegratorStep", FmuKind::ModelExchange)?;
        self.require(
            "fmi2CompletedIntegratorStep",
            &[Machine::ContinuousTimeMode],
        )?;
        Ok((false, false))
    }

    /// fmi2SetTime.
    pub fn set_time(&mut self, time_s: f64) -> Result<(), Error> {
        self.require_kind("fmi2SetTime", FmuKind::ModelExchange)?;
        self.require(
            "fmi2SetTime",
            &[Machine::EventMode, Machine::ContinuousTimeMode],
        )?;
        if !time_s.is_finite() {
            return Err(Error::new(format!(
                "time = {time_s}: expected a finite number"
            )));
        }
        self.core.time_s = time_s;
        Ok(())
    }

    fn check_state_len(&self, what: &str, n: usize) -> Result<(), Error> {
        if n == self.layout.len() {
            Ok(())
        } else {
            Err(Error::new(format!(
                "{what} = {n}, but the FMU has {} continuous states",
                self.layout.len()
            )))
        }
    }

    /// The first state of `x` that is not a finite temperature in
    /// [`STATE_TEMP_K`], as `<name> = <value> K, …`: the plant's own check
    /// of its results (the exact solution stays within the inputs' and
    /// start values' range, so a state outside is a numerical failure).
    fn check_states(&self, x: &[f64]) -> Result<(), String> {
        match x.iter().position(|&v| !STATE_TEMP_K.contains(v)) {
            None => Ok(()),
            Some(i) => Err(format!(
                "{} = {} K, outside the plausible range {} of the plant's temperatures",
                variables::state_name(&self.core.network, self.layout, i),
                Num(x[i]),
                STATE_TEMP_K
            )),
        }
    }

    /// fmi2SetContinuousStates: all values must be finite (else nothing
    /// is set).
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        self.require_kind("fmi2SetContinuousStates", FmuKind::ModelExchange)?;
        self.require(
            "fmi2SetContinuousStates",
            &[Machine::ContinuousTimeMode, Machine::EventMode],
        )?;
        self.check_state_len("nx", x.len())?;
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = variables::state_name(&self.core.network, self.layout, i);
            return Err(Error::new(format!(
                "state {name} = {}: expected a finite number; no state was set",
                x[i]
            )));
        }
        self.check_states(x)
            .map_err(|why| Error::new(format!("states with {why}; no state was set")))?;
        self.core.x.copy_from_slice(x);
        Ok(())
    }

    /// fmi2GetContinuousStates.
    pub fn get_continuous_states(&self, x: &mut [f64]) -> Result<(), Error> {
        self.require_kind("fmi2GetContinuousStates", FmuKind::ModelExchange)?;
        self.require("fmi2GetContinuousStates", &GET_STATES)?;
        self.check_state_len("nx", x.len())?;
        x.copy_from_slice(self.current_state());
        Ok(())
    }

    /// fmi2GetDerivatives: dx/dt at the current states, inputs and flows.
    pub fn get_derivatives(&self, dx: &mut [f64]) -> Result<(), Error> {
        self.require_kind("fmi2GetDerivatives", FmuKind::ModelExchange)?;
        self.require("fmi2GetDerivatives", &GET_STATES)?;
        self.check_state_len("nx", dx.len())?;
        self.derivatives(dx)
    }

    /// dx/dt at the current states (also behind the `der(...)` variables).
    fn derivatives(&self, dx: &mut [f64]) -> Result<(), Error> {
        let plant = self.plant()?;
        let flows = plant.flows(&self.core.inputs);
        plant.derivatives(self.current_state(), &self.core.inputs, &flows, dx);
        match dx.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => Err(Error::new(format!(
                "der({}) = {}: the derivative is not a finite number",
                variables::state_name(&self.core.network, self.layout, i),
                dx[i]
            ))),
        }
    }

    /// fmi2GetEventIndicators: there are none.
    pub fn get_event_indicators(&self, indicators: &mut [f64]) -> Result<(), Error> {
        self.require_kind("fmi2GetEventIndicators", FmuKind::ModelExchange)?;
        self.require("fmi2GetEventIndicators", &GET_STATES)?;
        if indicators.is_empty() {
            Ok(())
        } else {
            Err(Error::new(format!(
                "ni = {}, but the FMU has no event indicators",
                indicators.len()
            )))
        }
    }

    /// fmi2GetNominalsOfContinuousStates: 1 for every state, the default
    /// of the modelDescription's `nominal` attribute.
    pub fn get_nominals(&self, nominals: &mut [f64]) -> Result<(), Error> {
        self.require_kind("fmi2GetNominalsOfContinuousStates", FmuKind::ModelExchange)?;
        let mut allowed = GET_STATES.to_vec();
        allowed.push(Machine::Instantiated);
        self.require("fmi2GetNominalsOfContinuousStates", &allowed)?;
        self.check_state_len("nx", nominals.len())?;
        nominals.fill(1.0);
        Ok(())
    }
}

/// The state of a fresh instance: the network as read, the start values
/// and input values of the variable table, time 0.
fn default_core(network: &Network, vars: &[Variable], layout: StateLayout) -> Core {
    let mut starts = vec![0.0; layout.len()];
    let mut inputs = Inputs {
        ambient_temp_k: variables::DEFAULT_AMBIENT_K,
        supply_temp_set_k: variables::DEFAULT_SUPPLY_SET_K,
        producer_flow_set_kg_s: network.producer.max_flow_kg_s,
        flow_requests_kg_s: vec![0.0; network.building_count()],
    };
    for var in vars {
        let Some(start) = var.start else { continue };
        match var.kind {
            Kind::Start(i) => starts[i] = start,
            Kind::Input(slot) => *values::input_mut(&mut inputs, slot) = start,
            _ => {}
        }
    }
    Core {
        machine: Machine::Instantiated,
        network: network.clone(),
        x: starts.clone(),
        starts,
        inputs,
        time_s: 0.0,
        stop_time_s: None,
    }
}

/// The value of an input.
fn input_value(inputs: &Inputs, slot: InputSlot) -> f64 {
    match slot {
        InputSlot::AmbientTemp => inputs.ambient_temp_k,
        InputSlot::SupplyTempSet => inputs.supply_temp_set_k,
        InputSlot::ProducerFlowSet => inputs.producer_flow_set_kg_s,
        InputSlot::FlowRequest(i) => inputs.flow_requests_kg_s[i],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepping() -> Instance {
        let json = include_str!("../../../scenarios/networks/paper-3.json");
        let network = Network::from_json(json).expect("valid network");
        let mut instance = Instance::new(FmuKind::CoSimulation, network);
        instance.setup_experiment(None, 0.0, None).expect("setup");
        instance.enter_initialization_mode().expect("enter");
        instance.exit_initialization_mode().expect("exit");
        instance
    }

    /// Issue 8, item 7: a step that ends in an implausible or non-finite
    /// state is an error naming the state, and the step is not taken.
    #[test]
    fn a_step_to_an_implausible_state_is_an_error_and_not_taken() {
        for (bad, shown) in [
            (1e4, "A.T_S1 = 9999."),
            (f64::NAN, "state after step = non-finite"),
        ] {
            let mut instance = stepping();
            instance.do_step(0.0, 900.0).expect("a plausible step");
            // A state no physics can reach (as a numerical failure would
            // leave it): the next step cannot bring it back in range.
            instance.core.x[1] = bad;
            let before = instance.core.x.clone();
            let err = instance.do_step(900.0, 1.0).expect_err("implausible");
            assert_eq!(err.status, crate::Status::Error);
            assert!(err.message.contains(shown), "{}", err.message);
            assert!(err.message.contains("from t = 900 s"), "{}", err.message);
            assert_eq!(instance.time_s(), 900.0);
            assert_eq!(instance.core.x[0], before[0]);
        }
        let mut instance = stepping();
        instance.core.x[1] = 1e4;
        let err = instance.do_step(0.0, 1.0).expect_err("implausible");
        assert!(
            err.message
                .contains("outside the plausible range [100, 600] K"),
            "{}",
            err.message
        );
    }
}
