//! The agent that solves one building's subproblem with nothing but its own
//! data and its neighbours' messages.

use nalgebra::{DMatrix, DVector};

use super::coupling::{add_quadratic, Class, Coupling, Message, Penalties, Side};
use super::problem::{BuildingProblem, LocalData, T_IN};
use crate::nmpc::qp_structure::{is_wide, LowRank};
use crate::nmpc::{reduce_single, reduce_wide, Horizon, Sqp, SqpSettings, Termination};

/// A building's solver: its problem, its SQP workspace and its latest
/// plan. It sees its own [`LocalData`] and its neighbours' [`Message`]s.
#[derive(Debug)]
pub struct Agent {
    /// The building's index in the network (its name on the carrier).
    pub(crate) index: usize,
    pub(crate) problem: BuildingProblem,
    sqp: Sqp,
    pub(crate) plan: Vec<f64>,
    /// ALADIN's point the local step is drawn to (z).
    pub(crate) center: Vec<f64>,
    /// The dynamics multipliers of the last solve.
    multipliers: Vec<f64>,
}

/// What a building derives at its local solution for ALADIN's coupled
/// step, in the space of its own inputs (its states follow them): its own
/// curvature and gradient and the rows of its own constraints and coupled
/// quantities. It never leaves the building; only what the elimination
/// makes of it along an edge does.
#[derive(Debug, Clone)]
pub(crate) struct Sensitivity {
    /// The reduced Hessian of the building's Lagrangian.
    pub w: DMatrix<f64>,
    /// The reduced gradient of the building's cost.
    pub g: DVector<f64>,
    /// S = ∂x/∂u (states × inputs): a step's states.
    pub s: DMatrix<f64>,
    /// Its linear equalities (the mass balances) on its inputs; the step
    /// keeps them (rows × inputs).
    pub equalities: DMatrix<f64>,
    /// Its bounds on inputs and its inequality rows, each as aᵀ Δu ≤ slack.
    pub inequalities: Vec<Inequality>,
    /// Its coupled quantities' rows on its inputs on the edge to its parent
    /// (4 K × inputs, in [`Coupling`] order), unless it is the root.
    pub to_parent: Option<DMatrix<f64>>,
    /// The same on the edge to each child, in file order.
    pub to_children: Vec<DMatrix<f64>>,
    /// W by its structure, for a building of many more inputs than states
    /// (a split node of many children): its coupled step's pivot is then
    /// factorized by it ([`crate::nmpc::Pivot::new_structured`]).
    pub structure: Option<LowRank>,
}

impl Sensitivity {
    /// The sensitivities of a building not hosted here: nothing (its part of
    /// the coupled step arrives as messages).
    pub(crate) fn empty() -> Self {
        Sensitivity {
            w: DMatrix::zeros(0, 0),
            g: DVector::zeros(0),
            s: DMatrix::zeros(0, 0),
            equalities: DMatrix::zeros(0, 0),
            inequalities: Vec::new(),
            to_parent: None,
            to_children: Vec::new(),
            structure: None,
        }
    }
}

/// One inequality of a building's step: aᵀ Δu ≤ slack, slack ≥ 0 its
/// distance at the local solution.
#[derive(Debug, Clone)]
pub(crate) struct Inequality {
    /// a, on the building's inputs.
    pub row: DVector<f64>,
    /// The distance to the bound at the local solution (≥ 0).
    pub slack: f64,
}

/// A building's local solution: its plan and its dynamics multipliers.
#[derive(Debug, Clone)]
pub(crate) struct Solution {
    plan: Vec<f64>,
    multipliers: Vec<f64>,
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
    pub(crate) fn new(index: usize, problem: BuildingProblem) -> Self {
        Agent {
            index,
            problem,
            sqp: Sqp::new(),
            plan: Vec::new(),
            center: Vec::new(),
            multipliers: Vec::new(),
        }
    }

    /// The building's copies on `side` in its latest plan (what it sends).
    pub fn shared(&self, side: Side) -> Coupling {
        self.problem.shared(&self.plan, side)
    }

    /// Minimizes the building's cost plus the augmented Lagrangian terms of
    /// its edges, with the neighbours' copies in the messages held (from
    /// its parent, and from each child in file order), from its latest
    /// plan. A failed solve keeps the previous plan.
    pub fn solve(
        &mut self,
        local: &LocalData,
        from_upstream: Option<&Message>,
        from_downstream: &[Message],
        penalties: Penalties,
        settings: &SqpSettings,
    ) -> AgentSolve {
        let (model, mut h) = self.problem.base(local);
        if let Some(message) = from_upstream {
            self.problem
                .add_coupling_terms(&mut h, Side::Upstream, message, penalties);
        }
        for (j, message) in from_downstream.iter().enumerate() {
            self.problem
                .add_coupling_terms(&mut h, Side::Downstream(j), message, penalties);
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

    /// ALADIN's local step (SPEC §6.3): minimizes the building's cost plus
    /// the multipliers' terms λᵀ(±copies) of its edges and the proximal term
    /// ½ Σ ρ_j (u_j − z_j)² on its inputs (ρ of the input's class) around
    /// its center z, from that center (its plan in a step's first round,
    /// y + Δy after a coupled step). A failed solve keeps the plan.
    ///
    /// From the latest plan y instead (as before), each local SQP walked
    /// the coupled step's way again: the street of 1000 took 14 221 SQP
    /// iterations a later step against 11 278 from the center (its step
    /// 4.5 against 4.0 s), `destest/mixed-24h` 16.3 against 10.8 s of
    /// controller time (97.8 % of the steps within 1 % of CMPC against
    /// 100 %), `street-300` 42.8 against 36.4 s (the coupled QP's cap then
    /// at 30 Newton systems; `coordination::qp::MAX_SWEEPS` says why it is
    /// 60).
    pub(crate) fn local_step(
        &mut self,
        local: &LocalData,
        duals_parent: Option<&Coupling>,
        duals_children: &[&Coupling],
        proximal: Penalties,
        settings: &SqpSettings,
    ) -> AgentSolve {
        let (model, mut h) = self.problem.base(local);
        if let Some(duals) = duals_parent {
            self.problem
                .add_multiplier_terms(&mut h, Side::Upstream, duals);
        }
        for (j, duals) in duals_children.iter().enumerate() {
            self.problem
                .add_multiplier_terms(&mut h, Side::Downstream(j), duals);
        }
        for (i, class) in self.input_classes(&h) {
            add_quadratic(&mut h, i, 0.5 * proximal.of(class), self.center[i]);
        }
        let result = self.sqp.solve(&h, &model, &self.center, settings);
        if result.is_usable() {
            self.plan = result.z;
            self.multipliers = result.multipliers;
        }
        AgentSolve {
            termination: result.termination,
            iterations: result.iterations,
        }
    }

    /// Its latest local solution.
    pub(crate) fn solution(&self) -> Solution {
        Solution {
            plan: self.plan.clone(),
            multipliers: self.multipliers.clone(),
        }
    }

    /// Goes back to a local solution.
    pub(crate) fn restore(&mut self, s: &Solution) {
        self.plan.clone_from(&s.plan);
        self.multipliers.clone_from(&s.multipliers);
    }

    /// Every input's index in the plan and its class.
    fn input_classes(&self, h: &Horizon) -> impl Iterator<Item = (usize, Class)> {
        let role = self.problem.role;
        let nu = role.input_count();
        let first = h.steps * h.state_count();
        (first..h.variable_count()).map(move |i| {
            let j = (i - first) % nu;
            let temperature =
                j == T_IN || (!role.last && (0..role.children).any(|c| j == role.next_temp(c)));
            (
                i,
                if temperature {
                    Class::Temperature
                } else {
                    Class::Flow
                },
            )
        })
    }

    /// The proximal term's gradient ρ (y − z) at the local solution, its
    /// squared norms per class (temperature, flow): ALADIN's dual residual
    /// (zero when the local solution is its center, a KKT point of the
    /// whole problem once the mismatch is zero too).
    /// With the inputs' count per class.
    pub(crate) fn dual_residual(
        &self,
        local: &LocalData,
        proximal: Penalties,
    ) -> [(f64, usize); 2] {
        let (_, h) = self.problem.base(local);
        let mut sums = [(0.0, 0); 2];
        for (i, class) in self.input_classes(&h) {
            let v = proximal.of(class) * (self.plan[i] - self.center[i]);
            let sum = &mut sums[usize::from(class == Class::Flow)];
            sum.0 += v * v;
            sum.1 += 1;
        }
        sums
    }

    /// The building's sensitivities at its latest plan (ALADIN's coupled
    /// step), or None if its dynamics are singular there.
    pub(crate) fn sensitivity(&self, local: &LocalData) -> Option<Sensitivity> {
        let (model, h) = self.problem.base(local);
        if self.multipliers.len() != h.steps * h.state_count() {
            return None;
        }
        let states = h.steps * h.state_count();
        let n = h.variable_count() - states;
        let (w, g, s, structure) = if is_wide(n, states) {
            let (w, g, s, structure) = reduce_wide(&h, &model, &self.plan, &self.multipliers)?;
            (w, g, s, Some(structure))
        } else {
            let (w, g, s) = reduce_single(&h, &model, &self.plan, &self.multipliers)?;
            (w, g, s, None)
        };
        // A variable of the plan as a row on the inputs.
        let on_inputs = |j: usize| -> DVector<f64> {
            if j < states {
                s.row(j).transpose()
            } else {
                let mut v = DVector::zeros(n);
                v[j - states] = 1.0;
                v
            }
        };
        let row_of = |terms: &[(usize, f64)]| {
            let mut v = DVector::zeros(n);
            for (j, a) in terms {
                v += on_inputs(*j) * *a;
            }
            v
        };
        let matrix = |rows: Vec<DVector<f64>>| {
            if rows.is_empty() {
                DMatrix::zeros(0, n)
            } else {
                DMatrix::from_columns(&rows).transpose()
            }
        };
        let mut inequalities = Vec::new();
        for j in states..h.variable_count() {
            let v = self.plan[j];
            for (bound, sign) in [(h.lower[j], -1.0), (h.upper[j], 1.0)] {
                if bound.is_finite() {
                    inequalities.push(Inequality {
                        row: on_inputs(j) * sign,
                        slack: (sign * (bound - v)).max(0.0),
                    });
                }
            }
        }
        for row in &h.inequalities {
            let value: f64 = row.terms.iter().map(|(j, a)| a * self.plan[*j]).sum();
            inequalities.push(Inequality {
                row: row_of(&row.terms),
                slack: (row.rhs - value).max(0.0),
            });
        }
        let side_rows = |side: Side| {
            matrix(
                self.problem
                    .coupling_indices(side)
                    .iter()
                    .flat_map(|idx| idx.iter().map(|&j| on_inputs(j)))
                    .collect(),
            )
        };
        let role = self.problem.role;
        Some(Sensitivity {
            w,
            g,
            equalities: matrix(h.equalities.iter().map(|r| row_of(&r.terms)).collect()),
            inequalities,
            to_parent: (!role.first).then(|| side_rows(Side::Upstream)),
            to_children: (0..role.children)
                .map(|j| side_rows(Side::Downstream(j)))
                .collect(),
            s,
            structure,
        })
    }

    /// Moves the plan by a step of its inputs `du` (its states by S du)
    /// from its local solution and makes that the new center: ALADIN's
    /// z ← y + Δy.
    pub(crate) fn take_step(&mut self, sens: &Sensitivity, du: &DVector<f64>) {
        let dx = &sens.s * du;
        let states = dx.len();
        let mut z = self.plan.clone();
        for (i, v) in z.iter_mut().enumerate() {
            *v += if i < states { dx[i] } else { du[i - states] };
        }
        self.center = z;
    }
}
