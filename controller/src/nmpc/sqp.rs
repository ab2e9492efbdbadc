//! Sequential quadratic programming for the horizon NLP (SPEC §3.1).
//!
//! Each iteration linearizes the dynamics at the iterate z̄ with exact
//! Jacobians (differences of the multi-affine model at unit steps), solves
//! the QP of [`super::qp`] on Clarabel for a full step Δ = z_QP − z̄ with
//! multipliers y, and globalizes with a backtracking (Armijo) line search on
//! the ℓ1 merit function φ(z) = cost(z) + μ ‖r(z)‖₁, μ ≥ 2 ‖y‖∞. The cost
//! Hessian (exact, constant) is the QP's Hessian, so every QP is convex.
//!
//! Stopping rule (KKT): at the new iterate, with the QP's multipliers,
//! ‖∇cost + Jᵀ y_dyn + Aᵀ y_other‖∞ ≤ tol · (1 + ‖∇cost‖∞) and
//! ‖r‖∞ ≤ tol · (1 + ‖x_0‖∞).

use serde::{Deserialize, Serialize};

use super::problem::{Discretization, Dynamics, Horizon};
use super::qp::{Qp, QpError};

/// Settings of the SQP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SqpSettings {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Relative KKT tolerance.
    pub tolerance: f64,
    /// Sufficient-decrease constant of the line search.
    pub armijo: f64,
    /// Smallest step length tried.
    pub min_step: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 30,
            tolerance: 1e-6,
            armijo: 1e-4,
            min_step: 1e-6,
        }
    }
}

impl SqpSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_iterations == 0 {
            return Err("max_iterations = 0: expected at least 1".to_owned());
        }
        for (name, v) in [
            ("tolerance", self.tolerance),
            ("armijo", self.armijo),
            ("min_step", self.min_step),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(format!("{name} = {v}: expected a number in (0, 1)"));
            }
        }
        Ok(())
    }
}

/// Why the SQP stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The KKT tolerance was met.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
    /// No step length gave sufficient decrease of the merit function.
    LineSearchFailed,
    /// The QP subproblem failed.
    QpFailed(String),
}

impl Termination {
    /// Whether the result may be used (converged, or stopped at the
    /// iteration limit at a feasible point).
    pub fn is_converged(&self) -> bool {
        *self == Termination::Converged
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
}

/// The linearized dynamics: residual, Jacobian in a fixed pattern, and the
/// convexified curvature of yᵀ r for given multipliers y.
#[derive(Debug, Clone)]
pub(crate) struct Linearization {
    pub residual: Vec<f64>,
    pub pattern: Vec<(usize, usize)>,
    pub values: Vec<f64>,
    /// Strictly upper-triangular pairs of the curvature.
    pub hessian_pattern: Vec<(usize, usize)>,
    /// Curvature: n diagonal values (zero), then one per `hessian_pattern`
    /// pair.
    pub curvature: Vec<f64>,
}

/// One evaluation point of the model within an interval: the global
/// indices of its variables (None: a measured, fixed state) and values.
struct Point<'a> {
    k: usize,
    x: &'a [f64],
    u: &'a [f64],
    x_index: Vec<Option<usize>>,
    u_index: Vec<usize>,
}

/// f at `p`, its first derivatives (columns: states then inputs) and its
/// second derivatives for every pair of variables, all exact for a
/// multi-affine model: differences at unit steps.
struct Derivatives {
    f: Vec<f64>,
    first: Vec<Vec<f64>>,
    /// ((local a, local b), ∂²f/∂a∂b) for a < b.
    second: Vec<((usize, usize), Vec<f64>)>,
}

fn derivatives(dynamics: &dyn Dynamics, p: &Point<'_>, with_second: bool) -> Derivatives {
    let nx = p.x.len();
    let mut v: Vec<f64> = p.x.iter().chain(p.u).copied().collect();
    let m = v.len();
    let eval = |v: &[f64]| {
        let mut out = vec![0.0; nx];
        dynamics.rate(p.k, &v[..nx], &v[nx..], &mut out);
        out
    };
    let f = eval(&v);
    let mut shifted = Vec::with_capacity(m);
    for a in 0..m {
        v[a] += 1.0;
        shifted.push(eval(&v));
        v[a] -= 1.0;
    }
    let first = shifted
        .iter()
        .map(|fa| fa.iter().zip(&f).map(|(x, y)| x - y).collect())
        .collect();
    let mut second = Vec::new();
    if with_second {
        for a in 0..m {
            for b in a + 1..m {
                v[a] += 1.0;
                v[b] += 1.0;
                let fab = eval(&v);
                v[a] -= 1.0;
                v[b] -= 1.0;
                let d: Vec<f64> = (0..nx)
                    .map(|i| fab[i] - shifted[a][i] - shifted[b][i] + f[i])
                    .collect();
                second.push(((a, b), d));
            }
        }
    }
    Derivatives { f, first, second }
}

/// Residual r(z) and its exact Jacobian (dense blocks per interval, a
/// pattern that depends only on the sizes), and with multipliers `y` the
/// exact curvature Σ y_i ∇²r_i of the constraints (zero on the diagonal:
/// the model is multi-affine).
pub(crate) fn linearize(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    z: &[f64],
    y: Option<&[f64]>,
) -> Linearization {
    let nx = dynamics.state_count();
    let nu = dynamics.input_count();
    let n = horizon.variable_count();
    let ts = horizon.sample_time_s;
    let trapezoidal = horizon.discretization == Discretization::Trapezoidal;
    let factor = if trapezoidal { 0.5 * ts } else { ts };
    let mut residual = vec![0.0; horizon.steps * nx];
    let mut pattern = Vec::new();
    let mut values = Vec::new();
    let mut pairs: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
    for k in 0..horizon.steps {
        let next_at = horizon.state(k + 1, 0);
        let u_at = horizon.input(k, 0);
        let u = &z[u_at..u_at + nu];
        let u_index: Vec<usize> = (u_at..u_at + nu).collect();
        let next = Point {
            k,
            x: &z[next_at..next_at + nx],
            u,
            x_index: (next_at..next_at + nx).map(Some).collect(),
            u_index: u_index.clone(),
        };
        let prev = if k == 0 {
            Point {
                k,
                x: &horizon.initial_state,
                u,
                x_index: vec![None; nx],
                u_index,
            }
        } else {
            let at = horizon.state(k, 0);
            Point {
                k,
                x: &z[at..at + nx],
                u,
                x_index: (at..at + nx).map(Some).collect(),
                u_index,
            }
        };
        let mut points = vec![(&next, derivatives(dynamics, &next, y.is_some()))];
        if trapezoidal {
            points.push((&prev, derivatives(dynamics, &prev, y.is_some())));
        }
        // Residual and Jacobian rows of interval k.
        for i in 0..nx {
            let row = k * nx + i;
            let rate: f64 = points.iter().map(|(_, d)| d.f[i]).sum();
            residual[row] = next.x[i] - prev.x[i] - factor * rate;
            for j in 0..nx {
                pattern.push((row, next_at + j));
                let identity = if i == j { 1.0 } else { 0.0 };
                values.push(identity - factor * points[0].1.first[j][i]);
            }
            if k > 0 {
                for j in 0..nx {
                    pattern.push((row, horizon.state(k, j)));
                    let identity = if i == j { 1.0 } else { 0.0 };
                    let curvature = if trapezoidal {
                        factor * points[1].1.first[j][i]
                    } else {
                        0.0
                    };
                    values.push(-identity - curvature);
                }
            }
            for j in 0..nu {
                pattern.push((row, u_at + j));
                let d: f64 = points.iter().map(|(_, d)| d.first[nx + j][i]).sum();
                values.push(-factor * d);
            }
        }
        // Curvature of y_kᵀ r_k: r_k = … − factor f, so −factor Σ_i y_i ∇²f_i.
        for (point, d) in &points {
            let global = |local: usize| {
                if local < nx {
                    point.x_index[local]
                } else {
                    Some(point.u_index[local - nx])
                }
            };
            for ((a, b), d2) in &d.second {
                let (Some(ga), Some(gb)) = (global(*a), global(*b)) else {
                    continue;
                };
                let h: f64 = match y {
                    Some(y) => -factor * (0..nx).map(|i| y[k * nx + i] * d2[i]).sum::<f64>(),
                    None => 0.0,
                };
                *pairs.entry((ga.min(gb), ga.max(gb))).or_insert(0.0) += h;
            }
        }
    }
    let mut curvature = vec![0.0; n];
    let mut hessian_pattern = Vec::with_capacity(pairs.len());
    for ((a, b), h) in pairs {
        hessian_pattern.push((a, b));
        curvature.push(h);
    }
    Linearization {
        residual,
        pattern,
        values,
        hessian_pattern,
        curvature,
    }
}

/// Makes `z`'s states consistent with its inputs: x_{k+1} solves
/// r_k(x_{k+1}) = 0 given x_k and u_k (Newton; exact in one step since the
/// residual is affine in x_{k+1} for fixed inputs).
fn roll_out(horizon: &Horizon, dynamics: &dyn Dynamics, z: &mut [f64]) {
    let nx = dynamics.state_count();
    let nu = dynamics.input_count();
    let ts = horizon.sample_time_s;
    let trapezoidal = horizon.discretization == Discretization::Trapezoidal;
    let factor = if trapezoidal { 0.5 * ts } else { ts };
    let mut f_prev = vec![0.0; nx];
    for k in 0..horizon.steps {
        let u_at = horizon.input(k, 0);
        let u: Vec<f64> = z[u_at..u_at + nu].to_vec();
        let prev: Vec<f64> = if k == 0 {
            horizon.initial_state.clone()
        } else {
            let at = horizon.state(k, 0);
            z[at..at + nx].to_vec()
        };
        if trapezoidal {
            dynamics.rate(k, &prev, &u, &mut f_prev);
        }
        let at = horizon.state(k + 1, 0);
        for _ in 0..2 {
            let x: Vec<f64> = z[at..at + nx].to_vec();
            let point = Point {
                k,
                x: &x,
                u: &u,
                x_index: vec![None; nx],
                u_index: vec![],
            };
            let d = derivatives(dynamics, &point, false);
            let jac = nalgebra::DMatrix::from_fn(nx, nx, |i, j| {
                (if i == j { 1.0 } else { 0.0 }) - factor * d.first[j][i]
            });
            let r = nalgebra::DVector::from_fn(nx, |i, _| {
                let rate = d.f[i] + if trapezoidal { f_prev[i] } else { 0.0 };
                x[i] - prev[i] - factor * rate
            });
            let Some(delta) = jac.lu().solve(&r) else {
                return;
            };
            if delta.iter().any(|v| !v.is_finite()) {
                return;
            }
            for i in 0..nx {
                z[at + i] = x[i] - delta[i];
            }
        }
    }
}

/// The dynamics residual r(z) alone.
pub(crate) fn residual(horizon: &Horizon, dynamics: &dyn Dynamics, z: &[f64]) -> Vec<f64> {
    let nx = dynamics.state_count();
    let nu = dynamics.input_count();
    let ts = horizon.sample_time_s;
    let trapezoidal = horizon.discretization == Discretization::Trapezoidal;
    let mut r = vec![0.0; horizon.steps * nx];
    let mut f_next = vec![0.0; nx];
    let mut f_prev = vec![0.0; nx];
    for k in 0..horizon.steps {
        let next = &z[horizon.state(k + 1, 0)..horizon.state(k + 1, 0) + nx];
        let prev: &[f64] = if k == 0 {
            &horizon.initial_state
        } else {
            &z[horizon.state(k, 0)..horizon.state(k, 0) + nx]
        };
        let u = &z[horizon.input(k, 0)..horizon.input(k, 0) + nu];
        dynamics.rate(k, next, u, &mut f_next);
        if trapezoidal {
            dynamics.rate(k, prev, u, &mut f_prev);
        }
        for i in 0..nx {
            r[k * nx + i] = if trapezoidal {
                next[i] - prev[i] - 0.5 * ts * (f_next[i] + f_prev[i])
            } else {
                next[i] - prev[i] - ts * f_next[i]
            };
        }
    }
    r
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn one_norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).sum()
}

/// An SQP solver that keeps its QP (sparsity pattern and Clarabel
/// workspace) across solves of problems of the same structure.
#[derive(Debug, Default)]
pub struct Sqp {
    /// The QP without the states' bounds (rarely active; each is a dense
    /// row once condensed), tried first.
    qp: Option<Qp>,
    /// The QP with every bound, used when the first one's plan leaves a
    /// state bound.
    qp_bounded: Option<Qp>,
}

impl Sqp {
    /// A solver with no QP built yet.
    pub fn new() -> Self {
        Sqp::default()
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
        // Start inside the bounds and on the dynamics.
        let mut z: Vec<f64> = (0..n)
            .map(|i| {
                z0.get(i)
                    .copied()
                    .unwrap_or(0.0)
                    .clamp(horizon.lower[i], horizon.upper[i])
            })
            .collect();
        roll_out(horizon, dynamics, &mut z);
        let mut grad = vec![0.0; n];
        let mut penalty = 0.0f64;
        let mut qp_iterations = 0;
        let mut multipliers = vec![0.0; horizon.steps * dynamics.state_count()];
        let scale_r = 1.0 + inf_norm(&horizon.initial_state);
        let mut step_norm = f64::INFINITY;
        let mut termination = Termination::MaxIterations;
        let mut iterations = 0;
        let qp = self.qp.get_or_insert_with(Qp::new);
        let qp_bounded = self.qp_bounded.get_or_insert_with(Qp::new);
        let nxs = horizon.steps * dynamics.state_count();
        let mut free_states = horizon.clone();
        for i in 0..nxs {
            free_states.lower[i] = f64::NEG_INFINITY;
            free_states.upper[i] = f64::INFINITY;
        }
        let slack = |i: usize, v: f64| {
            let tol = settings.tolerance * (1.0 + v.abs());
            v >= horizon.lower[i] - tol && v <= horizon.upper[i] + tol
        };
        while iterations < settings.max_iterations {
            iterations += 1;
            let lin = linearize(horizon, dynamics, &z, Some(&multipliers));
            let jacobian: Vec<((usize, usize), f64)> = lin
                .pattern
                .iter()
                .copied()
                .zip(lin.values.iter().copied())
                .collect();
            let curvature: Vec<((usize, usize), f64)> = lin
                .hessian_pattern
                .iter()
                .copied()
                .zip(lin.curvature[n..].iter().copied())
                .collect();
            let solution = match qp
                .solve(&free_states, &jacobian, &lin.residual, &curvature, &z)
                .and_then(|s| {
                    if s.z[..nxs].iter().enumerate().all(|(i, v)| slack(i, *v)) {
                        Ok(s)
                    } else {
                        qp_bounded.solve(horizon, &jacobian, &lin.residual, &curvature, &z)
                    }
                }) {
                Ok(s) => s,
                Err(QpError(why)) => {
                    termination = Termination::QpFailed(why);
                    break;
                }
            };
            qp_iterations += solution.iterations;
            multipliers = solution.dynamics_duals.clone();
            let step: Vec<f64> = solution.z.iter().zip(&z).map(|(a, b)| a - b).collect();
            step_norm = inf_norm(&step);
            // A zero step certifies a KKT point: the QP at z̄ is stationary
            // at z̄ with its multipliers. So does a step the model says
            // gains nothing (a direction the cost is flat in).
            let feasible = inf_norm(&lin.residual) <= settings.tolerance * scale_r;
            let no_gain = solution.predicted_decrease
                <= settings.tolerance * settings.tolerance * (1.0 + horizon.cost(&z).abs());
            if feasible && (step_norm <= settings.tolerance * (1.0 + inf_norm(&z)) || no_gain) {
                termination = Termination::Converged;
                break;
            }
            penalty = penalty.max(2.0 * inf_norm(&solution.dynamics_duals) + 1.0);
            let merit =
                |v: &[f64]| horizon.cost(v) + penalty * one_norm(&residual(horizon, dynamics, v));
            horizon.cost_gradient(&z, &mut grad);
            let slope: f64 = grad.iter().zip(&step).map(|(g, d)| g * d).sum::<f64>()
                - penalty * one_norm(&lin.residual);
            let merit0 = merit(&z);
            let mut alpha = 1.0;
            let mut trial: Vec<f64>;
            loop {
                trial = z.iter().zip(&step).map(|(v, d)| v + alpha * d).collect();
                // Back onto the dynamics: the states follow the trial inputs.
                roll_out(horizon, dynamics, &mut trial);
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
        }
    }
}
