//! The coordination of the buildings' subproblems within one time step
//! (SPEC §3.3, §6.3): a method owns the rounds of one decision — the
//! agents' local solves and whatever it exchanges between them along the
//! edges — its stopping rule on measured residuals, and a per-round log.
//!
//! * [`Admm`] — the paper's family (SPEC §3.3): Gauss–Seidel sweeps of the
//!   subproblems with augmented-Lagrangian terms, both variants.
//! * [`Aladin`] — ALADIN (SPEC §6.3): parallel local solves with a
//!   proximal term, then a coupled Newton step solved by an elimination
//!   sweep along the tree of buildings (a line is one), with neighbour-only messages.
//!
//! A method is chosen by `controller.tuning.coordination`
//! ([`Coordination`]).

mod admm;
mod aladin;
mod qp;

pub use admm::{Admm, AdmmReport, AdmmTermination, IterationRecord};
pub use aladin::{Aladin, AladinSettings};

use models::Topology;
use serde::{Deserialize, Serialize};

use super::carrier::Carrier;
use super::subproblem::{Agent, AgentSolve, LocalData};
use super::tuning::AdmmSettings;
use crate::error::ControllerError;
use crate::nmpc::{SqpSettings, Termination};

/// How the buildings are coordinated (`controller.tuning.coordination`,
/// tagged by `kind`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Coordination {
    /// ADMM (the paper's family): `{"kind": "admm", …}` with
    /// [`AdmmSettings`]' fields (the converging default, or the paper's
    /// variant).
    Admm(AdmmSettings),
    /// ALADIN with the sweep: `{"kind": "aladin", …}` with
    /// [`AladinSettings`]' fields. The default.
    Aladin(AladinSettings),
}

impl Default for Coordination {
    fn default() -> Self {
        Coordination::Aladin(AladinSettings::default())
    }
}

impl Coordination {
    /// Whether the other buildings can finish a step without a building
    /// whose agent went missing (SPEC §8), standing in for its messages
    /// with its last ones: ADMM can, ALADIN cannot.
    ///
    /// An ADMM iteration is every building's local solve against its
    /// neighbours' latest copies of the coupled quantities: a missing
    /// neighbour's last copies are such copies (its plan held where it
    /// was), and the stopping rule's sums simply lack its edges' terms.
    /// ALADIN's coupled step is one Newton system over every building: it
    /// is factorized by one elimination along the tree, every building
    /// taking its outer neighbours' pivot blocks into its own and sending
    /// its inner neighbour its block, then solved by a sweep of vectors
    /// to the center and one back. A missing building's pivot is a factor
    /// of that system: without it nothing beyond it gets a direction and
    /// the center's block lacks its subtree, and its last message (a
    /// block of an earlier system, of other slacks) is not a stand-in. To
    /// go on without it would be another QP (its Δu fixed at 0, the tree
    /// split into a forest with a new elimination and new edge rows at
    /// its neighbours), set up again in the middle of the interior point.
    /// So under ALADIN a missing building breaks the step off and every
    /// building falls back on its previous plan shifted.
    pub fn finishes_without_missing(&self) -> bool {
        matches!(self, Coordination::Admm(_))
    }

    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<(), ControllerError> {
        match self {
            Coordination::Admm(s) => s.validate(),
            Coordination::Aladin(s) => s.validate(),
        }
    }

    /// The method's name.
    pub fn method(&self) -> &'static str {
        match self {
            Coordination::Admm(_) => "admm",
            Coordination::Aladin(_) => "aladin",
        }
    }

    /// The names of the method's per-round values.
    pub fn columns(&self) -> Vec<&'static str> {
        match self {
            Coordination::Admm(_) => admm::COLUMNS.to_vec(),
            Coordination::Aladin(_) => aladin::COLUMNS.to_vec(),
        }
    }

    /// Whether a time step after one whose rounds did not converge starts
    /// cold (ALADIN's `restart_after_failure`; ADMM, whose steps often end
    /// at its iteration limit, keeps its warm start).
    pub fn restarts_after_failure(&self) -> bool {
        match self {
            Coordination::Admm(_) => false,
            Coordination::Aladin(s) => s.restart_after_failure,
        }
    }

    /// The most rounds of one time step.
    pub fn round_limit(&self) -> usize {
        match self {
            Coordination::Admm(s) => s.max_iterations,
            Coordination::Aladin(s) => s.max_rounds,
        }
    }

    /// A coordinator for the edges of `topology` over `steps` steps.
    pub(crate) fn build(&self, topology: &Topology, steps: usize) -> Box<dyn Coordinator> {
        match self {
            Coordination::Admm(s) => Box::new(Admm::new(*s, topology.clone(), steps)),
            Coordination::Aladin(s) => Box::new(Aladin::new(*s, topology.clone(), steps)),
        }
    }
}

/// Runs `f` on every item (with its index: an agent, a branch of the
/// coupled QP's sweep) on up to `threads` threads, this one among them;
/// each thread takes the next item not yet taken, so a thread whose items
/// were quick does not wait for the others' (with contiguous halves the
/// local steps and sensitivities of `line-100` waited about 8 ms per call). The results
/// come back in item order, and `f` sees only its item, so they do not
/// depend on the number of threads or on which thread ran which item.
pub(super) fn parallel<A: Send, T: Send>(
    items: &mut [A],
    threads: usize,
    f: impl Fn(usize, &mut A) -> T + Sync,
) -> Vec<T> {
    let n = items.len();
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return items.iter_mut().enumerate().map(|(i, a)| f(i, a)).collect();
    }
    let queue = std::sync::Mutex::new(items.iter_mut().enumerate());
    let work = || {
        let mut done = Vec::new();
        loop {
            // A poisoned lock means another thread panicked: its panic is
            // resumed below; this thread stops taking items.
            let next = match queue.lock() {
                Ok(mut q) => q.next(),
                Err(_) => None,
            };
            let Some((i, a)) = next else { break };
            done.push((i, f(i, a)));
        }
        done
    };
    let mut slots: Vec<Option<T>> = (0..n).map(|_| None).collect();
    for (i, t) in on_threads(threads, work) {
        slots[i] = Some(t);
    }
    slots
        .into_iter()
        .map(|t| t.expect("every item is taken once"))
        .collect()
}

/// What `worker` returns, run on `threads` threads at once (this one
/// among them): every thread's (index, value) pairs, mine first. A thread's
/// panic is resumed here once the others have ended.
pub(super) fn on_threads<T: Send>(
    threads: usize,
    worker: impl Fn() -> Vec<(usize, T)> + Sync,
) -> Vec<(usize, T)> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads).map(|_| scope.spawn(&worker)).collect();
        let mut all = worker();
        for h in handles {
            all.extend(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
        all
    })
}

/// Why the rounds of a time step ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoordinationTermination {
    /// The stopping rule held.
    Converged,
    /// The round limit came first.
    RoundLimit,
    /// The method could not go on (the reason); the last usable plans stand.
    Failed(String),
}

/// One time step's coordination: the rounds' log (one value per column per
/// round), why it ended, and the agents' subproblem statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinationReport {
    /// The method (`admm`, `aladin`).
    pub method: &'static str,
    /// Names of the per-round values (`r_T`, `r_m`, … of the method).
    pub columns: Vec<&'static str>,
    /// The rounds' values, in `columns` order.
    pub rounds: Vec<Vec<f64>>,
    /// Why the rounds ended.
    pub termination: CoordinationTermination,
    /// The buildings' solves over the rounds.
    pub work: SubproblemWork,
}

/// The buildings' local solves over one decision's rounds.
#[derive(Debug, Clone, PartialEq)]
pub struct SubproblemWork {
    /// The final SQP status of every building.
    pub subproblems: Vec<Termination>,
    /// SQP iterations of every building, summed over the rounds.
    pub sqp_iterations: Vec<usize>,
    /// Subproblem solves, over all buildings and rounds.
    pub solves: usize,
    /// Of those, the ones stopped by the SQP's iteration or line-search
    /// limit.
    pub unconverged: usize,
    /// Of those, the ones that failed (the building kept its plan).
    pub failed: usize,
    /// Every building's solves.
    pub solves_of: Vec<usize>,
    /// Every building's solves stopped by a limit.
    pub unconverged_of: Vec<usize>,
    /// Every building's failed solves.
    pub failed_of: Vec<usize>,
}

impl SubproblemWork {
    /// No solves yet, for `n` buildings.
    pub fn new(n: usize) -> Self {
        SubproblemWork {
            subproblems: vec![Termination::Converged; n],
            sqp_iterations: vec![0; n],
            solves: 0,
            unconverged: 0,
            failed: 0,
            solves_of: vec![0; n],
            unconverged_of: vec![0; n],
            failed_of: vec![0; n],
        }
    }

    /// Counts building `i`'s solve.
    pub fn record(&mut self, i: usize, solved: &AgentSolve) {
        self.sqp_iterations[i] += solved.iterations;
        self.solves += 1;
        self.solves_of[i] += 1;
        match solved.termination {
            Termination::Converged => {}
            Termination::QpFailed(_) => {
                self.failed += 1;
                self.failed_of[i] += 1;
            }
            _ => {
                self.unconverged += 1;
                self.unconverged_of[i] += 1;
            }
        }
        self.subproblems[i] = solved.termination.clone();
    }
}

impl CoordinationReport {
    /// The per-step diagnostics of a method: the rounds, 1 if converged
    /// (else 0), then the last round's value of each of `columns`.
    pub fn step_values(&self, columns: &[&str]) -> Vec<f64> {
        let mut values = vec![
            self.round_count() as f64,
            if self.converged() { 1.0 } else { 0.0 },
        ];
        values.extend(columns.iter().map(|c| self.last(c)));
        values
    }

    /// Rounds done.
    pub fn round_count(&self) -> usize {
        self.rounds.len()
    }

    /// Whether the stopping rule held.
    pub fn converged(&self) -> bool {
        self.termination == CoordinationTermination::Converged
    }

    /// The last round's value of `column` (NaN if there is none).
    pub fn last(&self, column: &str) -> f64 {
        let at = self.columns.iter().position(|c| *c == column);
        match (at, self.rounds.last()) {
            (Some(i), Some(row)) => row[i],
            _ => f64::NAN,
        }
    }
}

/// A coordination method: the rounds of one decision from the agents'
/// current plans (warm or cold), and its state carried to the next one.
pub trait Coordinator: std::fmt::Debug + Send {
    /// The method's name.
    fn method(&self) -> &'static str;

    /// The names of the per-step diagnostics (`ctrl.<name>` columns).
    fn diagnostic_names(&self) -> Vec<String>;

    /// The per-step diagnostics of a report, one per name.
    fn diagnostics(&self, report: &CoordinationReport) -> Vec<f64>;

    /// Runs rounds until the stopping rule holds or `limit` rounds (the
    /// method's own limit if None) are done, the local solves of a round on
    /// up to `threads` threads. `agents` are the buildings `carrier` hosts
    /// (every one in one process; one in an agent process), `locals` their
    /// data; the report's rounds are every building's, its work the
    /// hosted buildings'.
    fn coordinate(
        &mut self,
        agents: &mut [Agent],
        locals: &[LocalData],
        carrier: &dyn Carrier,
        sqp: &SqpSettings,
        limit: Option<usize>,
        threads: usize,
    ) -> CoordinationReport;

    /// Moves the carried state (multipliers, penalties) one step on (the
    /// warm start of the next decision).
    fn shift(&mut self);

    /// A copy of the carried state, to go back to if a step is broken off
    /// (the host puts it back in place of the coordinator).
    fn checkpoint(&self) -> Box<dyn Coordinator>;

    /// Sets the multipliers of the edges `fresh` to zero at this side: a
    /// neighbour there started afresh (an agent process restarted).
    fn forget_edges(&mut self, fresh: &[usize]);

    /// The carried state that every building holds alike, not per edge
    /// (ADMM's penalties, which its stopping rule reads): a building whose
    /// agent starts again takes it from the others ([`super::Host`]), or
    /// it would stop its rounds at another iteration than theirs. Empty
    /// if the method has none.
    fn common_state(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Takes the others' [`Coordinator::common_state`].
    fn adopt_common_state(&mut self, _state: &[f64]) {}

    /// Every user's flow in the t = 0 guess [kg/s], given the producer flow
    /// to share (the one applied before t = 0, or what a following pump
    /// can give: `Dmpc::flow_to_share_kg_s`), the number of buildings and
    /// the smallest ṁ_U^max among them: SPEC §3.3's 1 kg/s unless the
    /// method says otherwise.
    fn cold_start_user_flow_kg_s(
        &self,
        _producer_applied_kg_s: f64,
        _buildings: usize,
        _max_user_flow_kg_s: f64,
    ) -> f64 {
        crate::dmpc::COLD_START_USER_FLOW_KG_S
    }
}

#[cfg(test)]
mod tests {
    use super::parallel;

    /// Items of very uneven work on 1, 2 and 3 threads: every item is run
    /// once, on its own item, and the results come back in item order.
    #[test]
    fn parallel_keeps_item_order_whatever_the_threads() {
        let work = |i: usize, seen: &mut u32| {
            *seen += 1;
            // Item 0 is by far the slowest: a contiguous split and a
            // queue finish the items in different orders.
            let spin = if i == 0 { 200_000 } else { 100 };
            (0..spin).fold(i as u64, |acc, k| acc.wrapping_mul(31).wrapping_add(k))
        };
        let mut one = vec![0u32; 17];
        let expected = parallel(&mut one, 1, work);
        for threads in [2, 3] {
            let mut seen = vec![0u32; 17];
            assert_eq!(
                parallel(&mut seen, threads, work),
                expected,
                "{threads} threads"
            );
            assert!(seen.iter().all(|&s| s == 1), "{threads} threads: {seen:?}");
        }
    }
}
