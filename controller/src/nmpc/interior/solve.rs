//! The iteration: the start inside the bounds, the KKT error and the
//! barrier update, the Newton system with its inertia correction, and the
//! filter line search with second-order corrections.

use nalgebra::DVector;

use super::direction::{Direction, StepContext};
use super::filter::{Filter, DELTA_SWITCH, ETA_PHI, GAMMA_PHI, GAMMA_THETA, S_PHI, S_THETA};
use super::iterate::{evaluate, Duals, Point};
use super::memory::Memory;
use super::reduced::{
    dynamics_multipliers, model_at, reduced_gradient, reduced_hessians, rows_transpose,
};
use super::structure::{Slot, Structure};
use super::tree;
use super::Unsupported;
use crate::nmpc::linearization::{residual, roll_out};
use crate::nmpc::problem::{Dynamics, Horizon};
use crate::nmpc::sqp::{SqpResult, SqpSettings, Termination};
use crate::nmpc::QpError;

/// Fraction-to-the-boundary factor's floor τ_min.
const TAU_MIN: f64 = 0.99;
/// Barrier reduction factor κ_μ and exponent θ_μ.
const KAPPA_MU: f64 = 0.2;
const THETA_MU: f64 = 1.5;
/// The barrier problem counts as solved at an error ≤ κ_ε μ.
const KAPPA_EPSILON: f64 = 10.0;
/// Initial barrier parameter (scaled units), cold and warm (multipliers
/// from the last solve).
const MU_INIT: f64 = 1e-1;
const MU_WARM: f64 = 1e-3;
/// Slack of a start at a bound: at least this fraction of max(1, |bound|).
const BOUND_PUSH: f64 = 1e-2;
/// The rows' regularization δ_c (scaled units).
const DELTA_C: f64 = 1e-9;

fn inf_norm<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Solves the horizon NLP of a multi-block model from `z0`; Err if the
/// problem does not fit the method.
pub(crate) fn solve(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    z0: &[f64],
    settings: &SqpSettings,
    memory: &mut Memory,
) -> Result<SqpResult, Unsupported> {
    let st = Structure::new(horizon, dynamics)?;
    let blocks = dynamics.blocks();
    let n = horizon.variable_count();
    // Start inside the bounds (pushed off them) and on the dynamics.
    let mut z: Vec<f64> = (0..n).map(|i| z0.get(i).copied().unwrap_or(0.0)).collect();
    for (g, v) in z.iter_mut().enumerate() {
        if let Slot::Input { .. } = st.slots[g] {
            // IPOPT's push: κ max(1, |bound|), at most κ of the width.
            let (lo, hi) = (st.lower[g], st.upper[g]);
            let width = BOUND_PUSH * (hi - lo);
            if lo.is_finite() {
                *v = v.max(lo + (BOUND_PUSH * lo.abs().max(1.0)).min(width));
            }
            if hi.is_finite() {
                *v = v.min(hi - (BOUND_PUSH * hi.abs().max(1.0)).min(width));
            }
        }
    }
    roll_out(horizon, dynamics, &blocks, &mut z);
    // The inequalities' slacks start at what the rows leave, at least a
    // push off zero.
    let s0: Vec<f64> = st
        .inequalities
        .iter()
        .map(|q| q.room(&z).max(BOUND_PUSH * q.rhs.abs().max(1.0)))
        .collect();
    let mut grad0 = vec![0.0; n];
    horizon.cost_gradient(&z, &mut grad0);
    let scale = (100.0 / inf_norm(&grad0).max(1e-300)).min(1.0);
    let mut point = evaluate(horizon, &st, scale, z, s0);
    let warm = memory.recall(horizon, &st, scale);
    let mut mu = match &warm {
        Some(_) => MU_WARM,
        None => MU_INIT,
    };
    let mut duals = match warm {
        Some(d) => d,
        None => Duals {
            lambda: vec![0.0; horizon.equalities.len()],
            bound: st.bounds.iter().map(|b| mu / b.slack(&point.z)).collect(),
            ineq: point.s.iter().map(|s| mu / s).collect(),
        },
    };
    // Warm duals no smaller than the barrier asks at the start's slacks.
    for (z, b) in duals.bound.iter_mut().zip(&st.bounds) {
        *z = z.max(mu / b.slack(&point.z));
    }
    for (z, s) in duals.ineq.iter_mut().zip(&point.s) {
        *z = z.max(mu / s);
    }
    let mut delta_w_last = 0.0f64;
    let mut delta_w_last_used = false;
    // A proximal term that shortens steps the merit keeps cutting (a
    // Levenberg–Marquardt trust region on flat, strongly nonlinear
    // directions), relative to the Hessian's diagonal.
    let mut prox = 0.0f64;
    let mut filter = Filter::new(point.infeasibility());
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    let mut factorizations = 0u32;
    let mut step_norm = f64::INFINITY;
    let mut y = vec![0.0; horizon.steps * horizon.state_count()];
    let tol = settings.tolerance;
    while iterations < settings.interior_max_iterations {
        if crate::stop::requested() {
            termination = Termination::QpFailed(QpError::Stopped);
            break;
        }
        iterations += 1;
        let Some(mut m) = model_at(horizon, dynamics, &st, scale, &point.z) else {
            termination = Termination::QpFailed(QpError::SingularDynamics);
            break;
        };
        y = dynamics_multipliers(horizon, &st, &m, &duals.lambda);
        m.lin.weight(&y, horizon.state_count());
        let w = reduced_hessians(horizon, &st, &m, scale);
        let g_red = reduced_gradient(&st, &m);
        let et_lambda = rows_transpose(&st, &m.rows, &duals.lambda);
        // Residuals of the KKT conditions (μ = 0 and μ), per block.
        let mut dual = Vec::with_capacity(blocks.len());
        for b in 0..blocks.len() {
            dual.push(&g_red[b] + &et_lambda[b]);
        }
        for (bd, zb) in st.bounds.iter().zip(&duals.bound) {
            dual[bd.block][bd.local] -= bd.sign() * zb;
        }
        for (q, zq) in st.inequalities.iter().zip(&duals.ineq) {
            for (_, l, a) in &q.terms {
                dual[q.block][*l] += a * zq;
            }
        }
        let slacks_b: Vec<f64> = st.bounds.iter().map(|b| b.slack(&point.z)).collect();
        let slacks_q: Vec<f64> = point.s.clone();
        let compl = |mu: f64| {
            slacks_b
                .iter()
                .zip(&duals.bound)
                .chain(slacks_q.iter().zip(&duals.ineq))
                .fold(0.0f64, |acc, (s, z)| acc.max((s * z - mu).abs()))
        };
        let multipliers = duals.lambda.len() + duals.bound.len() + duals.ineq.len();
        let s_d = ((inf_norm(&duals.lambda) + inf_norm(&duals.bound) + inf_norm(&duals.ineq))
            .max(0.0)
            / 3.0)
            .max(100.0)
            / 100.0;
        let dual_inf = dual.iter().map(|d| inf_norm(d.iter())).fold(0.0, f64::max);
        let primal_inf = inf_norm(&point.c).max(inf_norm(&point.r));
        let error = |mu: f64| (dual_inf / s_d).max(primal_inf).max(compl(mu) / s_d);
        let _ = multipliers;
        if error(0.0) <= tol {
            termination = Termination::Converged;
            break;
        }
        while error(mu) <= KAPPA_EPSILON * mu && mu > tol / 10.0 {
            mu = (tol / 10.0).max((KAPPA_MU * mu).min(mu.powf(THETA_MU)));
            // A new barrier problem: a new filter.
            filter.entries.clear();
        }
        // The Newton system: A_b = W_b + Σ_b + δ_w I; right-hand sides.
        let mut a0 = w;
        let mut rhs_u: Vec<DVector<f64>> = (0..blocks.len())
            .map(|b| -(&g_red[b] + &et_lambda[b]))
            .collect();
        for ((bd, zb), s) in st.bounds.iter().zip(&duals.bound).zip(&slacks_b) {
            a0[bd.block].add_symmetric(bd.local, bd.local, zb / s);
            // −∇(−μ ln s) = μ/s · ∂s/∂u.
            rhs_u[bd.block][bd.local] += mu / s * bd.sign();
        }
        for (((q, zq), s), r) in st
            .inequalities
            .iter()
            .zip(&duals.ineq)
            .zip(&slacks_q)
            .zip(&point.r)
        {
            // The slack and the row's multiplier eliminated: a (μ/s + (z/s) r).
            let push = mu / s + zq / s * r;
            for (_, la, aa) in &q.terms {
                rhs_u[q.block][*la] -= push * aa;
            }
            let row: Vec<(usize, f64)> = q.terms.iter().map(|(_, l, a)| (*l, *a)).collect();
            a0[q.block].add_row_curvature(zq / s, &row);
        }
        let rhs_l: Vec<f64> = point.c.iter().map(|c| -c).collect();
        // After a perturbed iteration, start from a third of the last
        // perturbation (IPOPT's κ⁻) instead of trying none first.
        let row_delta = vec![DELTA_C; m.rows.len()];
        let mut delta_w = if delta_w_last_used {
            (delta_w_last / 3.0).max(1e-20)
        } else {
            0.0
        };
        let factor = loop {
            let a: Vec<tree::BlockMatrix> = a0.iter().map(|ab| ab.shifted(delta_w, prox)).collect();
            factorizations += 1;
            match tree::factor(&st.tree, a, &m.rows, &row_delta) {
                Ok(f) => break Some(f),
                Err(_) => {
                    delta_w = if delta_w == 0.0 {
                        if delta_w_last == 0.0 {
                            1e-4
                        } else {
                            (delta_w_last / 3.0).max(1e-20)
                        }
                    } else if delta_w_last == 0.0 {
                        delta_w * 100.0
                    } else {
                        delta_w * 8.0
                    };
                    if delta_w > 1e40 {
                        break None;
                    }
                }
            }
        };
        let Some(factor) = factor else {
            termination = Termination::QpFailed(QpError::Numerical);
            break;
        };
        if delta_w > 0.0 {
            delta_w_last = delta_w;
        }
        delta_w_last_used = delta_w > 0.0;
        let tau = TAU_MIN.max(1.0 - mu);
        let ctx = StepContext {
            st: &st,
            point: &point,
            duals: &duals,
            slacks_b: &slacks_b,
            slacks_q: &slacks_q,
            mu,
            tau,
            n,
        };
        let dir = ctx.direction(factor.solve(&st.tree, &rhs_u, &rhs_l), &point.r);
        // The filter line search of Wächter & Biegler (2006) on the barrier
        // objective φ and the infeasibility θ.
        let barrier = |p: &Point| {
            let lb: f64 = st.bounds.iter().map(|b| b.slack(&p.z).ln()).sum();
            let lq: f64 = p.s.iter().map(|s| s.ln()).sum();
            p.cost - mu * (lb + lq)
        };
        let phi0 = barrier(&point);
        let theta0 = point.infeasibility();
        // ∇φᵀd: the slope of the barrier objective alone.
        let grad_phi_d = ctx.slope(&dir, &g_red, 0.0);
        let trial = |d: &Direction, alpha: f64| {
            let mut z: Vec<f64> = point
                .z
                .iter()
                .zip(&d.dz)
                .map(|(v, dv)| v + alpha * dv)
                .collect();
            roll_out(horizon, dynamics, &blocks, &mut z);
            let s: Vec<f64> = point
                .s
                .iter()
                .zip(&d.rate_q)
                .map(|(s, dv)| s + alpha * dv)
                .collect();
            let p = evaluate(horizon, &st, scale, z, s);
            let inside =
                st.bounds.iter().all(|b| b.slack(&p.z) > 0.0) && p.s.iter().all(|s| *s > 0.0);
            (p, inside)
        };
        // (acceptable, f-type step) for a trial at step length α.
        let judge = |p: &Point, inside: bool, alpha: f64| -> (bool, bool) {
            if !inside {
                return (false, false);
            }
            let (theta, phi) = (p.infeasibility(), barrier(p));
            if !phi.is_finite() || theta > filter.theta_max || !filter.admits(theta, phi) {
                return (false, false);
            }
            let m = alpha * grad_phi_d;
            let switching = m < 0.0
                && (-m).powf(S_PHI) * alpha.powf(1.0 - S_PHI) > DELTA_SWITCH * theta0.powf(S_THETA);
            let forgiven = 1e-12 * phi0.abs().max(1.0);
            if theta0 <= filter.theta_min && switching {
                // f-type: Armijo on φ.
                (phi <= phi0 + ETA_PHI * m + forgiven, true)
            } else {
                (
                    theta <= (1.0 - GAMMA_THETA) * theta0
                        || phi <= phi0 - GAMMA_PHI * theta0 + forgiven,
                    false,
                )
            }
        };
        let mut chosen: Option<(Point, f64, Direction, bool)> = None;
        // The full step first; if it raises the infeasibility, second-order
        // corrections (the rows' residuals at the trial point folded into
        // the right-hand side, the same factorization), then backtracking.
        let (first, inside) = trial(&dir, dir.alpha_max);
        let (ok, f_type) = judge(&first, inside, dir.alpha_max);
        if ok {
            chosen = Some((first, dir.alpha_max, dir.clone(), f_type));
        } else if inside && first.infeasibility() >= theta0 {
            let mut c_soc: Vec<f64> = point
                .c
                .iter()
                .zip(&first.c)
                .map(|(c, t)| dir.alpha_max * c + t)
                .collect();
            let mut r_soc: Vec<f64> = point
                .r
                .iter()
                .zip(&first.r)
                .map(|(r, t)| dir.alpha_max * r + t)
                .collect();
            let mut theta_old = theta0;
            for _ in 0..4 {
                let rhs_soc: Vec<f64> = c_soc.iter().map(|c| -c).collect();
                let d = ctx.direction(factor.solve(&st.tree, &rhs_u, &rhs_soc), &r_soc);
                let (p, inside) = trial(&d, d.alpha_max);
                let (ok, f_type) = judge(&p, inside, dir.alpha_max);
                if ok {
                    chosen = Some((p, d.alpha_max, d, f_type));
                    break;
                }
                let theta = p.infeasibility();
                if !inside || theta > 0.99 * theta_old {
                    break;
                }
                theta_old = theta;
                c_soc = c_soc
                    .iter()
                    .zip(&p.c)
                    .map(|(c, t)| d.alpha_max * c + t)
                    .collect();
                r_soc = r_soc
                    .iter()
                    .zip(&p.r)
                    .map(|(r, t)| d.alpha_max * r + t)
                    .collect();
            }
        }
        if chosen.is_none() {
            let mut alpha = 0.5 * dir.alpha_max;
            while alpha > 1e-10 {
                let (p, inside) = trial(&dir, alpha);
                let (ok, f_type) = judge(&p, inside, alpha);
                if ok {
                    chosen = Some((p, alpha, dir.clone(), f_type));
                    break;
                }
                alpha *= 0.5;
            }
        }
        let Some((next, alpha, dir, f_type)) = chosen else {
            termination = Termination::LineSearchFailed;
            break;
        };
        if !f_type {
            filter.add((1.0 - GAMMA_THETA) * theta0, phi0 - GAMMA_PHI * theta0);
        }
        let alpha_z = dir.alpha_z;
        if alpha < 0.1 * dir.alpha_max {
            prox = (prox * 4.0).max(1e-3);
        } else if alpha >= 0.5 * dir.alpha_max {
            prox = if prox < 1e-6 { 0.0 } else { prox / 4.0 };
        }
        let (dz, dl, dzb, dzq) = (dir.dz, dir.dl, dir.dzb, dir.dzq);
        step_norm = alpha * inf_norm(&dz);
        point = next;
        for (l, d) in duals.lambda.iter_mut().zip(&dl) {
            *l += alpha * d;
        }
        // Duals: the step, then kept within a factor κ_Σ = 1e10 of μ/slack.
        for (i, bd) in st.bounds.iter().enumerate() {
            let s = bd.slack(&point.z);
            let zi = duals.bound[i] + alpha_z * dzb[i];
            duals.bound[i] = zi.clamp(mu / (1e10 * s), 1e10 * mu / s);
        }
        for ((zq, s), d) in duals.ineq.iter_mut().zip(&point.s).zip(&dzq) {
            let zi = *zq + alpha_z * d;
            *zq = zi.clamp(mu / (1e10 * s), 1e10 * mu / s);
        }
    }
    let violation = inf_norm(&residual(horizon, dynamics, &point.z));
    if termination.is_usable() {
        memory.keep(horizon, &st, &duals, scale);
    } else {
        *memory = Memory::default();
    }
    Ok(SqpResult {
        cost: horizon.cost(&point.z),
        z: point.z,
        termination,
        iterations,
        qp_iterations: factorizations,
        stationarity: step_norm,
        violation,
        multipliers: y.iter().map(|v| v / scale).collect(),
        equality_multipliers: duals.lambda.iter().map(|v| v / scale).collect(),
    })
}
