//! DMPC (SPEC §3.3): every building solves its own NMPC over its own
//! segments with local copies of the coupled quantities, and ADMM makes
//! the copies agree. The producer runs in setpoint mode: its supply
//! temperature and flow are the first building's T_in and ṁ_F plan.
//!
//! Privacy shows in the structure: an [`Agent`] holds one building's data
//! and is handed only its own [`LocalData`] and its neighbours'
//! [`Message`]s; [`Admm`] moves messages and multipliers along the edges.
//! [`Dmpc`] plays the part of the plant's measurement system and the
//! producer: it hands each building its own measurement and applies the
//! first moves.

pub mod carrier;
mod coordination;
mod host;
mod subproblem;
mod tuning;

pub use coordination::{
    Admm, AdmmReport, AdmmTermination, Aladin, AladinSettings, Coordination, CoordinationReport,
    CoordinationTermination, Coordinator, IterationRecord, SubproblemWork,
};
pub use host::{AgentAnswer, AgentData, AgentInput, Host, HostOutcome, ProducerLimits};
pub use subproblem::{
    Agent, AgentSolve, Class, ColdStart, Coupling, Draw, DrawReturn, LocalData, Message, Penalties,
    Role, Side,
};
pub use tuning::{
    AdmmSettings, Balancing, DmpcTuning, DmpcWeights, DualStep, RateLimits, Stopping,
};

pub(crate) use subproblem::M_U;
pub(crate) use subproblem::{BuildingProblem, Known, LocalModel};

use models::Topology;

use crate::network::{ControlNetwork, NodeKind};

use carrier::InProcess;

use crate::building::termination_code;
use crate::check_measurement;
use crate::error::{all_finite, check_problem_memory};
use crate::{Controller, ControllerError, Decision, DecisionHealth, Measurement, Profile};

/// What the buildings knew and planned at one decision: enough to rebuild
/// the centralized problem from the same state (the CMPC oracle).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Every building's local data.
    pub locals: Vec<LocalData>,
    /// Every building's plan z = [x_1..x_K, u_0..u_{K−1}].
    pub plans: Vec<Vec<f64>>,
}

/// Every node's data of a measurement, ambient and set-point profiles
/// over the horizon: what the plant's sensors and the forecast give each
/// node (shared by DMPC and CMPC). `setpoints_k` are the buildings', in
/// node order.
pub(crate) fn local_data(
    network: &ControlNetwork,
    problems: &[BuildingProblem],
    ambient_k: &Profile,
    setpoints_k: &[Profile],
    m: &Measurement,
    producer_applied: (f64, f64),
) -> Result<Vec<LocalData>, ControllerError> {
    let measured = split_measurement(network, m)?;
    let topology = network.topology()?;
    let buildings = network.building_nodes();
    Ok(measured
        .into_iter()
        .enumerate()
        .map(|(i, measured_k)| {
            problems[i].local_data(
                m.time_s,
                measured_k,
                Known {
                    ambient_k,
                    ground_k: network.ground_k.as_ref(),
                    setpoint_k: buildings
                        .iter()
                        .position(|&b| b == i)
                        .map(|j| &setpoints_k[j]),
                    producer_applied: (i == topology.root()).then_some(producer_applied),
                },
            )
        })
        .collect())
}

/// Every node's own measured temperatures, in its state order, from a
/// measurement in [`ControlNetwork::measured`] order.
pub(crate) fn split_measurement(
    network: &ControlNetwork,
    m: &Measurement,
) -> Result<Vec<Vec<f64>>, ControllerError> {
    let order = network.measured()?;
    check_measurement(m, order.len())?;
    let mut out = vec![Vec::new(); network.node_count()];
    for ((node, state), &t) in order.iter().zip(&m.temps_k) {
        if *state != crate::network::MeasuredState::Producer {
            out[*node].push(t);
        }
    }
    Ok(out)
}

/// Checks what DMPC and CMPC are built from: the tuning, the network, the
/// sampling time, one set-point profile per building and finite initial
/// producer set-points.
pub(crate) fn check_network_controller(
    network: &ControlNetwork,
    sample_time_s: f64,
    tuning: &DmpcTuning,
    setpoints_k: &[Profile],
    initial_producer: (f64, f64),
) -> Result<(), ControllerError> {
    tuning.validate()?;
    crate::check_controller_inputs(network, sample_time_s, setpoints_k)?;
    // Every agent keeps its own condensed problem (7 states and inputs at
    // most).
    check_problem_memory(&[(7, 7)], tuning.horizon_steps, network.node_count())?;
    all_finite(
        "initial_producer",
        &[initial_producer.0, initial_producer.1],
    )
}

/// Every user's flow in SPEC §3.3's t = 0 guess [kg/s].
pub(crate) const COLD_START_USER_FLOW_KG_S: f64 = 1.0;

/// The part of a following pump's capacity that a t = 0 guess shares
/// among the buildings (after its draws), so that the first node's inflow
/// starts inside its bound rather than on it. With SPEC §3.3's 1 kg/s per
/// user on a scarce network (1000 kg/s against the producer's 427 on the
/// street of 1000, 16 against 7.4 on DESTEST-16) that inflow was clamped to
/// its bound, its balance broken, and the street of 1000's first step took
/// 10 rounds and 32 s; with 90 % of the capacity shared, 5 rounds and 9.6
/// s. Half of it gave 5 rounds and 10.6 s there, but more rounds on the
/// DESTEST days (5.58 and 5.32 a step against 5.22 and 4.70) and a worst
/// discomfort of 18.8 K h on `street-100` (CMPC 15.95: out of its 5 %).
pub(crate) const COLD_START_CAPACITY_SHARE: f64 = 0.9;

/// The t = 0 guesses of every node (SPEC §3.3): every user
/// `user_flow_kg_s` (SPEC: [`COLD_START_USER_FLOW_KG_S`]; a node's inflow is that times the
/// buildings of its subtree, plus what its draws draw first), no bypass
/// flow, states held, neighbour temperatures from the measurements.
pub(crate) fn cold_starts(
    network: &ControlNetwork,
    topology: &Topology,
    locals: &[LocalData],
    producer_applied: (f64, f64),
    user_flow_kg_s: f64,
) -> Vec<ColdStart> {
    let own = |i: usize| match network.nodes[i].kind() {
        NodeKind::Building => user_flow_kg_s,
        _ => locals[i].draw.as_ref().map_or(0.0, |d| d.flow_kg_s[0]),
    };
    let size = |i: usize| topology.subtree(i).iter().map(|&j| own(j)).sum::<f64>();
    // T_F of a node, or T_HP for a source; T_R of a node.
    let supply_of = |i: usize| match network.nodes[i].kind() {
        NodeKind::Source => producer_applied.0,
        _ => locals[i].measured_k[0],
    };
    // Every kind's states end with T_R.
    let return_of = |i: usize| locals[i].measured_k[network.nodes[i].kind().states().len() - 1];
    (0..locals.len())
        .map(|i| ColdStart {
            inflow_kg_s: size(i),
            outflows_kg_s: topology.children(i).iter().map(|&c| size(c)).collect(),
            inlet_temp_k: topology.parent(i).map_or(producer_applied.0, supply_of),
            next_temps_k: topology.children(i).iter().map(|&c| return_of(c)).collect(),
        })
        .collect()
}

/// The producer set-points (from the root's plan) and the buildings' valve
/// requests (in node order) of the plans' first moves, clamped to their
/// bounds.
pub(crate) fn first_moves(problems: &[&BuildingProblem], plans: &[&[f64]]) -> (f64, f64, Vec<f64>) {
    let root = problems.iter().position(|p| p.role.first).unwrap_or(0);
    let (t_hp, m_hp) = problems[root].producer_move(plans[root]);
    let flows = problems
        .iter()
        .zip(plans)
        .filter(|(p, _)| p.role.kind == NodeKind::Building)
        .map(|(p, z)| p.user_move(z))
        .collect();
    (t_hp, m_hp, flows)
}

/// The columns a run with agents in other processes adds to the
/// coordination's log: the neighbour messages and their floats' bytes per
/// edge in each round, as the agents counted them.
pub const TRAFFIC_COLUMNS: [&str; 2] = ["messages_per_edge", "message_bytes_per_edge"];

/// Where the buildings' agents run (SPEC §8).
#[derive(Debug)]
enum Agents {
    /// In this process, on threads: every building on one [`Host`].
    InProcess(Box<Host>),
    /// Each in its own process, reached through the master's link.
    Processes(Box<dyn RemoteAgents>),
}

/// The master's link to agents that run in other processes (`dhn run
/// --agents processes`): it hands each its input and collects the answers,
/// standing in for a building that does not answer.
pub trait RemoteAgents: std::fmt::Debug + Send {
    /// The buildings whose agent starts afresh at the next step (a
    /// restarted process): they get a cold start, their neighbours forget
    /// the edges' multipliers.
    fn fresh(&mut self) -> Vec<usize>;

    /// One step: every building's input (in building order) out, every
    /// building's answer in, and the rounds (as every agent ran them).
    fn decide(&mut self, inputs: Vec<AgentInput>) -> Result<HostOutcome, ControllerError>;

    /// The time the last step waited on the broker \[s\].
    fn last_wait_s(&self) -> f64;

    /// Agent processes started again so far.
    fn restarts(&self) -> usize;

    /// Messages dropped unread so far, by the agents and the master
    /// (another run's, an earlier step's, a replay, misaddressed,
    /// malformed or oversized: SPEC §8).
    fn dropped_messages(&self) -> usize;

    /// The neighbour messages of the last step per round and their bytes,
    /// over all edges.
    fn traffic(&self) -> Vec<(usize, u64)>;
}

/// The distributed controller.
#[derive(Debug)]
pub struct Dmpc {
    network: ControlNetwork,
    topology: Topology,
    sample_time_s: f64,
    ambient_k: Profile,
    setpoints_k: Vec<Profile>,
    tuning: DmpcTuning,
    agents: Agents,
    /// The method's names and diagnostics (the agents hold its state).
    coordinator: Box<dyn Coordinator>,
    threads: usize,
    producer_applied: (f64, f64),
    started: bool,
    /// The next step starts every building cold
    /// ([`Coordination::restarts_after_failure`]).
    restart: bool,
    last_report: Option<CoordinationReport>,
    last_snapshot: Option<Snapshot>,
}

impl Dmpc {
    /// A DMPC for `network` sampled every `sample_time_s` \[s\], knowing the
    /// ambient temperature and every building's set-point exactly \[K\];
    /// `initial_producer` = (T_HP \[K\], ṁ_HP [kg/s]) the producer was set to
    /// before t = 0 (the rate limits' first reference).
    pub fn new(
        network: impl Into<ControlNetwork>,
        sample_time_s: f64,
        ambient_k: Profile,
        setpoints_k: Vec<Profile>,
        tuning: DmpcTuning,
        initial_producer: (f64, f64),
    ) -> Result<Self, ControllerError> {
        let network = network.into();
        check_network_controller(
            &network,
            sample_time_s,
            &tuning,
            &setpoints_k,
            initial_producer,
        )?;
        let topology = network.topology()?;
        let host = Host::all(
            &network,
            &topology,
            sample_time_s,
            &ambient_k,
            &setpoints_k,
            tuning,
        );
        Ok(Dmpc {
            coordinator: tuning.coordination.build(&topology, tuning.horizon_steps),
            agents: Agents::InProcess(Box::new(host)),
            topology,
            threads: 1,
            network,
            sample_time_s,
            ambient_k,
            setpoints_k,
            tuning,
            producer_applied: initial_producer,
            started: false,
            restart: false,
            last_report: None,
            last_snapshot: None,
        })
    }

    /// The same controller with its agents in other processes, reached
    /// through `remote` (before the first decision).
    pub fn with_remote_agents(mut self, remote: Box<dyn RemoteAgents>) -> Self {
        self.agents = Agents::Processes(remote);
        self
    }

    /// The time the last decision waited on the agents' broker \[s\] (0
    /// for agents in this process).
    pub fn last_broker_wait_s(&self) -> f64 {
        match &self.agents {
            Agents::InProcess(_) => 0.0,
            Agents::Processes(remote) => remote.last_wait_s(),
        }
    }

    /// Agent processes started again so far.
    pub fn agent_restarts(&self) -> usize {
        match &self.agents {
            Agents::InProcess(_) => 0,
            Agents::Processes(remote) => remote.restarts(),
        }
    }

    /// Messages the agents in other processes and the master dropped
    /// unread so far (none on threads).
    pub fn dropped_messages(&self) -> usize {
        match &self.agents {
            Agents::InProcess(_) => 0,
            Agents::Processes(remote) => remote.dropped_messages(),
        }
    }

    /// Whether the agents run in other processes.
    pub fn has_remote_agents(&self) -> bool {
        matches!(self.agents, Agents::Processes(_))
    }

    /// The network it predicts.
    pub fn network(&self) -> &ControlNetwork {
        &self.network
    }

    /// What building `index`'s agent is given of the network (SPEC §8).
    pub fn agent_data(&self, index: usize) -> AgentData {
        AgentData::of(&self.network, &self.topology, index)
    }

    /// The ambient temperature's profile \[K\].
    pub fn ambient_k(&self) -> &Profile {
        &self.ambient_k
    }

    /// Building `index`'s set-point profile \[K\].
    pub fn setpoint_k(&self, index: usize) -> &Profile {
        &self.setpoints_k[index]
    }

    /// The sampling time \[s\].
    pub fn sample_time_s(&self) -> f64 {
        self.sample_time_s
    }

    /// The coordination report of the last decision (its per-round log is
    /// what `coordination.csv`, and for ADMM `admm.csv`, hold).
    pub fn last_report(&self) -> Option<&CoordinationReport> {
        self.last_report.as_ref()
    }

    /// Lets the agents' local solves of a round, and the branches of
    /// ALADIN's coupled step, run on up to `threads` threads (the results
    /// do not depend on it).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
        if let Agents::InProcess(host) = &mut self.agents {
            host.set_threads(self.threads);
        }
    }

    /// The local data and plans of the last decision (for the CMPC oracle;
    /// agents in this process only).
    pub fn last_snapshot(&self) -> Option<&Snapshot> {
        self.last_snapshot.as_ref()
    }

    /// The tuning.
    pub fn tuning(&self) -> &DmpcTuning {
        &self.tuning
    }

    /// One more coordination round on the last decision's problem, from its
    /// plans and multipliers, which it updates (for benchmarks and studies;
    /// the decision already made is unchanged; agents in this process
    /// only).
    pub fn extra_round(&mut self) -> Result<CoordinationReport, ControllerError> {
        let snapshot = self
            .last_snapshot
            .as_ref()
            .ok_or(ControllerError::NoDecision)?;
        let Agents::InProcess(host) = &mut self.agents else {
            return Err(ControllerError::NoDecision);
        };
        Ok(host.extra_round(&snapshot.locals, &InProcess::new()))
    }

    /// The producer flow a t = 0 guess shares among the `buildings`
    /// [kg/s]: the flow applied before t = 0, or where the pump follows the
    /// network (`demand` mode, which applies none before t = 0) SPEC §3.3's
    /// 1 kg/s per building where the producer supplies it, otherwise
    /// [`COLD_START_CAPACITY_SHARE`] of its capacity less what the draws
    /// take at the first step.
    fn flow_to_share_kg_s(&self, locals: &[LocalData], buildings: usize) -> f64 {
        if !self.network.pump_follows() {
            return self.producer_applied.1;
        }
        let drawn: f64 = locals
            .iter()
            .filter_map(|l| l.draw.as_ref().map(|d| d.flow_kg_s[0]))
            .sum();
        let available = COLD_START_CAPACITY_SHARE * self.network.producer.max_flow_kg_s - drawn;
        available.min(COLD_START_USER_FLOW_KG_S * buildings as f64)
    }

    /// Every building's input for the measurement `m`: its own
    /// temperatures, the producer's applied set-points for the root, and
    /// for a building in `cold` its t = 0 guess; `fresh` buildings' edges
    /// are forgotten by their neighbours.
    fn inputs(
        &self,
        m: &Measurement,
        cold: &[usize],
        fresh: &[usize],
    ) -> Result<Vec<AgentInput>, ControllerError> {
        let measured = split_measurement(&self.network, m)?;
        let root = self.topology.root();
        let starts = if cold.is_empty() {
            Vec::new()
        } else {
            // What the agents will know (the cold start reads the draws'
            // forecasts too).
            let problems: Vec<BuildingProblem> = (0..self.network.node_count())
                .map(|i| {
                    BuildingProblem::new(
                        &self.network,
                        &self.topology,
                        i,
                        self.sample_time_s,
                        self.tuning,
                    )
                })
                .collect();
            let locals = local_data(
                &self.network,
                &problems,
                &self.ambient_k,
                &self.setpoints_k,
                m,
                self.producer_applied,
            )?;
            let buildings = self.network.building_nodes();
            let max_user = buildings
                .iter()
                .map(|&b| self.network.nodes[b].max_user_flow_kg_s(&self.network.water))
                .fold(f64::INFINITY, f64::min);
            let user_flow = self.coordinator.cold_start_user_flow_kg_s(
                self.flow_to_share_kg_s(&locals, buildings.len()),
                buildings.len(),
                max_user,
            );
            cold_starts(
                &self.network,
                &self.topology,
                &locals,
                self.producer_applied,
                user_flow,
            )
        };
        let t = &self.topology;
        Ok(measured
            .into_iter()
            .enumerate()
            .map(|(i, measured_k)| AgentInput {
                time_s: m.time_s,
                measured_k,
                producer_applied: (i == root).then_some(self.producer_applied),
                cold_start: cold.contains(&i).then(|| starts[i].clone()),
                fresh_edges: fresh
                    .iter()
                    .filter(|&&f| f != i)
                    .filter_map(|&f| {
                        if t.parent(f) == Some(i) {
                            t.edge_of(f)
                        } else if t.parent(i) == Some(f) {
                            t.edge_of(i)
                        } else {
                            None
                        }
                    })
                    .collect(),
            })
            .collect())
    }
}

impl Controller for Dmpc {
    fn name(&self) -> &str {
        "dmpc"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        let mut names = self.coordinator.diagnostic_names();
        names.extend(["fallback", "plan_cost"].map(str::to_owned));
        for node in &self.network.nodes {
            names.push(format!("{}.status", node.name));
            names.push(format!("{}.sqp_iterations", node.name));
        }
        names
    }

    fn decide(&mut self, m: &Measurement) -> Result<Decision, ControllerError> {
        let n = self.topology.len();
        let mut fresh = match &mut self.agents {
            Agents::Processes(remote) if self.started => remote.fresh(),
            _ => Vec::new(),
        };
        // After a step that did not converge every building starts cold,
        // as if restarted: its t = 0 guess, its edges' multipliers
        // forgotten.
        if self.started && self.restart {
            fresh = (0..n).collect();
        }
        let cold: Vec<usize> = if self.started {
            fresh.clone()
        } else {
            (0..n).collect()
        };
        let inputs = self.inputs(m, &cold, &fresh)?;
        let (outcome, locals) = match &mut self.agents {
            Agents::InProcess(host) => {
                let (outcome, locals) = host.decide(&inputs, &InProcess::new())?;
                (outcome, Some(locals))
            }
            Agents::Processes(remote) => (remote.decide(inputs)?, None),
        };
        self.started = true;
        let answers = &outcome.answers;
        if answers.len() != n {
            return Err(ControllerError::size("agent answers", answers.len(), n));
        }
        let root = self.topology.root();
        let (t_hp, m_hp) = answers[root].producer.unwrap_or(self.producer_applied);
        self.producer_applied = (t_hp, m_hp);
        let flows = self
            .network
            .building_nodes()
            .into_iter()
            .map(|b| answers[b].user_flow_kg_s)
            .collect();
        let plan_cost: f64 = answers.iter().map(|a| a.plan_cost).sum();
        let failed = answers.iter().any(|a| a.fell_back);
        let mut work = SubproblemWork::new(n);
        for (i, a) in answers.iter().enumerate() {
            work.subproblems[i] = a.termination.clone();
            work.sqp_iterations[i] = a.sqp_iterations;
            work.solves_of[i] = a.solves;
            work.unconverged_of[i] = a.unconverged;
            work.failed_of[i] = a.failed;
            work.solves += a.solves;
            work.unconverged += a.unconverged;
            work.failed += a.failed;
        }
        let mut columns = self.tuning.coordination.columns();
        let mut rounds = outcome.rounds;
        if let Agents::Processes(remote) = &self.agents {
            // What each edge carried per round, as the agents counted it.
            let traffic = remote.traffic();
            let edges = self.topology.edges().len().max(1) as f64;
            columns.extend(TRAFFIC_COLUMNS);
            for (r, row) in rounds.iter_mut().enumerate() {
                let (messages, bytes) = traffic.get(r).copied().unwrap_or((0, 0));
                row.extend([messages as f64 / edges, bytes as f64 / edges]);
            }
        }
        let report = CoordinationReport {
            method: self.coordinator.method(),
            columns,
            rounds,
            termination: outcome.termination,
            work,
        };
        self.restart = self.tuning.coordination.restarts_after_failure()
            && report.termination != CoordinationTermination::Converged;
        let mut diagnostics = self.coordinator.diagnostics(&report);
        diagnostics.extend([if failed { 1.0 } else { 0.0 }, plan_cost]);
        for (t, it) in report
            .work
            .subproblems
            .iter()
            .zip(&report.work.sqp_iterations)
        {
            diagnostics.push(termination_code(t));
            diagnostics.push(*it as f64);
        }
        let health = DecisionHealth {
            solves: report.work.solves,
            unconverged: report.work.unconverged,
            failed: report.work.failed,
            fallbacks: answers.iter().filter(|a| a.fell_back).count(),
            coordination_unconverged: report.termination == CoordinationTermination::RoundLimit,
            coordination_failed: matches!(report.termination, CoordinationTermination::Failed(_)),
            missing_agents: answers.iter().filter(|a| a.missing).count(),
        };
        self.last_snapshot = match (&self.agents, locals) {
            (Agents::InProcess(host), Some(locals)) => Some(Snapshot {
                plans: host.agents().iter().map(|a| a.plan.clone()).collect(),
                locals,
            }),
            _ => None,
        };
        self.last_report = Some(report);
        Ok(Decision {
            supply_temp_set_k: t_hp,
            producer_flow_set_kg_s: m_hp,
            flow_requests_kg_s: flows,
            diagnostics,
            health,
        })
    }
}
