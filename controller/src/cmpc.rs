//! CMPC (SPEC §3.4): one NLP over the whole network, the sum of the
//! buildings' DMPC costs without ADMM terms, solved by the same SQP.
//!
//! The network model is the buildings' DMPC models stacked: states
//! x = [x_A, x_B, …], inputs u = [u_A, u_B, …], each block advanced by its
//! own building's model, so no heat balance is written again. The coupling
//! copies of SPEC §3.3's table become linear equalities, for every edge
//! and k = 0..K−1:
//!
//! ```text
//! ṁ_O,u(k) = ṁ_F,d(k),  T_F,u(k+1) = T_in,d(k),  ṁ_next,u(k) = ṁ_R,d(k),  T_next,u(k) = T_R,d(k+1)
//! ```
//!
//! Bounds, mass balances and the producer's rate limits are the
//! buildings' own. Besides the controller, [`CentralizedProblem`] is the
//! oracle that tests ADMM: the centralized cost of a DMPC plan and a CMPC
//! solve started from it.

use models::Topology;
use serde::{Deserialize, Serialize};

use crate::building::termination_code;
use crate::dmpc::{
    check_network_controller, cold_starts, first_moves, local_data, BuildingProblem, DmpcTuning,
    LocalData, LocalModel, Side, Snapshot, COLD_START_USER_FLOW_KG_S, M_U,
};
use crate::error::{check_problem_memory, positive};
use crate::network::ControlNetwork;
use crate::nmpc::{
    Block, Dynamics, Horizon, LinearRow, Sqp, SqpResult, SqpSettings, Stream, Termination,
};
use crate::{Controller, ControllerError, Decision, DecisionHealth, Measurement, Profile};

/// The second starts of a CMPC solve that stops short (`second_start`),
/// as every user's flow: the t = 0 guess, then every valve closed. The
/// NLP is multimodal both ways. Valves closed on cold service pipes give
/// no gradient toward opening them (the first start's trap), and a plan
/// with flowing water gives none toward closing them. On the DESTEST
/// houses at 17:00, when the set-point is about to fall, the shifted plan
/// stopped (line search) at a cost of 6.07e7, and the plan of closed
/// valves alone, rolled out, costs 3.70e7; at 18:00 the figures are
/// 1.44e8 and 9.59e7.
const SECOND_STARTS_KG_S: [f64; 2] = [COLD_START_USER_FLOW_KG_S, 0.0];

/// The buildings' models side by side.
#[derive(Debug, Clone)]
struct NetworkModel {
    models: Vec<LocalModel>,
    x_offsets: Vec<usize>,
    u_offsets: Vec<usize>,
    states: usize,
    inputs: usize,
}

impl Dynamics for NetworkModel {
    fn state_count(&self) -> usize {
        self.states
    }

    fn input_count(&self) -> usize {
        self.inputs
    }

    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        for (i, m) in self.models.iter().enumerate() {
            let (xo, uo) = (self.x_offsets[i], self.u_offsets[i]);
            let (nx, nu) = (m.state_count(), m.input_count());
            m.rate(k, &x[xo..xo + nx], &u[uo..uo + nu], &mut dx[xo..xo + nx]);
        }
    }

    /// One block per building: its states and its inputs (its own copies
    /// of the coupled quantities).
    fn blocks(&self) -> Vec<Block> {
        self.models
            .iter()
            .enumerate()
            .map(|(i, m)| Block {
                states: self.x_offsets[i]..self.x_offsets[i] + m.state_count(),
                inputs: self.u_offsets[i]..self.u_offsets[i] + m.input_count(),
            })
            .collect()
    }

    fn block_rate(&self, k: usize, block: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.models[block].rate(k, x, u, dx);
    }

    fn block_streams(&self, block: usize) -> Vec<Stream> {
        self.models[block].block_streams(0)
    }
}

/// The centralized NLP of a network.
#[derive(Debug, Clone)]
pub struct CentralizedProblem {
    /// The network (its node kinds give the second starts).
    network: ControlNetwork,
    problems: Vec<BuildingProblem>,
    /// The edges the couplings join.
    topology: Topology,
    x_offsets: Vec<usize>,
    u_offsets: Vec<usize>,
    steps: usize,
    sample_time_s: f64,
}

/// The outcome of a CMPC solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CmpcSolution {
    /// The SQP's result on the stacked variables.
    pub sqp: SqpResult,
    /// The plan split into the buildings' plans.
    pub plans: Vec<Vec<f64>>,
    /// Every building's planned user flow ṁ_U over the horizon [kg/s].
    pub user_flows_kg_s: Vec<Vec<f64>>,
}

/// A DMPC plan against CMPC started from it.
#[derive(Debug, Clone, PartialEq)]
pub struct OracleGap {
    /// Centralized cost of the DMPC plan.
    pub dmpc_cost: f64,
    /// Cost of the CMPC plan.
    pub cmpc_cost: f64,
    /// (dmpc − cmpc) / dmpc: how much cheaper CMPC found (≤ 0: nothing).
    pub relative_gap: f64,
    /// The CMPC solve's status.
    pub termination: Termination,
    /// Largest violation of the linear equalities (couplings, mass
    /// balances) in the DMPC plan.
    pub coupling_violation: f64,
    /// The same in the CMPC plan.
    pub cmpc_coupling_violation: f64,
}

/// Largest violation of `h`'s linear equalities at `z`.
fn equality_violation(h: &Horizon, z: &[f64]) -> f64 {
    h.equalities
        .iter()
        .map(|row| (row.terms.iter().map(|(j, a)| a * z[*j]).sum::<f64>() - row.rhs).abs())
        .fold(0.0, f64::max)
}

impl CentralizedProblem {
    /// The centralized problem of `network` with `tuning` (its ADMM part
    /// unused).
    pub fn new(
        network: &ControlNetwork,
        sample_time_s: f64,
        tuning: DmpcTuning,
    ) -> Result<Self, ControllerError> {
        tuning.validate()?;
        network.validate()?;
        positive("sample_time_s", sample_time_s)?;
        let topology = network.topology()?;
        let problems: Vec<BuildingProblem> = (0..network.node_count())
            .map(|i| BuildingProblem::new(network, &topology, i, sample_time_s, tuning))
            .collect();
        let blocks: Vec<(usize, usize)> = problems
            .iter()
            .map(|p| (p.role.state_count(), p.role.input_count()))
            .collect();
        check_problem_memory(&blocks, tuning.horizon_steps, 1)?;
        let offsets = |f: fn(&BuildingProblem) -> usize| {
            let mut acc = 0;
            problems
                .iter()
                .map(|p| {
                    let at = acc;
                    acc += f(p);
                    at
                })
                .collect::<Vec<_>>()
        };
        Ok(CentralizedProblem {
            network: network.clone(),
            x_offsets: offsets(|p| p.role.state_count()),
            u_offsets: offsets(|p| p.role.input_count()),
            problems,
            topology,
            steps: tuning.horizon_steps,
            sample_time_s,
        })
    }

    /// SPEC §3.3's t = 0 guess with `user_flow_kg_s` per user, from the
    /// producer set-points `locals` carry (the root's).
    fn cold_start(
        &self,
        locals: &[LocalData],
        user_flow_kg_s: f64,
    ) -> Result<Vec<Vec<f64>>, ControllerError> {
        let Some(producer_applied) = locals
            .get(self.topology.root())
            .and_then(|l| l.producer_applied)
        else {
            return Err(ControllerError::invalid(
                "local data: producer_applied",
                f64::NAN,
                "the producer set-points applied before, in the root's data",
            ));
        };
        let starts = cold_starts(
            &self.network,
            &self.topology,
            locals,
            producer_applied,
            user_flow_kg_s,
        );
        Ok(self
            .problems
            .iter()
            .zip(locals)
            .zip(&starts)
            .map(|((p, l), s)| p.cold_start(l, s))
            .collect())
    }

    /// The NLP is multimodal (SPEC §3.4): a solve that stopped short may
    /// sit in a trap, so it is tried again from the starts of
    /// `SECOND_STARTS_KG_S`, and `solved` becomes the cheapest usable
    /// plan.
    fn second_starts(
        &self,
        solved: &mut CmpcSolution,
        locals: &[LocalData],
        settings: &SqpSettings,
    ) -> Result<(), ControllerError> {
        if solved.sqp.termination == Termination::Converged {
            return Ok(());
        }
        for user_flow_kg_s in SECOND_STARTS_KG_S {
            let start = self.cold_start(locals, user_flow_kg_s)?;
            let other = self.solve(&mut Sqp::new(), locals, &start, settings)?;
            if other.sqp.is_usable()
                && (!solved.sqp.is_usable() || other.sqp.cost < solved.sqp.cost)
            {
                *solved = other;
            }
        }
        Ok(())
    }

    /// A solve from `start`, then from the second starts if it stopped
    /// short.
    pub fn solve_from_starts(
        &self,
        locals: &[LocalData],
        start: &[Vec<f64>],
        settings: &SqpSettings,
    ) -> Result<CmpcSolution, ControllerError> {
        let mut solved = self.solve(&mut Sqp::new(), locals, start, settings)?;
        self.second_starts(&mut solved, locals, settings)?;
        Ok(solved)
    }

    fn sizes(&self) -> (usize, usize) {
        let last = self.problems.len() - 1;
        let r = self.problems[last].role;
        (
            self.x_offsets[last] + r.state_count(),
            self.u_offsets[last] + r.input_count(),
        )
    }

    /// Global index of building `i`'s local variable `local`.
    fn global(&self, h: &Horizon, i: usize, local: usize) -> usize {
        let r = self.problems[i].role;
        let (nx, nu) = (r.state_count(), r.input_count());
        if local < self.steps * nx {
            h.state(local / nx + 1, self.x_offsets[i] + local % nx)
        } else {
            let j = local - self.steps * nx;
            h.input(j / nu, self.u_offsets[i] + j % nu)
        }
    }

    fn check(&self, locals: &[LocalData]) -> Result<(), ControllerError> {
        if locals.len() != self.problems.len() {
            return Err(ControllerError::size(
                "local data",
                locals.len(),
                self.problems.len(),
            ));
        }
        self.problems
            .iter()
            .zip(locals)
            .try_for_each(|(p, l)| p.check(l))
    }

    fn build(&self, locals: &[LocalData]) -> (NetworkModel, Horizon) {
        let (nx, nu) = self.sizes();
        let x0: Vec<f64> = locals.iter().flat_map(|l| l.measured_k.clone()).collect();
        let mut h = Horizon::new(self.steps, self.sample_time_s, nx, nu, x0);
        let mut models = Vec::with_capacity(self.problems.len());
        for (i, (p, l)) in self.problems.iter().zip(locals).enumerate() {
            let (model, local) = p.base(l);
            h.discretization = local.discretization;
            for v in 0..local.variable_count() {
                let g = self.global(&h, i, v);
                h.weights[g] = local.weights[v];
                h.references[g] = local.references[v];
                h.linear[g] = local.linear[v];
                h.lower[g] = local.lower[v];
                h.upper[g] = local.upper[v];
            }
            let remap = |row: &LinearRow| LinearRow {
                terms: row
                    .terms
                    .iter()
                    .map(|(v, a)| (self.global(&h, i, *v), *a))
                    .collect(),
                rhs: row.rhs,
            };
            let equalities: Vec<LinearRow> = local.equalities.iter().map(remap).collect();
            let inequalities: Vec<LinearRow> = local.inequalities.iter().map(remap).collect();
            h.equalities.extend(equalities);
            h.inequalities.extend(inequalities);
            models.push(model);
        }
        for &(p, c) in self.topology.edges() {
            let slot = self.topology.slot(c).unwrap_or(0);
            let ups = self.problems[p].coupling_indices(Side::Downstream(slot));
            let downs = self.problems[c].coupling_indices(Side::Upstream);
            for (up, down) in ups.iter().zip(&downs) {
                for (a, b) in up.iter().zip(down) {
                    let row = LinearRow {
                        terms: vec![
                            (self.global(&h, p, *a), 1.0),
                            (self.global(&h, c, *b), -1.0),
                        ],
                        rhs: 0.0,
                    };
                    h.equalities.push(row);
                }
            }
        }
        let model = NetworkModel {
            models,
            x_offsets: self.x_offsets.clone(),
            u_offsets: self.u_offsets.clone(),
            states: nx,
            inputs: nu,
        };
        (model, h)
    }

    /// The buildings' plans as one stacked z.
    pub fn stack(&self, plans: &[Vec<f64>]) -> Vec<f64> {
        let (nx, nu) = self.sizes();
        let h = Horizon::new(self.steps, self.sample_time_s, nx, nu, vec![0.0; nx]);
        let mut z = vec![0.0; h.variable_count()];
        for (i, plan) in plans.iter().enumerate() {
            for (v, value) in plan.iter().enumerate() {
                z[self.global(&h, i, v)] = *value;
            }
        }
        z
    }

    /// A stacked z split into the buildings' plans.
    pub fn split(&self, z: &[f64]) -> Vec<Vec<f64>> {
        let (nx, nu) = self.sizes();
        let h = Horizon::new(self.steps, self.sample_time_s, nx, nu, vec![0.0; nx]);
        self.problems
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let r = p.role;
                let n = self.steps * (r.state_count() + r.input_count());
                (0..n).map(|v| z[self.global(&h, i, v)]).collect()
            })
            .collect()
    }

    /// The centralized cost (the sum of the buildings' costs, no ADMM
    /// terms) of the buildings' plans, and the largest violation of the
    /// coupling equalities.
    pub fn cost(&self, snapshot: &Snapshot) -> Result<(f64, f64), ControllerError> {
        self.check(&snapshot.locals)?;
        let (_, h) = self.build(&snapshot.locals);
        let z = self.stack(&snapshot.plans);
        Ok((h.cost(&z), equality_violation(&h, &z)))
    }

    /// Solves the centralized NLP for `locals` from the plans `start`.
    pub fn solve(
        &self,
        sqp: &mut Sqp,
        locals: &[LocalData],
        start: &[Vec<f64>],
        settings: &SqpSettings,
    ) -> Result<CmpcSolution, ControllerError> {
        self.check(locals)?;
        let (model, h) = self.build(locals);
        let result = sqp.solve(&h, &model, &self.stack(start), settings);
        let plans = self.split(&result.z);
        let user_flows_kg_s = self
            .problems
            .iter()
            .zip(&plans)
            .map(|(p, z)| (0..self.steps).map(|k| p.input_of(z, k, M_U)).collect())
            .collect();
        Ok(CmpcSolution {
            plans,
            user_flows_kg_s,
            sqp: result,
        })
    }

    /// The oracle of SPEC §3.4: the centralized cost of a DMPC plan against
    /// a CMPC solve started from it, and from the second starts if that
    /// stops short ([`CentralizedProblem::solve_from_starts`]): the
    /// cheapest plan CMPC finds, whatever CMPC's own `second_start`.
    pub fn oracle(
        &self,
        snapshot: &Snapshot,
        settings: &SqpSettings,
    ) -> Result<OracleGap, ControllerError> {
        let (dmpc_cost, coupling_violation) = self.cost(snapshot)?;
        let solved = self.solve_from_starts(&snapshot.locals, &snapshot.plans, settings)?;
        let cmpc_cost = solved.sqp.cost;
        let (_, h) = self.build(&snapshot.locals);
        let cmpc_coupling_violation = equality_violation(&h, &solved.sqp.z);
        Ok(OracleGap {
            dmpc_cost,
            cmpc_cost,
            relative_gap: (dmpc_cost - cmpc_cost) / dmpc_cost.abs().max(f64::MIN_POSITIVE),
            termination: solved.sqp.termination,
            coupling_violation,
            cmpc_coupling_violation,
        })
    }
}

/// One centralized problem, self-contained (what `dhn run
/// --dump-instances` writes for CMPC and `dhn solve` replays): the network,
/// what every building knew, the start and the tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmpcInstance {
    /// The network (a paper network as its file has it is read too: the
    /// instances written before graphs).
    #[serde(deserialize_with = "paper_or_control")]
    pub network: ControlNetwork,
    /// Sampling time T_s \[s\].
    pub sample_time_s: f64,
    /// The tuning (its ADMM part unused).
    pub tuning: DmpcTuning,
    /// Every building's local data.
    pub locals: Vec<LocalData>,
    /// The start: every building's plan z = [x_1..x_K, u_0..u_{K−1}].
    pub start: Vec<Vec<f64>>,
}

/// A network as a [`ControlNetwork`] or in the paper's form (a file's
/// `buildings`).
fn paper_or_control<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ControlNetwork, D::Error> {
    use serde::de::Error as _;
    let value = serde_json::Value::deserialize(d)?;
    if value.get("buildings").is_some() {
        models::Network::deserialize(value)
            .map(ControlNetwork::from)
            .map_err(D::Error::custom)
    } else {
        ControlNetwork::deserialize(value).map_err(D::Error::custom)
    }
}

impl CmpcInstance {
    /// Solves the instance with a fresh or a kept SQP solver, with the
    /// instance's SQP settings.
    pub fn solve(&self, sqp: &mut Sqp) -> Result<CmpcSolution, ControllerError> {
        self.solve_with(sqp, &self.tuning.sqp)
    }

    /// Solves the instance with other SQP settings (a layout, a cap).
    pub fn solve_with(
        &self,
        sqp: &mut Sqp,
        settings: &SqpSettings,
    ) -> Result<CmpcSolution, ControllerError> {
        let problem = CentralizedProblem::new(&self.network, self.sample_time_s, self.tuning)?;
        problem.solve(sqp, &self.locals, &self.start, settings)
    }
}

#[cfg(test)]
impl CmpcInstance {
    /// The instance's network model, horizon and stacked start (for the
    /// solvers' tests).
    pub(crate) fn nlp(&self) -> (impl Dynamics, Horizon, Vec<f64>) {
        let problem = CentralizedProblem::new(&self.network, self.sample_time_s, self.tuning)
            .expect("a valid instance");
        let (model, h) = problem.build(&self.locals);
        let z = problem.stack(&self.start);
        (model, h, z)
    }
}

/// The centralized controller.
#[derive(Debug)]
pub struct Cmpc {
    /// The centralized problem, with the network.
    problem: CentralizedProblem,
    sample_time_s: f64,
    ambient_k: Profile,
    setpoints_k: Vec<Profile>,
    tuning: DmpcTuning,
    sqp: Sqp,
    plans: Option<Vec<Vec<f64>>>,
    producer_applied: (f64, f64),
    last_instance: Option<CmpcInstance>,
}

impl Cmpc {
    /// A CMPC for `network` sampled every `sample_time_s` \[s\], with the
    /// same arguments as [`crate::Dmpc::new`] (the ADMM settings unused).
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
        let problem = CentralizedProblem::new(&network, sample_time_s, tuning)?;
        Ok(Cmpc {
            problem,
            sample_time_s,
            ambient_k,
            setpoints_k,
            tuning,
            sqp: Sqp::new(),
            plans: None,
            producer_applied: initial_producer,
            last_instance: None,
        })
    }
}

impl Controller for Cmpc {
    fn name(&self) -> &str {
        "cmpc"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        ["status", "iterations", "fallback", "plan_cost"]
            .map(str::to_owned)
            .to_vec()
    }

    fn last_problems(&self) -> Vec<(String, String)> {
        self.last_instance
            .iter()
            .map(|inst| {
                let json = serde_json::to_string(inst).unwrap_or_default();
                ("cmpc".to_owned(), json)
            })
            .collect()
    }

    fn decide(&mut self, m: &Measurement) -> Result<Decision, ControllerError> {
        let locals = local_data(
            &self.problem.network,
            &self.problem.problems,
            &self.ambient_k,
            &self.setpoints_k,
            m,
            self.producer_applied,
        )?;
        let problems = &self.problem.problems;
        let previous: Vec<Vec<f64>> = match &self.plans {
            Some(plans) => problems
                .iter()
                .zip(plans)
                .map(|(p, z)| p.shifted(z))
                .collect(),
            None => self
                .problem
                .cold_start(&locals, COLD_START_USER_FLOW_KG_S)?,
        };
        let mut solved = self
            .problem
            .solve(&mut self.sqp, &locals, &previous, &self.tuning.sqp)?;
        // From the shifted plan only: at t = 0 the start is the first of
        // the second starts.
        if self.tuning.second_start && self.plans.is_some() {
            self.problem
                .second_starts(&mut solved, &locals, &self.tuning.sqp)?;
        }
        self.last_instance = Some(CmpcInstance {
            network: self.problem.network.clone(),
            sample_time_s: self.sample_time_s,
            tuning: self.tuning,
            locals,
            start: previous.clone(),
        });
        let failed = !solved.sqp.is_usable();
        let plans = if failed { previous } else { solved.plans };
        let refs: Vec<&BuildingProblem> = problems.iter().collect();
        let slices: Vec<&[f64]> = plans.iter().map(Vec::as_slice).collect();
        let (t_hp, m_hp, flows) = first_moves(&refs, &slices);
        self.producer_applied = (t_hp, m_hp);
        let plan_cost = if failed { f64::NAN } else { solved.sqp.cost };
        self.plans = Some(plans);
        Ok(Decision {
            supply_temp_set_k: t_hp,
            producer_flow_set_kg_s: m_hp,
            flow_requests_kg_s: flows,
            diagnostics: vec![
                termination_code(&solved.sqp.termination),
                solved.sqp.iterations as f64,
                if failed { 1.0 } else { 0.0 },
                plan_cost,
            ],
            health: DecisionHealth {
                solves: 1,
                unconverged: usize::from(
                    !failed && solved.sqp.termination != Termination::Converged,
                ),
                failed: usize::from(failed),
                fallbacks: usize::from(failed),
                coordination_unconverged: false,
                missing_agents: 0,
                coordination_failed: false,
            },
        })
    }
}
