//! The agents' side of a DMPC decision (SPEC §8): a [`Host`] runs the
//! buildings one process holds — every building (threads) or one
//! (`dhn agent`) — from their own data ([`AgentData`]), their own
//! forecasts and, each step, their own measurement ([`AgentInput`]); the
//! coordination's messages go over a [`Carrier`]. It answers every
//! building's moves ([`AgentAnswer`]); [`super::Dmpc`] (the master's side)
//! turns them into the decision.

use models::{Topology, Water};
use serde::{Deserialize, Serialize};

use super::carrier::{Carrier, Reduce};
use super::coordination::{CoordinationTermination, Coordinator, SubproblemWork};
use super::subproblem::{Agent, BuildingProblem, ColdStart, Known, LocalData};
use super::tuning::DmpcTuning;
use crate::network::{ControlNetwork, ControlNode};
use crate::nmpc::Termination;
use crate::{ControllerError, Profile};

/// What one node's agent is given of the network (SPEC §8): its own node
/// (a building with its own pipes, its bypass pipe if it is a leaf; a
/// junction's or a draw's pipe and forecast), the water, the producer's
/// limits if it is the root, and the network's shape (every node's
/// parent, by index: the order of the sweeps). Nothing of another node's
/// parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentData {
    /// The node's index in the network.
    pub index: usize,
    /// Every node's parent (None for the root), by index.
    pub parents: Vec<Option<usize>>,
    /// The water's properties.
    pub water: Water,
    /// The node: its pipes, its substation, its bypass.
    pub node: ControlNode,
    /// The producer's limits (the root only).
    pub producer: Option<ProducerLimits>,
}

/// The producer's limits, which the root's plan must keep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProducerLimits {
    /// Lowest supply temperature \[K\].
    pub min_supply_temp_k: f64,
    /// Highest supply temperature \[K\].
    pub max_supply_temp_k: f64,
    /// Largest flow [kg/s].
    pub max_flow_kg_s: f64,
    /// Whether the pump follows the network (`demand` mode): its flow is
    /// then no set-point and has no rate limit.
    #[serde(default)]
    pub follows_network: bool,
}

impl AgentData {
    /// Node `index`'s share of `network`.
    pub fn of(network: &ControlNetwork, topology: &Topology, index: usize) -> Self {
        let p = &network.producer;
        let root = topology.parent(index).is_none();
        AgentData {
            index,
            parents: (0..topology.len()).map(|i| topology.parent(i)).collect(),
            water: network.water,
            node: network.nodes[index].clone(),
            producer: root.then_some(ProducerLimits {
                min_supply_temp_k: p.min_supply_temp_k,
                max_supply_temp_k: p.max_supply_temp_k,
                max_flow_kg_s: p.max_flow_kg_s,
                follows_network: network.pump_follows(),
            }),
        }
    }

    /// Its ṁ_U^max [kg/s] (0 but for a building).
    pub fn max_user_flow_kg_s(&self) -> f64 {
        self.node.max_user_flow_kg_s(&self.water)
    }
}

/// What the master hands one building's agent at t_k: its own
/// measurement, the producer's applied set-points for the root, and when
/// it starts cold (the first step, or after a restart) its t = 0 guess.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentInput {
    /// t_k \[s\].
    pub time_s: f64,
    /// Its measured T_F, T_S1, T_S2, T_b, T_S3, T_R (+ T_B for a leaf) \[K\].
    pub measured_k: Vec<f64>,
    /// The producer's set-points applied over the previous interval (T_HP
    /// \[K\], ṁ_HP [kg/s]); the root only.
    pub producer_applied: Option<(f64, f64)>,
    /// Its t = 0 guess, when it starts cold.
    pub cold_start: Option<ColdStart>,
    /// Its edges whose other side starts afresh: their multipliers go back
    /// to zero.
    pub fresh_edges: Vec<usize>,
}

/// What one building's agent answers for a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentAnswer {
    /// Its valve request: its plan's first ṁ_U, within its bounds [kg/s].
    pub user_flow_kg_s: f64,
    /// The root's: the producer's set-points from its plan's first move
    /// (T_HP \[K\], ṁ_HP [kg/s]), within the producer's limits.
    pub producer: Option<(f64, f64)>,
    /// Its own cost of its plan.
    pub plan_cost: f64,
    /// Its last local solve's status.
    pub termination: Termination,
    /// Its SQP iterations over the rounds.
    pub sqp_iterations: usize,
    /// Its local solves, those stopped at a limit and those that failed.
    pub solves: usize,
    /// Of those, stopped by an iteration or line-search limit.
    pub unconverged: usize,
    /// Of those, failed.
    pub failed: usize,
    /// Whether every building's plan fell back on the previous one (a
    /// failed solve anywhere, or a step broken off).
    pub fell_back: bool,
    /// Whether the step was broken off (a building missing): the plan is
    /// the previous one shifted.
    pub broken: bool,
    /// Whether the agent did not answer: the master's stand-in, its
    /// previous request.
    pub missing: bool,
}

/// A host's answers for a step, with the coordination's rounds (every
/// building's, the same on every host).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HostOutcome {
    /// Every hosted building's answer, in the order of the inputs.
    pub answers: Vec<AgentAnswer>,
    /// The rounds' values, in the method's columns' order.
    pub rounds: Vec<Vec<f64>>,
    /// Why the rounds ended.
    pub termination: CoordinationTermination,
}

/// A node's known signals: the ambient temperature, the ground's if the
/// pipes lose heat to it, and a building's set-point.
#[derive(Debug, Clone)]
struct Forecast {
    ambient_k: Profile,
    ground_k: Option<Profile>,
    setpoint_k: Option<Profile>,
}

/// The buildings one process runs, with the coordination's state (its
/// multipliers, penalties) for their edges.
#[derive(Debug)]
pub struct Host {
    agents: Vec<Agent>,
    forecasts: Vec<Forecast>,
    coordinator: Box<dyn Coordinator>,
    tuning: DmpcTuning,
    threads: usize,
    started: bool,
}

impl Host {
    /// Every node of `network` (`setpoints_k` one per building, in node
    /// order).
    pub(crate) fn all(
        network: &ControlNetwork,
        topology: &Topology,
        sample_time_s: f64,
        ambient_k: &Profile,
        setpoints_k: &[Profile],
        tuning: DmpcTuning,
    ) -> Self {
        let buildings = network.building_nodes();
        let agents = (0..network.node_count())
            .map(|i| {
                let data = AgentData::of(network, topology, i);
                Agent::new(
                    i,
                    BuildingProblem::from_data(&data, topology, sample_time_s, tuning),
                )
            })
            .collect();
        Host {
            agents,
            forecasts: (0..network.node_count())
                .map(|i| Forecast {
                    ambient_k: ambient_k.clone(),
                    ground_k: network.ground_k.clone(),
                    setpoint_k: buildings
                        .iter()
                        .position(|&b| b == i)
                        .map(|j| setpoints_k[j].clone()),
                })
                .collect(),
            coordinator: tuning.coordination.build(topology, tuning.horizon_steps),
            tuning,
            threads: 1,
            started: false,
        }
    }

    /// One building's agent from its own data and forecasts (`dhn agent`).
    pub fn agent(
        data: &AgentData,
        sample_time_s: f64,
        ambient_k: Profile,
        setpoint_k: Profile,
        tuning: DmpcTuning,
    ) -> Result<Self, ControllerError> {
        tuning.validate()?;
        crate::error::positive("sample_time_s", sample_time_s)?;
        let topology = Topology::from_parents(&data.parents)?;
        if data.index >= topology.len() {
            return Err(ControllerError::size(
                "agent: building index",
                data.index,
                topology.len(),
            ));
        }
        let problem = BuildingProblem::from_data(data, &topology, sample_time_s, tuning);
        Ok(Host {
            agents: vec![Agent::new(data.index, problem)],
            forecasts: vec![Forecast {
                ambient_k,
                ground_k: None,
                setpoint_k: Some(setpoint_k),
            }],
            coordinator: tuning.coordination.build(&topology, tuning.horizon_steps),
            tuning,
            threads: 1,
            started: false,
        })
    }

    /// Lets the local work of a round run on up to `threads` threads.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// The hosted buildings' indices.
    pub fn buildings(&self) -> Vec<usize> {
        self.agents.iter().map(|a| a.index).collect()
    }

    pub(crate) fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// The hosted buildings' local data for a step's inputs (in their
    /// order).
    fn locals(&self, inputs: &[AgentInput]) -> Vec<LocalData> {
        inputs
            .iter()
            .zip(&self.forecasts)
            .zip(&self.agents)
            .map(|((input, f), agent)| {
                agent.problem.local_data(
                    input.time_s,
                    input.measured_k.clone(),
                    Known {
                        ambient_k: &f.ambient_k,
                        ground_k: f.ground_k.as_ref(),
                        setpoint_k: f.setpoint_k.as_ref(),
                        producer_applied: input.producer_applied,
                    },
                )
            })
            .collect()
    }

    /// One step's decision of the hosted buildings, one input each (in
    /// [`Host::buildings`] order), the others' over `carrier`. A step
    /// whose local solves failed anywhere falls back on every building's
    /// previous plan shifted; so does a step the carrier broke off, whose
    /// coordination state then goes back to where the step began.
    pub fn decide(
        &mut self,
        inputs: &[AgentInput],
        carrier: &dyn Carrier,
    ) -> Result<(HostOutcome, Vec<LocalData>), ControllerError> {
        if inputs.len() != self.agents.len() {
            return Err(ControllerError::size(
                "agent inputs",
                inputs.len(),
                self.agents.len(),
            ));
        }
        let locals = self.locals(inputs);
        for (agent, local) in self.agents.iter().zip(&locals) {
            agent.problem.check(local)?;
        }
        let fresh: Vec<usize> = inputs
            .iter()
            .flat_map(|i| i.fresh_edges.iter().copied())
            .collect();
        self.coordinator.forget_edges(&fresh);
        // The warm start, and what stands in if this step fails.
        if self.started {
            self.coordinator.shift();
        }
        let mut previous = Vec::with_capacity(self.agents.len());
        for ((agent, local), input) in self.agents.iter().zip(&locals).zip(inputs) {
            // A building told to start cold does (restarted, or every
            // building after a step that did not converge).
            previous.push(match (&input.cold_start, self.started) {
                (Some(start), _) => agent.problem.cold_start(local, start),
                (None, true) => agent.problem.shifted(&agent.plan),
                (None, false) => {
                    return Err(ControllerError::invalid(
                        "agent input: cold_start",
                        f64::NAN,
                        "the t = 0 guess of a building that starts cold",
                    ))
                }
            });
        }
        // A building that starts again (its agent restarted) takes the
        // others' common state; everywhere else the maximum of equal
        // values is that value, bit for bit. A host that starts cold
        // contributes nothing; at t = 0 every building does, and keeps its
        // own.
        let common = self.coordinator.common_state();
        if !common.is_empty() {
            let ops = vec![Reduce::Max(f64::NEG_INFINITY); common.len()];
            let parts = if self.started {
                self.agents
                    .iter()
                    .map(|a| (a.index, common.clone()))
                    .collect()
            } else {
                Vec::new()
            };
            let others = carrier.reduce(&ops, parts);
            if others.iter().all(|v| v.is_finite()) {
                self.coordinator.adopt_common_state(&others);
            }
        }
        let saved = self.coordinator.checkpoint();
        for (agent, plan) in self.agents.iter_mut().zip(&previous) {
            agent.plan = plan.clone();
        }
        let report = self.coordinator.coordinate(
            &mut self.agents,
            &locals,
            carrier,
            &self.tuning.sqp,
            None,
            self.threads,
        );
        let usable = carrier.reduce(
            &[Reduce::Min(1.0)],
            self.agents
                .iter()
                .map(|a| {
                    let ok = report.work.subproblems[a.index].is_usable();
                    (a.index, vec![f64::from(u8::from(ok))])
                })
                .collect(),
        );
        let broken = carrier.broken();
        let fell_back = broken || usable[0] < 1.0;
        if fell_back {
            for (agent, plan) in self.agents.iter_mut().zip(&previous) {
                agent.plan = plan.clone();
            }
        }
        if broken {
            self.coordinator = saved;
        }
        self.started = true;
        let answers = self
            .agents
            .iter()
            .zip(&locals)
            .map(|(a, l)| answer(a, l, &report.work, fell_back, broken))
            .collect();
        Ok((
            HostOutcome {
                answers,
                rounds: report.rounds,
                termination: report.termination,
            },
            locals,
        ))
    }

    /// One more coordination round on `locals` from the agents' plans
    /// and multipliers (benchmarks; every building hosted here).
    pub(crate) fn extra_round(
        &mut self,
        locals: &[LocalData],
        carrier: &dyn Carrier,
    ) -> super::CoordinationReport {
        self.coordinator.coordinate(
            &mut self.agents,
            locals,
            carrier,
            &self.tuning.sqp,
            Some(1),
            self.threads,
        )
    }
}

/// Building `a`'s answer from its plan.
fn answer(
    a: &Agent,
    local: &LocalData,
    work: &SubproblemWork,
    fell_back: bool,
    broken: bool,
) -> AgentAnswer {
    let (p, z) = (&a.problem, a.plan.as_slice());
    AgentAnswer {
        user_flow_kg_s: p.user_move(z),
        producer: p.role.first.then(|| p.producer_move(z)),
        plan_cost: p.base(local).1.cost(z),
        termination: work.subproblems[a.index].clone(),
        sqp_iterations: work.sqp_iterations[a.index],
        solves: work.solves_of[a.index],
        unconverged: work.unconverged_of[a.index],
        failed: work.failed_of[a.index],
        fell_back,
        broken,
        missing: false,
    }
}
