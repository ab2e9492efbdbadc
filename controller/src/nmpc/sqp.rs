//! Sequential quadratic programming for the horizon NLP (SPEC §3.1).
//!
//! Each iteration linearizes the dynamics at the iterate z̄ with exact
//! Jacobians and curvature ([`super::linearization`]), solves the QP of
//! [`super::qp`] (condensed or sparse layout, [`QpLayout`]; on Clarabel or,
//! condensed, on a dense interior point: [`QpSolver`]) for
//! a full step Δ = z_QP − z̄ with multipliers y, and globalizes with a
//! backtracking (Armijo) line search on the ℓ1 merit function
//!
//! ```text
//! φ(z) = cost(z) + μ (‖r(z)‖₁ + Σ_{linear equalities on states} |a·z − b|),   μ ≥ 2 ‖(y, λ)‖∞ + 1
//! ```
//!
//! Every trial point is rolled out (its states re-solved from its inputs),
//! so r = 0 along the search; linear equalities that involve states (a
//! network's couplings) can then move off, and the merit counts them.
//!
//! Stopping rule: at a feasible iterate (‖r‖∞ ≤ tol (1 + ‖x_0‖∞), every
//! linear equality within tol (1 + |b|), every bound and linear inequality
//! within tol (1 + |bound|)), a QP step of size
//! ‖Δ‖∞ ≤ tol (1 + ‖z̄‖∞) — a zero step certifies a KKT point, since the QP
//! at z̄ is then stationary at z̄ with its multipliers — or a step the QP
//! model says gains nothing (predicted decrease ≤ tol² (1 + |cost|): a
//! direction the cost is flat in). Otherwise the SQP stops at its
//! iteration limit, or when no step length gives sufficient decrease.

use serde::{Deserialize, Serialize};

use super::linearization::{linearize, residual, roll_out};
use super::problem::{Dynamics, Horizon};
use super::qp::{condensed, sparse, QpError, QpSolution};
use crate::error::{positive, ControllerError};

/// Which method solves the NLP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NlpMethod {
    /// The interior-point method for a model of several blocks (a
    /// network), the SQP for one block.
    #[default]
    Auto,
    /// Sequential quadratic programming on Clarabel.
    Sqp,
    /// The interior-point method with the sweep along the blocks (the SQP
    /// where a problem does not fit it).
    InteriorPoint,
}

/// Which QP layout the SQP uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpLayout {
    /// Condensed for a model of one block, sparse for several.
    #[default]
    Auto,
    /// States eliminated, dense in the inputs (small problems).
    Condensed,
    /// States kept, sparse KKT, block by block (networks).
    Sparse,
}

/// Which solver takes the condensed layout's QPs (the sparse layout's are
/// Clarabel's always).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// Clarabel, except in ALADIN's local steps, which take the dense
    /// interior point (a sixth less controller time on `line-100`; the
    /// paper's ADMM, DecMPC and CMPC keep their results to the bit).
    #[default]
    Auto,
    /// Clarabel.
    Clarabel,
    /// The dense interior point of `qp::dense`, Clarabel for a QP it does
    /// not solve (an infeasible or degenerate one).
    Dense,
}

/// Settings of the SQP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SqpSettings {
    /// Iteration limit of the SQP.
    pub max_iterations: usize,
    /// Iteration limit of the interior-point method (its iterations are
    /// one Newton system each, cheaper than an SQP iteration's QP).
    pub interior_max_iterations: usize,
    /// Relative tolerance of the stopping rule.
    pub tolerance: f64,
    /// Sufficient-decrease constant of the line search.
    pub armijo: f64,
    /// Smallest step length tried.
    pub min_step: f64,
    /// The QP layout of the SQP.
    pub qp_layout: QpLayout,
    /// The condensed layout's QP solver.
    pub qp_solver: QpSolver,
    /// The method.
    pub method: NlpMethod,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 30,
            interior_max_iterations: 100,
            tolerance: 1e-6,
            armijo: 1e-4,
            min_step: 1e-6,
            qp_layout: QpLayout::Auto,
            qp_solver: QpSolver::Auto,
            method: NlpMethod::Auto,
        }
    }
}

/// The largest SQP iteration limit a setting may ask for.
pub const MAX_SQP_ITERATIONS: usize = 10_000;

impl SqpSettings {
    /// The settings with `solver` where the QP solver is left to `auto`:
    /// how a caller (ALADIN's local steps) chooses its own default.
    pub fn with_auto_qp_solver(&self, solver: QpSolver) -> SqpSettings {
        let qp_solver = match self.qp_solver {
            QpSolver::Auto => solver,
            chosen => chosen,
        };
        SqpSettings { qp_solver, ..*self }
    }

    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<(), ControllerError> {
        for (name, v) in [
            ("max_iterations", self.max_iterations),
            ("interior_max_iterations", self.interior_max_iterations),
        ] {
            if !(1..=MAX_SQP_ITERATIONS).contains(&v) {
                return Err(ControllerError::invalid(
                    name,
                    v,
                    format!("an integer from 1 to {MAX_SQP_ITERATIONS}"),
                ));
            }
        }
        for (name, v) in [
            ("tolerance", self.tolerance),
            ("armijo", self.armijo),
            ("min_step", self.min_step),
        ] {
            positive(name, v)?;
            if v >= 1.0 {
                return Err(ControllerError::invalid(name, v, "a number in (0, 1)"));
            }
        }
        Ok(())
    }
}

/// Why the SQP stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The stopping rule held: a feasible point with a zero or gainless QP
    /// step.
    Converged,
    /// The iteration limit was reached first (the last iterate is a
    /// feasible roll-out, usable but not certified).
    MaxIterations,
    /// No step length gave sufficient decrease of the merit function (the
    /// last accepted iterate is kept).
    LineSearchFailed,
    /// A QP subproblem failed; the iterate is the last good one.
    QpFailed(QpError),
}

impl Termination {
    /// Whether the stopping rule held.
    pub fn is_converged(&self) -> bool {
        *self == Termination::Converged
    }

    /// Whether the result may be used as a plan: every outcome but a failed
    /// QP leaves an iterate that the line search accepted.
    pub fn is_usable(&self) -> bool {
        !matches!(self, Termination::QpFailed(_))
    }

    /// The status as a number for diagnostics columns: 0 converged,
    /// 1 iteration limit, 2 line search failed, 3 QP failed.
    pub fn code(&self) -> f64 {
        match self {
            Termination::Converged => 0.0,
            Termination::MaxIterations => 1.0,
            Termination::LineSearchFailed => 2.0,
            Termination::QpFailed(_) => 3.0,
        }
    }
}

/// The SQP's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SqpResult {
    /// The last iterate.
    pub z: Vec<f64>,
    /// Why the SQP stopped.
    pub termination: Termination,
    /// SQP iterations done.
    pub iterations: usize,
    /// Clarabel iterations summed over the QPs.
    pub qp_iterations: u32,
    /// Cost at z.
    pub cost: f64,
    /// Size ‖Δ‖∞ of the last QP step (zero at a KKT point).
    pub stationarity: f64,
    /// Dynamics violation ‖r(z)‖∞.
    pub violation: f64,
    /// Multipliers of the dynamics at z.
    pub multipliers: Vec<f64>,
    /// Multipliers of the horizon's linear equalities at z.
    #[serde(default)]
    pub equality_multipliers: Vec<f64>,
}

impl SqpResult {
    /// Whether the plan may be used: a usable termination and finite values.
    pub fn is_usable(&self) -> bool {
        self.termination.is_usable() && self.z.iter().all(|v| v.is_finite())
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn one_norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).sum()
}

/// The QPs of one problem structure, kept across solves: the QP without the
/// states' bounds (rarely active) is tried first, the one with every bound
/// when the first one's plan leaves a state bound.
#[derive(Debug, Default)]
struct Qps<Q> {
    free: Q,
    bounded: Q,
}

/// An SQP solver that keeps its QPs (sparsity patterns and Clarabel
/// workspaces) across solves of problems of the same structure.
#[derive(Debug, Default)]
pub struct Sqp {
    condensed: Qps<condensed::Qp>,
    sparse: Qps<sparse::Qp>,
    /// The interior-point method's multipliers of the last solve (its warm
    /// start for the next, shifted problem).
    interior: super::interior::Memory,
}

/// The equalities the merit and the stopping rule count: those with a
/// term on a state (after a roll-out they may no longer hold), and those
/// on inputs alone that the start `z` breaks. The start is the initial
/// guess clamped into the bounds, and a clamp can break a balance of
/// inputs (a plan whose inflow was above the producer's limit: ṁ_F
/// clamped, its outflows not). Uncounted, such a row let the first QP's
/// step (which restores it, at a cost: a negative predicted decrease)
/// pass as "no gain", and the SQP stopped "converged" at the infeasible
/// start, round after round (the root of a generated street of 300 under
/// ALADIN). Counting only rows broken by more than 1e-3 (relative) was
/// tried: it left the mixed DESTEST day at 80 % of its steps within 1 %
/// of CMPC, against 98 % with every broken row counted.
fn watched_rows(horizon: &Horizon, z: &[f64], tolerance: f64) -> Vec<usize> {
    let nxs = horizon.steps * horizon.state_count();
    let all: Vec<usize> = (0..horizon.equalities.len()).collect();
    let violations = equality_violations(horizon, &all, z);
    all.into_iter()
        .zip(violations)
        .filter(|&(r, v)| {
            let row = &horizon.equalities[r];
            row.terms.iter().any(|(j, _)| *j < nxs) || v.abs() > tolerance * (1.0 + row.rhs.abs())
        })
        .map(|(r, _)| r)
        .collect()
}

/// The violations |a·z − b| of the equalities `rows`.
fn equality_violations(horizon: &Horizon, rows: &[usize], z: &[f64]) -> Vec<f64> {
    rows.iter()
        .map(|&r| {
            let row = &horizon.equalities[r];
            row.terms.iter().map(|(j, a)| a * z[*j]).sum::<f64>() - row.rhs
        })
        .collect()
}

impl Sqp {
    /// A solver with no QP built yet.
    pub fn new() -> Self {
        Sqp::default()
    }

    /// One QP at z̄: without the states' bounds first, with them if its plan
    /// leaves one.
    fn step(
        &mut self,
        sparse_layout: bool,
        horizon: &Horizon,
        dynamics: &dyn Dynamics,
        z: &[f64],
        multipliers: &[f64],
        settings: &SqpSettings,
    ) -> Result<QpSolution, QpError> {
        let tolerance = settings.tolerance;
        let dense = settings.qp_solver == QpSolver::Dense;
        let nxs = horizon.steps * dynamics.state_count();
        let lin = linearize(horizon, dynamics, z, Some(multipliers));
        let inside = |s: &QpSolution| {
            s.z[..nxs].iter().enumerate().all(|(i, v)| {
                let tol = tolerance * (1.0 + v.abs());
                *v >= horizon.lower[i] - tol && *v <= horizon.upper[i] + tol
            })
        };
        let inputs_only = |i: usize| i >= nxs;
        if sparse_layout {
            let qps = &mut self.sparse;
            let first = qps.free.solve(horizon, &lin, z, inputs_only)?;
            if inside(&first) {
                return Ok(first);
            }
            qps.bounded.solve(horizon, &lin, z, |_| true)
        } else {
            let jacobian = lin.jacobian_entries(horizon);
            let curvature = lin.curvature_entries();
            let qps = &mut self.condensed;
            // The free QP has no rows for the states' bounds: its horizon
            // is the same, its bound rows filtered.
            let linear = condensed::Linear {
                jacobian: &jacobian,
                residual: &lin.residual,
                curvature: &curvature,
                dense,
            };
            let first = qps.free.solve(horizon, &linear, z, inputs_only)?;
            if inside(&first) {
                return Ok(first);
            }
            qps.bounded.solve(horizon, &linear, z, |_| true)
        }
    }

    /// Solves the horizon NLP from the initial guess `z0`.
    pub fn solve(
        &mut self,
        horizon: &Horizon,
        dynamics: &dyn Dynamics,
        z0: &[f64],
        settings: &SqpSettings,
    ) -> SqpResult {
        let n = horizon.variable_count();
        let blocks = dynamics.blocks();
        let interior = match settings.method {
            NlpMethod::Auto => blocks.len() > 1,
            NlpMethod::Sqp => false,
            NlpMethod::InteriorPoint => true,
        };
        if interior {
            if let Ok(result) =
                super::interior::solve(horizon, dynamics, z0, settings, &mut self.interior)
            {
                return result;
            }
        }
        let sparse_layout = match settings.qp_layout {
            QpLayout::Auto => blocks.len() > 1,
            QpLayout::Condensed => false,
            QpLayout::Sparse => true,
        };
        // Start inside the bounds and on the dynamics.
        let mut z: Vec<f64> = (0..n)
            .map(|i| {
                z0.get(i)
                    .copied()
                    .unwrap_or(0.0)
                    .clamp(horizon.lower[i], horizon.upper[i])
            })
            .collect();
        roll_out(horizon, dynamics, &blocks, &mut z);
        let watched = watched_rows(horizon, &z, settings.tolerance);
        let mut grad = vec![0.0; n];
        let mut penalty = 0.0f64;
        let mut qp_iterations = 0;
        let mut multipliers = vec![0.0; horizon.steps * dynamics.state_count()];
        let mut equality_multipliers = vec![0.0; horizon.equalities.len()];
        let scale_r = 1.0 + inf_norm(&horizon.initial_state);
        let mut step_norm = f64::INFINITY;
        let mut termination = Termination::MaxIterations;
        let mut iterations = 0;
        while iterations < settings.max_iterations {
            if crate::stop::requested() {
                termination = Termination::QpFailed(QpError::Stopped);
                break;
            }
            iterations += 1;
            let solution =
                match self.step(sparse_layout, horizon, dynamics, &z, &multipliers, settings) {
                    Ok(s) => s,
                    Err(e) => {
                        termination = Termination::QpFailed(e);
                        break;
                    }
                };
            qp_iterations += solution.iterations;
            let r = residual(horizon, dynamics, &z);
            let coupling = equality_violations(horizon, &watched, &z);
            multipliers = solution.dynamics_duals.clone();
            equality_multipliers = solution.equality_duals.clone();
            let step: Vec<f64> = solution.z.iter().zip(&z).map(|(a, b)| a - b).collect();
            step_norm = inf_norm(&step);
            // A zero step certifies a KKT point: the QP at z̄ is stationary
            // at z̄ with its multipliers. So does a step the model says
            // gains nothing (a direction the cost is flat in).
            let feasible = inf_norm(&r) <= settings.tolerance * scale_r
                && watched.iter().zip(&coupling).all(|(&row, v)| {
                    v.abs() <= settings.tolerance * (1.0 + horizon.equalities[row].rhs.abs())
                })
                && within_bounds(horizon, &z, settings.tolerance);
            let no_gain = solution.predicted_decrease
                <= settings.tolerance * settings.tolerance * (1.0 + horizon.cost(&z).abs());
            if feasible && (step_norm <= settings.tolerance * (1.0 + inf_norm(&z)) || no_gain) {
                termination = Termination::Converged;
                break;
            }
            let watched_duals: Vec<f64> = watched
                .iter()
                .map(|&row| solution.equality_duals[row])
                .collect();
            penalty = penalty
                .max(2.0 * inf_norm(&solution.dynamics_duals) + 1.0)
                .max(2.0 * inf_norm(&watched_duals) + 1.0);
            let merit = |v: &[f64]| {
                horizon.cost(v)
                    + penalty
                        * (one_norm(&residual(horizon, dynamics, v))
                            + one_norm(&equality_violations(horizon, &watched, v))
                            + outside_bounds(horizon, v))
            };
            horizon.cost_gradient(&z, &mut grad);
            let slope: f64 = grad.iter().zip(&step).map(|(g, d)| g * d).sum::<f64>()
                - penalty * (one_norm(&r) + one_norm(&coupling) + outside_bounds(horizon, &z));
            let merit0 = merit(&z);
            let mut alpha = 1.0;
            let mut trial: Vec<f64>;
            loop {
                trial = z.iter().zip(&step).map(|(v, d)| v + alpha * d).collect();
                // Back onto the dynamics: the states follow the trial inputs.
                roll_out(horizon, dynamics, &blocks, &mut trial);
                // The last term forgives round-off in the merit's evaluation.
                let forgiven = 1e-12 * merit0.abs();
                if merit(&trial) <= merit0 + settings.armijo * alpha * slope.min(0.0) + forgiven {
                    break;
                }
                alpha *= 0.5;
                if alpha < settings.min_step {
                    break;
                }
            }
            if alpha < settings.min_step {
                termination = Termination::LineSearchFailed;
                break;
            }
            z = trial;
        }
        let violation = inf_norm(&residual(horizon, dynamics, &z));
        SqpResult {
            cost: horizon.cost(&z),
            z,
            termination,
            iterations,
            qp_iterations,
            stationarity: step_norm,
            violation,
            multipliers,
            equality_multipliers,
        }
    }
}

/// How far `z` is outside each of the horizon's bounds, with the bound:
/// (excess ≥ 0, bound).
fn bound_excess<'a>(horizon: &'a Horizon, z: &'a [f64]) -> impl Iterator<Item = (f64, f64)> + 'a {
    z.iter()
        .zip(horizon.lower.iter().zip(&horizon.upper))
        .flat_map(|(v, (lo, hi))| [((lo - v).max(0.0), *lo), ((v - hi).max(0.0), *hi)])
}

/// How far `z` is outside each of the horizon's linear inequalities, with
/// its right-hand side: (excess ≥ 0, rhs).
fn row_excess<'a>(horizon: &'a Horizon, z: &'a [f64]) -> impl Iterator<Item = (f64, f64)> + 'a {
    horizon.inequalities.iter().map(|row| {
        let value: f64 = row.terms.iter().map(|(j, a)| a * z[*j]).sum();
        ((value - row.rhs).max(0.0), row.rhs)
    })
}

/// How far `z` is outside the horizon's bounds and linear inequalities,
/// summed (ℓ1); the QP step keeps them, so the merit counts them like the
/// dynamics' residual.
fn outside_bounds(horizon: &Horizon, z: &[f64]) -> f64 {
    bound_excess(horizon, z).map(|(e, _)| e).sum::<f64>()
        + row_excess(horizon, z).map(|(e, _)| e).sum::<f64>()
}

/// Whether `z` keeps the horizon's bounds and linear inequalities, each
/// within `tol` (1 + |bound|): a start outside them is not a KKT point
/// however little the QP step predicts to gain.
fn within_bounds(horizon: &Horizon, z: &[f64], tol: f64) -> bool {
    bound_excess(horizon, z)
        .chain(row_excess(horizon, z))
        .all(|(e, bound)| e <= tol * (1.0 + bound.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmpc::problem::LinearRow;
    use crate::nmpc::FirstOrder;

    #[test]
    fn a_start_whose_clamp_breaks_a_balance_of_inputs_is_not_taken_for_a_solution() {
        // ẋ = u₀ − x, with u₀ = u₁ (a balance of inputs alone), u₀ ≤ 1 and
        // u₁ drawn to 5.
        let steps = 2;
        let mut h = Horizon::new(steps, 1.0, 1, 2, vec![0.0]);
        for k in 0..steps {
            let (u0, u1) = (steps + 2 * k, steps + 2 * k + 1);
            h.upper[u0] = 1.0;
            h.weights[u1] = 1.0;
            h.references[u1] = 5.0;
            h.equalities.push(LinearRow {
                terms: vec![(u0, 1.0), (u1, -1.0)],
                rhs: 0.0,
            });
        }
        // The guess keeps the balance at u = 3; clamped, u₀ = 1 and u₁ = 3
        // do not. Restoring it costs: the first QP predicts an increase.
        let z0 = [0.0, 0.0, 3.0, 3.0, 3.0, 3.0];
        let result = Sqp::new().solve(&h, &FirstOrder { inputs: 2 }, &z0, &SqpSettings::default());
        assert_eq!(result.termination, Termination::Converged);
        for k in 0..steps {
            let (u0, u1) = (result.z[steps + 2 * k], result.z[steps + 2 * k + 1]);
            assert!(
                (u0 - 1.0).abs() < 1e-6 && (u1 - 1.0).abs() < 1e-6,
                "u = {u0}, {u1}"
            );
        }
    }

    #[test]
    fn a_caller_chooses_the_qp_solver_only_where_the_settings_leave_it_to_auto() {
        let auto = SqpSettings::default();
        assert_eq!(auto.qp_solver, QpSolver::Auto);
        let dense = auto.with_auto_qp_solver(QpSolver::Dense);
        assert_eq!(
            dense,
            SqpSettings {
                qp_solver: QpSolver::Dense,
                ..auto
            }
        );
        let clarabel = SqpSettings {
            qp_solver: QpSolver::Clarabel,
            ..auto
        };
        assert_eq!(clarabel.with_auto_qp_solver(QpSolver::Dense), clarabel);
        let parsed: SqpSettings =
            serde_json::from_str(r#"{"qp_solver": "dense"}"#).expect("parses");
        assert_eq!(parsed.qp_solver, QpSolver::Dense);
        assert!(serde_json::from_str::<SqpSettings>(r#"{"qp_solver": "fast"}"#).is_err());
    }
}
