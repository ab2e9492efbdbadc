//! DecMPC (SPEC §3.2): every building solves its own NMPC alone, with its
//! measured supply temperature held over the horizon; no communication.
//! The producer runs in reactive mode inside the plant, so the producer
//! set-points of the decision are passed through unchanged.

use crate::building::{termination_code, BuildingInstance, DecMpcTuning};
use crate::check_controller_inputs;
use crate::dmpc::split_measurement;
use crate::network::ControlNetwork;
use crate::nmpc::{Sqp, Termination};
use crate::{Controller, ControllerError, Decision, DecisionHealth, Measurement, Profile};

/// The decentralized controller.
#[derive(Debug)]
pub struct DecMpc {
    network: ControlNetwork,
    /// The buildings: their node, their water (with their exchanger's
    /// friction factor) and their data.
    buildings: Vec<(usize, models::Water, models::Building)>,
    sample_time_s: f64,
    ambient_k: Profile,
    setpoints_k: Vec<Profile>,
    tuning: DecMpcTuning,
    producer_set: (f64, f64),
    solvers: Vec<Sqp>,
    plans: Vec<Option<Vec<f64>>>,
    instances: Vec<BuildingInstance>,
}

impl DecMpc {
    /// A DecMPC for `network` sampled every `sample_time_s`, knowing the
    /// ambient temperature and every building's set-point exactly \[K\];
    /// `producer_set` = (supply temperature \[K\], flow [kg/s]) handed to the
    /// plant unchanged.
    pub fn new(
        network: impl Into<ControlNetwork>,
        sample_time_s: f64,
        ambient_k: Profile,
        setpoints_k: Vec<Profile>,
        tuning: DecMpcTuning,
        producer_set: (f64, f64),
    ) -> Result<Self, ControllerError> {
        let network = network.into();
        tuning.validate()?;
        check_controller_inputs(&network, sample_time_s, &setpoints_k)?;
        let buildings: Vec<_> = network
            .nodes
            .iter()
            .enumerate()
            .filter_map(|(i, node)| match &node.substation {
                Some(crate::Substation::Building {
                    building,
                    friction_factor,
                }) => Some((
                    i,
                    models::Water {
                        friction_factor: *friction_factor,
                        ..network.water
                    },
                    (**building).clone(),
                )),
                _ => None,
            })
            .collect();
        let n = buildings.len();
        crate::error::check_problem_memory(&[(4, 1)], tuning.horizon_steps, n)?;
        Ok(DecMpc {
            buildings,
            sample_time_s,
            ambient_k,
            setpoints_k,
            tuning,
            producer_set,
            solvers: (0..n).map(|_| Sqp::new()).collect(),
            plans: vec![None; n],
            instances: Vec::new(),
            network,
        })
    }

    /// The problems solved at the last decision, one per building.
    pub fn last_instances(&self) -> &[BuildingInstance] {
        &self.instances
    }

    /// The previous plan shifted by one step (last entry repeated).
    fn shifted(&self, plan: &[f64]) -> Vec<f64> {
        let k = self.tuning.horizon_steps;
        let (states, inputs) = plan.split_at(4 * k);
        let mut z = Vec::with_capacity(plan.len());
        z.extend_from_slice(&states[4..]);
        z.extend_from_slice(&states[4 * (k - 1)..]);
        z.extend_from_slice(&inputs[1..]);
        z.push(inputs[k - 1]);
        z
    }
}

impl Controller for DecMpc {
    fn name(&self) -> &str {
        "decmpc"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        for (_, _, b) in &self.buildings {
            for what in ["status", "iterations", "fallback", "cost"] {
                names.push(format!("{}.{what}", b.name));
            }
        }
        names
    }

    fn last_problems(&self) -> Vec<(String, String)> {
        self.instances
            .iter()
            .map(|inst| {
                let json = serde_json::to_string_pretty(inst).unwrap_or_default();
                (inst.building.name.clone(), json)
            })
            .collect()
    }

    fn decide(&mut self, m: &Measurement) -> Result<Decision, ControllerError> {
        let measured = split_measurement(&self.network, m)?;
        let k = self.tuning.horizon_steps;
        let t0 = m.time_s;
        let at = |j: usize| t0 + j as f64 * self.sample_time_s;
        let ambient: Vec<f64> = (0..=k).map(|j| self.ambient_k.value_at(at(j))).collect();
        let mut requests = Vec::with_capacity(self.buildings.len());
        let mut diagnostics = Vec::new();
        let mut health = DecisionHealth::default();
        self.instances.clear();
        for (i, (node, water, building)) in self.buildings.iter().enumerate() {
            let t = &measured[*node];
            let instance = BuildingInstance {
                water: *water,
                building: building.clone(),
                sample_time_s: self.sample_time_s,
                measured_k: [t[1], t[2], t[3], t[4]],
                supply_temp_k: t[0],
                ambient_k: ambient.clone(),
                setpoint_k: (1..=k)
                    .map(|j| self.setpoints_k[i].value_at(at(j)))
                    .collect(),
                tuning: self.tuning,
                initial_guess: self.plans[i].as_deref().map(|p| self.shifted(p)),
            };
            let solved = instance.solve(&mut self.solvers[i])?;
            let converged = solved.sqp.termination == Termination::Converged;
            // A non-converged solve never reaches the plant: the previous
            // plan's next move stands in (or, with no plan yet, no flow).
            let (flow, fallback) = if converged {
                self.plans[i] = Some(solved.sqp.z.clone());
                (solved.flows_kg_s[0], false)
            } else {
                let next = self.plans[i]
                    .as_deref()
                    .map(|p| p[4 * k + 1.min(k - 1)])
                    .unwrap_or(0.0);
                if let Some(plan) = self.plans[i].take() {
                    self.plans[i] = Some(self.shifted(&plan));
                }
                (next, true)
            };
            health.solves += 1;
            match solved.sqp.termination {
                Termination::Converged => {}
                Termination::QpFailed(_) => health.failed += 1,
                _ => health.unconverged += 1,
            }
            health.fallbacks += usize::from(fallback);
            requests.push(flow.clamp(0.0, solved.max_flow_kg_s));
            diagnostics.extend([
                termination_code(&solved.sqp.termination),
                solved.sqp.iterations as f64,
                if fallback { 1.0 } else { 0.0 },
                solved.sqp.cost,
            ]);
            self.instances.push(instance);
        }
        Ok(Decision {
            supply_temp_set_k: self.producer_set.0,
            producer_flow_set_kg_s: self.producer_set.1,
            flow_requests_kg_s: requests,
            diagnostics,
            health,
        })
    }
}
