//! ALADIN (Houska, Frasch, Diehl, SIAM J. Optim. 2016) with the coupled
//! step solved by an elimination sweep along the tree of buildings (SPEC
//! §6.3). One round:
//!
//! 1. **Local steps**, in parallel: every building i solves its own NLP
//!    with the edges' multipliers λ as linear terms on its copies and a
//!    proximal term ½ Σ ρ_j (u_j − z_j)² on its inputs around its center
//!    z_i, starting from z_i: its solution y_i and the multipliers of its
//!    dynamics.
//! 2. **Stopping rule** on measured residuals: the local solutions' coupling
//!    mismatch r = x_u − x_d per class (temperatures, flows) below √p ε (p
//!    coupled entries), their dual residual ρ ‖y − z‖ over all inputs below
//!    √n ε_dual, and every local solve converged.
//! 3. **Sensitivities**, in parallel: each building reduces its problem to
//!    its inputs at y_i (its Lagrangian's Hessian W_i, its cost's gradient
//!    g_i, its mass balances, its bounds and inequalities with their
//!    distances at y_i, its coupled quantities' rows A_i).
//! 4. **The coupled step**: the QP of [`super::qp`] (couplings softened by a
//!    slack with penalty μ ∝ the square of the network's depth,
//!    inequalities kept as inequalities), solved by an
//!    interior-point method whose every Newton system is one elimination
//!    sweep from the leaves to the network's center and one substitution
//!    sweep back, on threads (a building once its neighbours are swept): a
//!    building sends its neighbour toward the center only the edge's block
//!    of its inverse (4K × 4K) and a 4K-vector, and gets back the change of
//!    its coupled quantities (4K). A pivot without the inertia of a convex problem is
//!    regularized by its own building.
//! 5. **Update**: z_i ← y_i + Δy_i, λ ← λ_QP. A round whose level (largest
//!    residual over its tolerance) is more than twice the last accepted
//!    round's is rejected: the agents go back to the accepted round and its
//!    coupled step is retaken with a Levenberg term σ I (σ × 10 per
//!    rejection, ÷ 10 after every accepted round that lowered the level).
//!    If the rounds end unconverged, the round with the lowest level
//!    stands.
//!
//! Messages are coupled quantities and their sensitivities only, between
//! neighbours; no building sees another's cost, states or model.

mod settings;

pub use settings::AladinSettings;

use super::parallel;
use super::qp::{flat_coupling, unflat_coupling, CoupledQp, Elimination};
use super::{CoordinationReport, CoordinationTermination, Coordinator, SubproblemWork};
use crate::dmpc::carrier::{part, Carrier, Kind, Reduce};
use crate::dmpc::subproblem::{
    Agent, AgentSolve, Class, Coupling, LocalData, Penalties, Sensitivity, Side, Solution,
};
use crate::nmpc::{QpSolver, SqpSettings, Termination};
use models::Topology;

/// The columns of ALADIN's per-round log.
pub(super) const COLUMNS: [&str; 10] = [
    "r_T",
    "r_m",
    "s_T",
    "s_m",
    "sigma",
    "accepted",
    "sweeps",
    "regularized",
    "sqp_max",
    "bytes_per_edge",
];

/// The coordinator: the edges' multipliers, carried from step to step.
#[derive(Debug, Clone)]
pub struct Aladin {
    settings: AladinSettings,
    topology: Topology,
    /// The coupled QP's order of elimination.
    elimination: Elimination,
    duals: Vec<Coupling>,
}

impl Aladin {
    /// ALADIN on the edges of `topology` over `steps` steps, λ = 0.
    pub fn new(settings: AladinSettings, topology: Topology, steps: usize) -> Self {
        Aladin {
            settings,
            duals: vec![Coupling::zeros(steps); topology.edges().len()],
            elimination: Elimination::new(&topology),
            topology,
        }
    }

    /// The coupled step's slack penalty μ: the setting, or
    /// `slack_penalty_per_depth_squared` × the network's depth squared.
    fn slack_penalty(&self) -> f64 {
        self.settings.slack_penalty.unwrap_or_else(|| {
            // Depths are at most a few hundred: the conversion is exact.
            let depth = self.topology.depth() as f64;
            self.settings.slack_penalty_per_depth_squared * depth * depth
        })
    }
}

/// The slack penalty at which the coupled step's slack, ‖λ‖/μ per class
/// (the slack of a softened coupling is its multiplier over μ), is at most
/// a tenth of the stopping tolerance `eps`. Where a scarce producer makes
/// the flows' multipliers large (DESTEST-16 with the paper's buildings:
/// ‖λ_ṁ‖ ≈ 1e5), the depth rule's μ (3.7e5 there) left a slack of about
/// 0.2 kg/s and the rounds crept (30 rounds, unconverged); with this floor
/// they stop in 4–6.
fn exact_enough(lambda: [f64; 2], eps: [f64; 2]) -> f64 {
    (0..2)
        .map(|c| 10.0 * lambda[c] / eps[c])
        .filter(|m| m.is_finite())
        .fold(0.0, f64::max)
}

impl Aladin {
    /// Every edge's mismatch r = x_u − x_d of the agents' plans: each
    /// building sends its copies on each of its edges to the neighbour
    /// there and takes the neighbour's (the entries of edges without a
    /// hosted building stay zero).
    fn mismatch(&self, agents: &[Agent], carrier: &dyn Carrier) -> Vec<Coupling> {
        let topology = &self.topology;
        let steps = self.duals.first().map_or(0, |d| d.supply_flow_kg_s.len());
        for a in agents {
            let i = a.index;
            if let Some(p) = topology.parent(i) {
                carrier.send(i, p, Kind::Copies, flat_coupling(&a.shared(Side::Upstream)));
            }
            for (j, &c) in topology.children(i).iter().enumerate() {
                carrier.send(
                    i,
                    c,
                    Kind::Copies,
                    flat_coupling(&a.shared(Side::Downstream(j))),
                );
            }
        }
        let mut mismatch = vec![Coupling::zeros(steps); topology.edges().len()];
        let theirs = |from: usize, to: usize| {
            unflat_coupling(&carrier.receive(from, to, Kind::Copies, 4 * steps), steps)
        };
        for a in agents {
            let i = a.index;
            if let (Some(p), Some(e)) = (topology.parent(i), topology.edge_of(i)) {
                mismatch[e] = theirs(p, i).minus(&a.shared(Side::Upstream));
            }
            for (j, &c) in topology.children(i).iter().enumerate() {
                if let Some(e) = topology.edge_of(c) {
                    mismatch[e] = a.shared(Side::Downstream(j)).minus(&theirs(c, i));
                }
            }
        }
        mismatch
    }

    /// What every building learns of a round, reduced over the edges (each
    /// by its child) and the buildings: the mismatch's and the
    /// multipliers' norms per class, the dual residual, the most SQP
    /// iterations, whether every local solve is usable and converged. None
    /// if the carrier broke.
    fn summary(
        &self,
        agents: &[Agent],
        locals: &[LocalData],
        solved: &[AgentSolve],
        mismatch: &[Coupling],
        proximal: Penalties,
        carrier: &dyn Carrier,
    ) -> Option<RoundSummary> {
        const OPS: [Reduce; 11] = [
            Reduce::Sum,
            Reduce::Sum,
            Reduce::Sum,
            Reduce::Sum,
            Reduce::Max(0.0),
            Reduce::Min(1.0),
            Reduce::Min(1.0),
            Reduce::Sum,
            Reduce::Sum,
            Reduce::Sum,
            Reduce::Sum,
        ];
        let edges = self.topology.edges().len();
        let classes = [Class::Temperature, Class::Flow];
        let flag = |b: bool| f64::from(u8::from(b));
        let mut parts = Vec::new();
        for ((agent, local), s) in agents.iter().zip(locals).zip(solved) {
            let i = agent.index;
            if let Some(e) = self.topology.edge_of(i) {
                let [rt, rf] = classes.map(|c| mismatch[e].squared_norm(c));
                let [lt, lf] = classes.map(|c| self.duals[e].squared_norm(c));
                parts.push((e, part(&OPS, 0, &[rt, rf, lt, lf])));
            }
            let d = agent.dual_residual(local, proximal);
            // Counts of inputs, exact in an f64.
            let own = [
                s.iterations as f64,
                flag(s.termination.is_usable()),
                flag(s.termination == Termination::Converged),
                d[0].0,
                d[0].1 as f64,
                d[1].0,
                d[1].1 as f64,
            ];
            parts.push((edges + i, part(&OPS, 4, &own)));
        }
        let v = carrier.reduce(&OPS, parts);
        if carrier.broken() {
            return None;
        }
        Some(RoundSummary {
            r: [v[0].sqrt(), v[1].sqrt()],
            lambda: [v[2].sqrt(), v[3].sqrt()],
            sqp_max: v[4] as usize,
            usable: v[5] >= 1.0,
            all_converged: v[6] >= 1.0,
            sums: [(v[7], v[8] as usize), (v[9], v[10] as usize)],
            dual: [v[7].sqrt(), v[9].sqrt()],
        })
    }
}

/// The multipliers after a coupled step: λ + f (λ_QP − λ), the step f ≤ 1
/// (`fraction`, the full step λ_QP if it is not below 1). A Levenberg term
/// σ I shrinks the step of the inputs, but not that of the multipliers:
/// as σ grows Δu → 0, every coupling's slack takes its mismatch r and
/// λ_QP → λ + μ r, the full dual step of a step that did not move. On a
/// generated street of 100 the retakes with σ from 1e4 to 1e9 then made
/// the residual grow from 1e2 to 4.4e4, each retake further than the
/// last, on every step. With f = `levenberg_start` / σ in every round
/// under σ, the street's steps after the first converge in 4 rounds;
/// damping only the retakes (not the accepted rounds under σ after them)
/// left every step at 17–22 rounds, unconverged.
fn damped_duals(duals: &[Coupling], qp: Vec<Coupling>, fraction: f64) -> Vec<Coupling> {
    if fraction >= 1.0 {
        return qp;
    }
    duals
        .iter()
        .zip(qp)
        .map(|(old, new)| {
            let mut d = old.clone();
            d.add_scaled(&new.minus(old), |_| fraction);
            d
        })
        .collect()
}

/// What went wrong when a carrier broke off a step.
const MISSING: &str = "a building did not answer in time (or the broker went away)";

/// What every building learns of a round ([`Aladin::summary`]).
struct RoundSummary {
    /// The mismatch's norms (temperature, flow).
    r: [f64; 2],
    /// The dual residual's norms.
    dual: [f64; 2],
    /// The dual residual's squared norms and their entries' counts.
    sums: [(f64, usize); 2],
    /// The multipliers' norms.
    lambda: [f64; 2],
    sqp_max: usize,
    usable: bool,
    all_converged: bool,
}

/// A round whose level (its largest residual over its tolerance) exceeds
/// this factor times the accepted round's is rejected.
const GROWTH: f64 = 2.0;

/// A round the coupled step was taken from.
struct Accepted {
    level: f64,
    solutions: Vec<Solution>,
    /// The multipliers its local steps saw.
    duals: Vec<Coupling>,
    /// Its sensitivities and mismatch (the coupled QP's data).
    sens: Vec<Sensitivity>,
    mismatch: Vec<Coupling>,
}

/// The round with the lowest level.
struct Best {
    level: f64,
    solutions: Vec<Solution>,
    duals: Vec<Coupling>,
    subproblems: Vec<Termination>,
}

impl Coordinator for Aladin {
    fn method(&self) -> &'static str {
        "aladin"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        ["rounds", "converged", "r_T", "r_m", "s_T", "s_m", "sigma"]
            .iter()
            .map(|c| format!("aladin.{c}"))
            .collect()
    }

    fn diagnostics(&self, report: &CoordinationReport) -> Vec<f64> {
        report.step_values(&["r_T", "r_m", "s_T", "s_m", "sigma"])
    }

    fn coordinate(
        &mut self,
        agents: &mut [Agent],
        locals: &[LocalData],
        carrier: &dyn Carrier,
        sqp: &SqpSettings,
        limit: Option<usize>,
        threads: usize,
    ) -> CoordinationReport {
        let n = self.topology.len();
        // The local steps' QPs on the dense interior point unless the
        // scenario says otherwise: on `line-100` it took a sixth off the
        // controller time, ALADIN's results within its tolerances.
        let sqp = &SqpSettings {
            max_iterations: self.settings.local_max_iterations,
            ..sqp.with_auto_qp_solver(QpSolver::Dense)
        };
        let edges = self.topology.edges().len();
        let steps = self.duals.first().map_or(0, |d| d.supply_flow_kg_s.len());
        let limit = limit.unwrap_or(self.settings.max_rounds);
        let proximal = Penalties {
            temp: self.settings.proximal_temp,
            flow: self.settings.proximal_flow,
        };
        // The rounds start from the agents' plans (warm or cold).
        for a in agents.iter_mut() {
            a.center = a.plan.clone();
        }
        let p = (2 * steps * edges) as f64;
        let eps = [
            p.sqrt() * self.settings.tolerance_temp_k,
            p.sqrt() * self.settings.tolerance_flow_kg_s,
        ];
        // Floats a round sends along one edge: λ and the coupled quantities
        // (4K each), and per factorized Newton system the elimination block
        // (4K × 4K), for each of its two solves (predictor, corrector) the
        // vector up and the change down (4K, 4K), and the interior point's
        // six scalars (each solve's step length up and down, the
        // complementarity's sum up and down).
        let m = (4 * steps) as f64;
        let bytes = |systems: usize| 8.0 * (2.0 * m + systems as f64 * (m * m + 4.0 * m + 6.0));
        let mut rounds = Vec::new();
        let mut work = SubproblemWork::new(n);
        let mut termination = CoordinationTermination::RoundLimit;
        // σ of the coupled QP's Levenberg term (0: Newton), the last
        // accepted round (whose step is retaken with a larger σ when the
        // round after it is rejected) and the best round (the lowest level;
        // what stands if the rounds end unconverged).
        let mut sigma = 0.0f64;
        let mut accepted: Option<Accepted> = None;
        let mut best: Option<Best> = None;
        for round in 1..=limit {
            carrier.set_round(round);
            if carrier.broken() {
                termination = CoordinationTermination::Failed(MISSING.to_owned());
                break;
            }
            if crate::stop::requested() {
                termination = CoordinationTermination::Failed("asked to stop".to_owned());
                break;
            }
            let (duals, topology) = (&self.duals, &self.topology);
            let solved = parallel(agents, threads, |k, agent| {
                let i = agent.index;
                let parent = topology.edge_of(i).map(|e| &duals[e]);
                let children: Vec<&Coupling> = topology
                    .children(i)
                    .iter()
                    .filter_map(|&c| topology.edge_of(c).map(|e| &duals[e]))
                    .collect();
                agent.local_step(&locals[k], parent, &children, proximal, sqp)
            });
            for (agent, s) in agents.iter().zip(&solved) {
                work.record(agent.index, s);
            }
            let mismatch = self.mismatch(agents, carrier);
            let Some(summary) = self.summary(agents, locals, &solved, &mismatch, proximal, carrier)
            else {
                termination = CoordinationTermination::Failed(MISSING.to_owned());
                break;
            };
            let RoundSummary {
                r,
                dual,
                sums,
                lambda,
                sqp_max,
                usable,
                all_converged,
            } = summary;
            let eps_dual = [0, 1].map(|c| {
                (sums[c].1 as f64).sqrt() * self.settings.tolerance_dual
                    + self.settings.tolerance_dual_rel * lambda[c]
            });
            // The round's level: its largest residual over its tolerance
            // (infinite if a local solve failed).
            let level = if usable {
                (r[0] / eps[0])
                    .max(r[1] / eps[1])
                    .max(dual[0] / eps_dual[0])
                    .max(dual[1] / eps_dual[1])
            } else {
                f64::INFINITY
            };
            let mut record = vec![
                r[0],
                r[1],
                dual[0],
                dual[1],
                sigma,
                1.0,
                0.0,
                0.0,
                sqp_max as f64,
                bytes(0),
            ];
            // The residuals speak for KKT points only if every local solve
            // converged.
            if level <= 1.0 && all_converged {
                rounds.push(record);
                termination = CoordinationTermination::Converged;
                break;
            }
            if best.as_ref().is_none_or(|b| level < b.level) {
                best = Some(Best {
                    level,
                    solutions: agents.iter().map(Agent::solution).collect(),
                    duals: self.duals.clone(),
                    subproblems: work.subproblems.clone(),
                });
            }
            let rejected = accepted.as_ref().is_some_and(|a| level > GROWTH * a.level);
            let (sens, mismatch) = if rejected {
                // Back to the accepted local solutions, the step retaken
                // with a larger σ.
                let acc = accepted
                    .as_mut()
                    .expect("a rejection follows an accepted round");
                sigma = (sigma * 10.0).max(self.settings.levenberg_start);
                record[5] = 0.0;
                if sigma > self.settings.levenberg_max {
                    rounds.push(record);
                    termination = CoordinationTermination::Failed(format!(
                        "no step was accepted with the Levenberg term up to {}",
                        models::Num(self.settings.levenberg_max)
                    ));
                    break;
                }
                for (agent, s) in agents.iter_mut().zip(&acc.solutions) {
                    agent.restore(s);
                }
                self.duals = acc.duals.clone();
                (
                    std::mem::take(&mut acc.sens),
                    std::mem::take(&mut acc.mismatch),
                )
            } else {
                // Levenberg–Marquardt: a round that lowered the level
                // lowers σ (see `AladinSettings::levenberg_start`).
                if accepted.as_ref().is_some_and(|a| level < a.level) {
                    sigma = if sigma * 0.1 < self.settings.levenberg_start {
                        0.0
                    } else {
                        sigma * 0.1
                    };
                }
                let found: Vec<Option<Sensitivity>> =
                    parallel(agents, threads, |k, agent| agent.sensitivity(&locals[k]));
                let regular = carrier.reduce(
                    &[Reduce::Min(1.0)],
                    agents
                        .iter()
                        .zip(&found)
                        .map(|(a, s)| (a.index, vec![f64::from(u8::from(s.is_some()))]))
                        .collect(),
                );
                if regular[0] < 1.0 {
                    rounds.push(record);
                    termination = CoordinationTermination::Failed(
                        "a building's dynamics are singular at its local solution".to_owned(),
                    );
                    break;
                }
                let mut sens: Vec<Sensitivity> = (0..n).map(|_| Sensitivity::empty()).collect();
                for (agent, s) in agents.iter().zip(found) {
                    sens[agent.index] = s.expect("every building's sensitivities");
                }
                accepted = Some(Accepted {
                    level,
                    solutions: agents.iter().map(Agent::solution).collect(),
                    duals: self.duals.clone(),
                    sens: Vec::new(),
                    mismatch: Vec::new(),
                });
                (sens, mismatch)
            };
            record[4] = sigma;
            let qp = CoupledQp {
                topology: &self.topology,
                elimination: &self.elimination,
                sens: &sens,
                mismatch: &mismatch,
                duals: &self.duals,
                slack_penalty: self.slack_penalty().max(exact_enough(lambda, eps)),
                sigma,
                steps,
                threads,
                carrier,
                eliminate_balances: self.settings.eliminate_balances,
            };
            let Some(step) = qp.solve() else {
                rounds.push(record);
                termination = CoordinationTermination::Failed(
                    "a pivot of the coupled step could not be made convex".to_owned(),
                );
                break;
            };
            record[6] = step.sweeps as f64;
            record[7] = step.regularized as f64;
            record[9] = bytes(step.sweeps + step.refused);
            rounds.push(record);
            for agent in agents.iter_mut() {
                let i = agent.index;
                agent.take_step(&sens[i], &step.du[i]);
            }
            // A step under σ moves the multipliers as far as its inputs.
            let fraction = if sigma > 0.0 {
                self.settings.levenberg_start / sigma
            } else {
                1.0
            };
            self.duals = damped_duals(&self.duals, step.lambda, fraction);
            if let Some(acc) = accepted.as_mut() {
                acc.sens = sens;
                acc.mismatch = mismatch;
            }
        }
        if termination != CoordinationTermination::Converged {
            if let Some(b) = best {
                for (agent, s) in agents.iter_mut().zip(&b.solutions) {
                    agent.restore(s);
                }
                self.duals = b.duals;
                work.subproblems = b.subproblems;
            }
        }
        CoordinationReport {
            method: "aladin",
            columns: COLUMNS.to_vec(),
            rounds,
            termination,
            work,
        }
    }

    fn shift(&mut self) {
        self.duals.iter_mut().for_each(Coupling::shift);
    }

    fn checkpoint(&self) -> Box<dyn Coordinator> {
        Box::new(self.clone())
    }

    fn forget_edges(&mut self, fresh: &[usize]) {
        for &e in fresh {
            self.duals[e] = Coupling::zeros(self.duals[e].supply_flow_kg_s.len());
        }
    }

    /// The producer flow shared equally (the applied one, or a following
    /// pump's capacity: `dmpc::COLD_START_CAPACITY_SHARE`), at
    /// most every user's ṁ_U^max: the root's first move then meets its
    /// rate limit where the users can take the flow. With SPEC §3.3's 1
    /// kg/s per user the first step of `line-100` started 400 kg/s below
    /// the producer's 500 kg/s (its limit: 66.7 kg/s per step) and hit the
    /// round limit.
    fn cold_start_user_flow_kg_s(
        &self,
        producer_applied_kg_s: f64,
        buildings: usize,
        max_user_flow_kg_s: f64,
    ) -> f64 {
        // A count of buildings converts to an f64 exactly.
        let share = (producer_applied_kg_s / buildings.max(1) as f64).min(max_user_flow_kg_s);
        if share > 0.0 && share.is_finite() {
            share
        } else {
            crate::dmpc::COLD_START_USER_FLOW_KG_S
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mu(settings: AladinSettings, topology: Topology) -> f64 {
        Aladin::new(settings, topology, 4).slack_penalty()
    }

    #[test]
    fn the_slack_penalty_grows_with_the_square_of_the_depth() {
        let default = AladinSettings::default();
        assert_eq!(mu(default, Topology::line(3)), 6.75e4);
        assert_eq!(mu(default, Topology::line(100)), 7.5e7);
        // Depth 4 however many buildings: a root, two children, a chain
        // below the first.
        let tree =
            Topology::from_parents(&[None, Some(0), Some(0), Some(1), Some(3)]).expect("a tree");
        assert_eq!(mu(default, tree), 1.2e5);
        let fixed = AladinSettings {
            slack_penalty: Some(1e5),
            ..default
        };
        assert_eq!(mu(fixed, Topology::line(100)), 1e5);
    }

    #[test]
    fn the_per_level_setting_of_before_is_refused_by_name() {
        let old = r#"{"slack_penalty_per_level": 3e4}"#;
        let err = serde_json::from_str::<AladinSettings>(old).expect_err("an unknown field");
        assert!(err.to_string().contains("slack_penalty_per_level"), "{err}");
        let new = r#"{"slack_penalty_per_depth_squared": 1e4}"#;
        let settings: AladinSettings = serde_json::from_str(new).expect("the setting");
        assert_eq!(settings.slack_penalty_per_depth_squared, 1e4);
    }
}
