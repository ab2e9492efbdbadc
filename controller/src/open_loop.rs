//! The open-loop controller: set-points from schedules, no feedback.

use crate::{Controller, ControllerError, Decision, DecisionHealth, Measurement, Profile};

/// Applies scheduled set-points regardless of the measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoop {
    /// Requested supply temperature \[K\].
    pub supply_temp_k: Profile,
    /// Requested producer flow [kg/s].
    pub producer_flow_kg_s: Profile,
    /// Valve flow request of every building [kg/s], in network order.
    pub flow_requests_kg_s: Vec<Profile>,
}

impl Controller for OpenLoop {
    fn name(&self) -> &str {
        "open_loop"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        Vec::new()
    }

    fn decide(&mut self, measurement: &Measurement) -> Result<Decision, ControllerError> {
        if measurement.user_flows_kg_s.len() != self.flow_requests_kg_s.len() {
            return Err(ControllerError::size(
                "measurement: user flows",
                measurement.user_flows_kg_s.len(),
                self.flow_requests_kg_s.len(),
            ));
        }
        let t = measurement.time_s;
        Ok(Decision {
            supply_temp_set_k: self.supply_temp_k.value_at(t),
            producer_flow_set_kg_s: self.producer_flow_kg_s.value_at(t),
            flow_requests_kg_s: self
                .flow_requests_kg_s
                .iter()
                .map(|p| p.value_at(t))
                .collect(),
            diagnostics: Vec::new(),
            health: DecisionHealth::default(),
        })
    }
}
