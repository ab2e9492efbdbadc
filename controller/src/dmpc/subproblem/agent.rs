//! The agent that solves one building's subproblem with nothing but its own
//! data and its neighbours' messages.

use super::coupling::{Coupling, Message, Penalties, Side};
use super::problem::{BuildingProblem, LocalData};
use crate::nmpc::{Sqp, SqpSettings, Termination};

/// A building's solver: its problem, its SQP workspace and its latest
/// plan. It sees its own [`LocalData`] and its neighbours' [`Message`]s.
#[derive(Debug)]
pub struct Agent {
    pub(crate) problem: BuildingProblem,
    sqp: Sqp,
    pub(crate) plan: Vec<f64>,
}

/// The outcome of one subproblem solve.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSolve {
    /// Why the SQP stopped.
    pub termination: Termination,
    /// SQP iterations.
    pub iterations: usize,
}

impl Agent {
    pub(crate) fn new(problem: BuildingProblem) -> Self {
        Agent {
            problem,
            sqp: Sqp::new(),
            plan: Vec::new(),
        }
    }

    /// The building's copies on `side` in its latest plan (what it sends).
    pub fn shared(&self, side: Side) -> Coupling {
        self.problem.shared(&self.plan, side)
    }

    /// Minimizes the building's cost plus the augmented Lagrangian terms of
    /// its edges, with the neighbours' copies in the messages held, from
    /// its latest plan. A failed solve keeps the previous plan.
    pub fn solve(
        &mut self,
        local: &LocalData,
        from_upstream: Option<&Message>,
        from_downstream: Option<&Message>,
        penalties: Penalties,
        settings: &SqpSettings,
    ) -> AgentSolve {
        let (model, mut h) = self.problem.base(local);
        for (side, message) in [
            (Side::Upstream, from_upstream),
            (Side::Downstream, from_downstream),
        ] {
            if let Some(message) = message {
                self.problem
                    .add_coupling_terms(&mut h, side, message, penalties);
            }
        }
        let result = self.sqp.solve(&h, &model, &self.plan, settings);
        if result.is_usable() {
            self.plan = result.z;
        }
        AgentSolve {
            termination: result.termination,
            iterations: result.iterations,
        }
    }
}
