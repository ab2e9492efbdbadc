//! A Newton direction from a solved system: the slacks' and duals' steps,
//! the largest steps that keep them inside, and the merit's slope.

use nalgebra::DVector;

use super::iterate::{Duals, Point};
use super::structure::Structure;

/// The largest α ≤ 1 keeping every slack ≥ (1 − τ) of its value along
/// d(slack)/dα = `rate`.
fn fraction_to_boundary(slacks: &[f64], rates: &[f64], tau: f64) -> f64 {
    slacks
        .iter()
        .zip(rates)
        .filter(|(_, r)| **r < 0.0)
        .map(|(s, r)| -tau * s / r)
        .fold(1.0, f64::min)
}

/// A Newton direction: the inputs' step, the multipliers', the slacks'
/// rates and the duals' steps, and the largest steps inside.
#[derive(Debug, Clone)]
pub(super) struct Direction {
    pub(super) dz: Vec<f64>,
    pub(super) du: Vec<DVector<f64>>,
    pub(super) dl: Vec<f64>,
    pub(super) rate_q: Vec<f64>,
    pub(super) dzb: Vec<f64>,
    pub(super) dzq: Vec<f64>,
    pub(super) alpha_max: f64,
    pub(super) alpha_z: f64,
}

/// What a direction is computed from.
pub(super) struct StepContext<'a> {
    pub(super) st: &'a Structure,
    pub(super) point: &'a Point,
    pub(super) duals: &'a Duals,
    pub(super) slacks_b: &'a [f64],
    pub(super) slacks_q: &'a [f64],
    pub(super) mu: f64,
    pub(super) tau: f64,
    pub(super) n: usize,
}

impl StepContext<'_> {
    /// The direction of a solved system (Δu per block, Δλ), the
    /// inequalities' residuals `r` it corrects (Δs = −r − a·Δu).
    pub(super) fn direction(
        &self,
        (du, dl): (Vec<DVector<f64>>, Vec<f64>),
        r: &[f64],
    ) -> Direction {
        let st = self.st;
        let mut dz = vec![0.0; self.n];
        for (b, p) in st.placements.iter().enumerate() {
            for (l, &g) in p.inputs.iter().enumerate() {
                dz[g] = du[b][l];
            }
        }
        let rate_b: Vec<f64> = st.bounds.iter().map(|b| b.sign() * dz[b.var]).collect();
        let rate_q: Vec<f64> = st
            .inequalities
            .iter()
            .zip(r)
            .map(|(q, r)| -r - q.along(&dz))
            .collect();
        let (mu, d) = (self.mu, self.duals);
        let dzb: Vec<f64> = (0..st.bounds.len())
            .map(|i| mu / self.slacks_b[i] - d.bound[i] - d.bound[i] / self.slacks_b[i] * rate_b[i])
            .collect();
        let dzq: Vec<f64> = (0..st.inequalities.len())
            .map(|i| mu / self.slacks_q[i] - d.ineq[i] - d.ineq[i] / self.slacks_q[i] * rate_q[i])
            .collect();
        let alpha_max = fraction_to_boundary(self.slacks_b, &rate_b, self.tau)
            .min(fraction_to_boundary(self.slacks_q, &rate_q, self.tau));
        let alpha_z = fraction_to_boundary(&d.bound, &dzb, self.tau)
            .min(fraction_to_boundary(&d.ineq, &dzq, self.tau));
        Direction {
            dz,
            du,
            dl,
            rate_q,
            dzb,
            dzq,
            alpha_max,
            alpha_z,
        }
    }

    /// The merit's directional derivative along `dir`.
    pub(super) fn slope(&self, dir: &Direction, g_red: &[DVector<f64>], nu: f64) -> f64 {
        let mut slope = -nu * self.point.infeasibility();
        for (b, gb) in g_red.iter().enumerate() {
            slope += gb.dot(&dir.du[b]);
        }
        for (i, bd) in self.st.bounds.iter().enumerate() {
            slope -= self.mu / self.slacks_b[i] * bd.sign() * dir.dz[bd.var];
        }
        for (i, r) in dir.rate_q.iter().enumerate() {
            slope -= self.mu / self.slacks_q[i] * r;
        }
        slope
    }
}
