//! The whole plant: the network's ODEs (SPEC §1.3), both producer modes
//! (§1.4) and the derived quantities (§1.6).

use crate::error::ModelError;
use crate::hydraulics::{allocate, max_user_flows_kg_s, reactive_producer_flow_kg_s, Flows};
use crate::network::{Building, Network, Pipe, ProducerMode, Water};
use crate::thermal::{Inflow, Segment, StateLayout, ThermalMass, Volume};
use crate::topology::Topology;

/// What the plant receives from outside, held over a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Ambient temperature T_amb \[K\].
    pub ambient_temp_k: f64,
    /// Requested supply temperature T_HP^set \[K\] (setpoint mode).
    pub supply_temp_set_k: f64,
    /// Requested producer flow ṁ_HP^set [kg/s] (setpoint mode).
    pub producer_flow_set_kg_s: f64,
    /// Valve flow request ṁ_U,i^req of every building [kg/s].
    pub flow_requests_kg_s: Vec<f64>,
    /// Flow set-point of every leaf's bypass [kg/s], in
    /// [`crate::Topology::leaves`] order (one for a line; 0 by default).
    pub bypass_flow_sets_kg_s: Vec<f64>,
}

impl Inputs {
    /// Checks that every input is a finite number, that there is one
    /// request per building and one bypass set-point per leaf.
    pub fn validate(&self, buildings: usize, leaves: usize) -> Result<(), ModelError> {
        let finite = |name: &str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(ModelError::BadInput {
                    name: name.to_owned(),
                    value: value.to_string(),
                    expected: "a finite number".to_owned(),
                })
            }
        };
        finite("T_amb", self.ambient_temp_k)?;
        finite("HP.T_supply_set", self.supply_temp_set_k)?;
        finite("HP.m_flow_set", self.producer_flow_set_kg_s)?;
        if self.flow_requests_kg_s.len() != buildings {
            return Err(ModelError::BadInput {
                name: "flow requests".to_owned(),
                value: self.flow_requests_kg_s.len().to_string(),
                expected: format!("{buildings} requests, one per building"),
            });
        }
        for (i, r) in self.flow_requests_kg_s.iter().enumerate() {
            finite(&format!("flow request of building {i}"), *r)?;
        }
        if self.bypass_flow_sets_kg_s.len() != leaves {
            return Err(ModelError::BadInput {
                name: "bypass flow set-points".to_owned(),
                value: self.bypass_flow_sets_kg_s.len().to_string(),
                expected: format!("{leaves} set-points, one per leaf"),
            });
        }
        for (j, r) in self.bypass_flow_sets_kg_s.iter().enumerate() {
            finite(&format!("flow set-point of bypass {j}"), *r)?;
        }
        Ok(())
    }
}

/// Where the reactive producer's supply command sits relative to its
/// limits. In each regime the plant is affine in the temperatures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Saturation {
    /// T_cmd = T_nom + K_T (T_ret^set − T_R,1) lies within the limits.
    Free,
    /// T_cmd is held at the upper limit.
    High,
    /// T_cmd is held at the lower limit.
    Low,
}

/// The thermal coefficients of one building, derived from the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildingCoefficients {
    /// Supply main segment F.
    pub supply: Volume,
    /// Hot service pipe S1.
    pub service_supply: Volume,
    /// Heat exchanger S2; its conductance couples it to the building.
    pub exchanger: Volume,
    /// The building's thermal mass.
    pub mass: ThermalMass,
    /// Cold service pipe S3.
    pub service_return: Volume,
    /// Return main segment R.
    pub ret: Volume,
}

/// The six temperatures of a building \[K\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentTemps {
    /// Supply main segment F.
    pub supply_k: f64,
    /// Hot service pipe S1.
    pub service_supply_k: f64,
    /// Heat exchanger S2.
    pub exchanger_k: f64,
    /// The building b.
    pub building_k: f64,
    /// Cold service pipe S3.
    pub service_return_k: f64,
    /// Return main segment R.
    pub return_k: f64,
}

impl SegmentTemps {
    /// The temperatures in [`Segment::ALL`] order.
    pub fn as_array(&self) -> [f64; 6] {
        [
            self.supply_k,
            self.service_supply_k,
            self.exchanger_k,
            self.building_k,
            self.service_return_k,
            self.return_k,
        ]
    }
}

/// The flows a building's heat balances see [kg/s]; in the plant they
/// satisfy the mass balances, in a distributed controller's subproblem the
/// coupling copies are independent variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildingFlows<'a> {
    /// Flow through the supply segment F (its outflow).
    pub supply_kg_s: f64,
    /// User flow through S1, S2, S3.
    pub user_kg_s: f64,
    /// Flow out of the return segment R.
    pub return_kg_s: f64,
    /// The stream entering F (from the parent's supply node or the
    /// producer).
    pub inlet: Inflow,
    /// The streams entering R besides the building's own S3 flow: each
    /// child's return in order, or a leaf's bypass (SPEC §6.4).
    pub returns: &'a [Inflow],
}

impl BuildingCoefficients {
    /// The coefficients of `building` with water `water`.
    pub fn new(water: &Water, building: &Building) -> Self {
        let volume = |pipe: &Pipe| Volume::of_pipe(water, pipe);
        BuildingCoefficients {
            supply: volume(&building.pipes.supply),
            service_supply: volume(&building.pipes.service_supply),
            exchanger: volume(&building.pipes.exchanger),
            mass: ThermalMass {
                heat_capacity_j_k: building.heat_capacity_j_k,
                envelope_conductance_w_k: building.envelope_conductance_w_k(),
            },
            service_return: volume(&building.pipes.service_return),
            ret: volume(&building.pipes.ret),
        }
    }

    /// dT/dt of the building's six states (SPEC §1.3): the one wiring of a
    /// building's heat balances, shared by the plant and the prediction
    /// models of the controllers.
    pub fn rates(
        &self,
        specific_heat_j_kg_k: f64,
        t: &SegmentTemps,
        m: &BuildingFlows<'_>,
        ambient_k: f64,
    ) -> SegmentTemps {
        let cp = specific_heat_j_kg_k;
        let user = |temp_k: f64| Inflow {
            mass_flow_kg_s: m.user_kg_s,
            temp_k,
        };
        SegmentTemps {
            supply_k: self
                .supply
                .rate(cp, &[m.inlet], m.supply_kg_s, t.supply_k, ambient_k),
            service_supply_k: self.service_supply.rate(
                cp,
                &[user(t.supply_k)],
                m.user_kg_s,
                t.service_supply_k,
                ambient_k,
            ),
            exchanger_k: self.exchanger.rate(
                cp,
                &[user(t.service_supply_k)],
                m.user_kg_s,
                t.exchanger_k,
                t.building_k,
            ),
            building_k: self.mass.rate(
                self.exchanger.exchange_w(t.exchanger_k, t.building_k),
                t.building_k,
                ambient_k,
            ),
            service_return_k: self.service_return.rate(
                cp,
                &[user(t.exchanger_k)],
                m.user_kg_s,
                t.service_return_k,
                ambient_k,
            ),
            return_k: self.ret.rate(
                cp,
                std::iter::once(&user(t.service_return_k)).chain(m.returns),
                m.return_kg_s,
                t.return_k,
                ambient_k,
            ),
        }
    }
}

/// Derived quantities of one plant state (SPEC §1.6).
#[derive(Debug, Clone, PartialEq)]
pub struct Quantities {
    /// All flows after allocation.
    pub flows: Flows,
    /// Supply temperature T_HP actually delivered \[K\].
    pub supply_temp_k: f64,
    /// Return temperature at the producer, T_R,1 \[K\].
    pub return_temp_k: f64,
    /// Heat fed by the producer, Q_HP = ṁ_HP c_p T_HP − ṁ_R,1 c_p T_R,1 \[W\].
    pub producer_heat_w: f64,
    /// Heat to each building, Q_b,i = G_S2 (T_S2,i − T_b,i) \[W\].
    pub building_heat_w: Vec<f64>,
    /// Heat lost by all pipes to the ambient, Σ h A (T − T_amb) \[W\].
    pub loss_w: f64,
}

/// The plant model of a network: the ODEs dT/dt = f(T, inputs).
#[derive(Debug, Clone)]
pub struct Plant {
    network: Network,
    mode: ProducerMode,
    layout: StateLayout,
    topology: Topology,
    coefficients: Vec<BuildingCoefficients>,
    /// One per leaf, in leaf order.
    bypasses: Vec<Volume>,
    max_user_kg_s: Vec<f64>,
}

impl Plant {
    /// Builds the plant of a network (validated first), in the network's
    /// producer mode.
    pub fn new(network: Network) -> Result<Self, ModelError> {
        network.validate()?;
        let topology = network.topology()?;
        let coefficients = network
            .buildings
            .iter()
            .map(|b| BuildingCoefficients::new(&network.water, b))
            .collect();
        Ok(Plant {
            mode: network.producer.mode,
            layout: StateLayout::with_leaves(network.building_count(), topology.leaves().len()),
            bypasses: topology
                .leaves()
                .iter()
                .map(|&leaf| Volume::of_pipe(&network.water, network.bypass_of(leaf)))
                .collect(),
            topology,
            max_user_kg_s: max_user_flows_kg_s(&network),
            coefficients,
            network,
        })
    }

    /// The network the plant was built from.
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// The producer mode in force.
    pub fn mode(&self) -> ProducerMode {
        self.mode
    }

    /// The state layout (6 N + L + 1 temperatures).
    pub fn layout(&self) -> StateLayout {
        self.layout
    }

    /// Who feeds whom.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// Coefficients of building `i`.
    pub fn coefficients(&self, i: usize) -> &BuildingCoefficients {
        &self.coefficients[i]
    }

    /// ṁ_U^max of every building [kg/s].
    pub fn max_user_flows_kg_s(&self) -> &[f64] {
        &self.max_user_kg_s
    }

    /// A state with every pipe at `pipe_k`, every building at `building_k`,
    /// and the producer lag at the reactive mode's nominal temperature.
    pub fn uniform_state(&self, pipe_k: f64, building_k: f64) -> Vec<f64> {
        let mut x = vec![pipe_k; self.layout.len()];
        for i in 0..self.layout.buildings() {
            x[self.layout.at(i, Segment::Building)] = building_k;
        }
        x[self.layout.producer_lag()] = self.network.producer.reactive.nominal_supply_temp_k;
        x
    }

    /// Flows after allocation for these inputs; in reactive mode the
    /// producer flow comes from its own controller (the algebraic loop
    /// solved exactly). Flows do not depend on temperatures.
    pub fn flows(&self, inputs: &Inputs) -> Flows {
        let p = &self.network.producer;
        let producer = match self.mode {
            ProducerMode::Setpoint => {
                let set = inputs.producer_flow_set_kg_s;
                if set.is_nan() {
                    0.0
                } else {
                    set.clamp(0.0, p.max_flow_kg_s)
                }
            }
            ProducerMode::Reactive => reactive_producer_flow_kg_s(
                &p.reactive,
                p.max_flow_kg_s,
                &inputs.flow_requests_kg_s,
                &self.max_user_kg_s,
            ),
        };
        allocate(
            &self.topology,
            producer,
            &inputs.flow_requests_kg_s,
            &self.max_user_kg_s,
            &inputs.bypass_flow_sets_kg_s,
        )
    }

    /// The reactive producer's unclamped supply command
    /// T_nom + K_T (T_ret^set − T_R,1) \[K\].
    fn raw_command_k(&self, x: &[f64]) -> f64 {
        let r = &self.network.producer.reactive;
        r.nominal_supply_temp_k
            + r.temp_gain
                * (r.return_temp_setpoint_k - x[self.layout.at(self.topology.root(), Segment::R)])
    }

    /// The saturation regime of the reactive producer at state `x`
    /// (always `Free` in setpoint mode).
    pub fn saturation(&self, x: &[f64]) -> Saturation {
        if self.mode == ProducerMode::Setpoint {
            return Saturation::Free;
        }
        let p = &self.network.producer;
        let cmd = self.raw_command_k(x);
        if cmd > p.max_supply_temp_k {
            Saturation::High
        } else if cmd < p.min_supply_temp_k {
            Saturation::Low
        } else {
            Saturation::Free
        }
    }

    /// The reactive command's distance to the limit that separates
    /// `regime` from its neighbour `bound` (positive inside `regime`).
    pub(crate) fn margin_k(&self, x: &[f64], bound: Saturation) -> f64 {
        let p = &self.network.producer;
        let cmd = self.raw_command_k(x);
        match bound {
            Saturation::High => cmd - p.max_supply_temp_k,
            Saturation::Low => p.min_supply_temp_k - cmd,
            Saturation::Free => 0.0,
        }
    }

    /// Supply temperature delivered by the producer \[K\].
    pub fn supply_temp_k(&self, x: &[f64], inputs: &Inputs) -> f64 {
        let p = &self.network.producer;
        match self.mode {
            ProducerMode::Setpoint => {
                let set = inputs.supply_temp_set_k;
                if set.is_nan() {
                    p.min_supply_temp_k
                } else {
                    set.clamp(p.min_supply_temp_k, p.max_supply_temp_k)
                }
            }
            ProducerMode::Reactive => x[self.layout.producer_lag()],
        }
    }

    /// dT/dt of every state for state `x`, inputs and their flows.
    pub fn derivatives(&self, x: &[f64], inputs: &Inputs, flows: &Flows, dx: &mut [f64]) {
        let regime = self.saturation(x);
        self.derivatives_in(regime, x, inputs, flows, dx);
    }

    /// dT/dt with the reactive producer held in `regime`: an affine function
    /// of `x`. This is the one place the network's heat balances are
    /// assembled (SPEC §1.3).
    pub(crate) fn derivatives_in(
        &self,
        regime: Saturation,
        x: &[f64],
        inputs: &Inputs,
        flows: &Flows,
        dx: &mut [f64],
    ) {
        let cp = self.network.water.specific_heat_j_kg_k;
        let amb = inputs.ambient_temp_k;
        let l = self.layout;
        let topology = &self.topology;
        let t = |i: usize, s: Segment| x[l.at(i, s)];
        let inflow = |m: f64, temp: f64| Inflow {
            mass_flow_kg_s: m,
            temp_k: temp,
        };

        let supply_temp_k = self.supply_temp_k(x, inputs);
        let mut returns = Vec::new();
        for i in 0..l.buildings() {
            let inlet_k = topology
                .parent(i)
                .map_or(supply_temp_k, |p| t(p, Segment::F));
            returns.clear();
            match topology.leaf_index(i) {
                Some(j) => returns.push(inflow(flows.bypass_kg_s[j], x[l.bypass(j)])),
                None => returns.extend(
                    topology
                        .children(i)
                        .iter()
                        .map(|&c| inflow(flows.return_kg_s[c], t(c, Segment::R))),
                ),
            }
            let temps = SegmentTemps {
                supply_k: t(i, Segment::F),
                service_supply_k: t(i, Segment::S1),
                exchanger_k: t(i, Segment::S2),
                building_k: t(i, Segment::Building),
                service_return_k: t(i, Segment::S3),
                return_k: t(i, Segment::R),
            };
            let flows_i = BuildingFlows {
                supply_kg_s: flows.supply_kg_s[i],
                user_kg_s: flows.user_kg_s[i],
                return_kg_s: flows.return_kg_s[i],
                inlet: inflow(flows.supply_kg_s[i], inlet_k),
                returns: &returns,
            };
            let rates = self.coefficients[i].rates(cp, &temps, &flows_i, amb);
            for (seg, rate) in Segment::ALL.iter().zip(rates.as_array()) {
                dx[l.at(i, *seg)] = rate;
            }
        }
        for (j, (&leaf, bypass)) in topology.leaves().iter().zip(&self.bypasses).enumerate() {
            let m_b = flows.bypass_kg_s[j];
            dx[l.bypass(j)] = bypass.rate(
                cp,
                &[inflow(m_b, t(leaf, Segment::F))],
                m_b,
                x[l.bypass(j)],
                amb,
            );
        }

        let lag = l.producer_lag();
        dx[lag] = match self.mode {
            ProducerMode::Setpoint => 0.0,
            ProducerMode::Reactive => {
                let p = &self.network.producer;
                let command = match regime {
                    Saturation::Free => self.raw_command_k(x),
                    Saturation::High => p.max_supply_temp_k,
                    Saturation::Low => p.min_supply_temp_k,
                };
                (command - x[lag]) / p.reactive.time_constant_s
            }
        };
    }

    /// Derived quantities at state `x` (SPEC §1.6).
    pub fn quantities(&self, x: &[f64], inputs: &Inputs) -> Quantities {
        let flows = self.flows(inputs);
        let cp = self.network.water.specific_heat_j_kg_k;
        let amb = inputs.ambient_temp_k;
        let l = self.layout;
        let supply_temp_k = self.supply_temp_k(x, inputs);
        let root = self.topology.root();
        let return_temp_k = x[l.at(root, Segment::R)];
        let building_heat_w = (0..l.buildings())
            .map(|i| {
                self.coefficients[i]
                    .exchanger
                    .exchange_w(x[l.at(i, Segment::S2)], x[l.at(i, Segment::Building)])
            })
            .collect();
        let mut loss_w = 0.0;
        for (j, bypass) in self.bypasses.iter().enumerate() {
            loss_w += bypass.exchange_w(x[l.bypass(j)], amb);
        }
        for (i, c) in self.coefficients.iter().enumerate() {
            loss_w += c.supply.exchange_w(x[l.at(i, Segment::F)], amb)
                + c.service_supply.exchange_w(x[l.at(i, Segment::S1)], amb)
                + c.service_return.exchange_w(x[l.at(i, Segment::S3)], amb)
                + c.ret.exchange_w(x[l.at(i, Segment::R)], amb);
        }
        Quantities {
            producer_heat_w: flows.producer_kg_s * cp * supply_temp_k
                - flows.return_kg_s[root] * cp * return_temp_k,
            supply_temp_k,
            return_temp_k,
            building_heat_w,
            loss_w,
            flows,
        }
    }

    /// Heat stored in the water of every pipe, Σ ρ c_p V T \[J\] (the energy
    /// balance's store: buildings and the producer lag excluded).
    pub fn stored_heat_j(&self, x: &[f64]) -> f64 {
        let l = self.layout;
        let mut stored = 0.0;
        for (j, bypass) in self.bypasses.iter().enumerate() {
            stored += bypass.heat_capacity_j_k * x[l.bypass(j)];
        }
        for (i, c) in self.coefficients.iter().enumerate() {
            stored += c.supply.heat_capacity_j_k * x[l.at(i, Segment::F)]
                + c.service_supply.heat_capacity_j_k * x[l.at(i, Segment::S1)]
                + c.exchanger.heat_capacity_j_k * x[l.at(i, Segment::S2)]
                + c.service_return.heat_capacity_j_k * x[l.at(i, Segment::S3)]
                + c.ret.heat_capacity_j_k * x[l.at(i, Segment::R)];
        }
        stored
    }

    /// Overrides the producer mode.
    pub fn set_mode(&mut self, mode: ProducerMode) {
        self.mode = mode;
    }
}
