//! The coupled QP's interior point: its slacks and multipliers, a Newton
//! direction, the step length to the boundary and the bound that refuses
//! a direction from a nearly singular pivot.

use nalgebra::{DMatrix, DVector};

use super::Swept;

/// Fraction to the boundary.
const TAU_BOUNDARY: f64 = 0.99;

/// A Newton direction that moves a building's inputs (kg/s, K) by more
/// than this from the current iterate comes from a pivot that has the
/// inertia of a convex problem but is nearly singular: inputs within their
/// bounds differ by at most about 10³. On `line-100` such pivots (one
/// building, of the type whose neighbours' pivots needed the curvature
/// correction) gave directions of 1e10–1e34 and multipliers up to 1e31,
/// their inner neighbours then needed shifts of 1e5–1e7, and 18 of 133
/// QPs ran to the cap of [`super::MAX_SWEEPS`], then 100 (8 of 43 over the first 2 h with Mehrotra's
/// corrector alone, 0 with this bound). The directions of the QPs that
/// settle reached 1e8 at most.
pub(super) const BLOWUP: f64 = 1e9;

/// The largest α ≤ 1 with v + α dv ≥ (1 − TAU_BOUNDARY) v.
pub(super) fn boundary(v: &DVector<f64>, dv: &DVector<f64>) -> f64 {
    v.iter()
        .zip(dv.iter())
        .filter(|(_, d)| **d < 0.0)
        .map(|(x, d)| -TAU_BOUNDARY * x / d)
        .fold(1.0, f64::min)
}

/// The building whose inputs `swept` moves farthest from `du`, if that
/// is more than [`BLOWUP`].
pub(super) fn blowup(swept: &Swept, du: &[DVector<f64>]) -> Option<usize> {
    let (b, far) = swept
        .du
        .iter()
        .zip(du)
        .map(|(new, old)| (new - old).amax())
        .enumerate()
        .fold((0, 0.0), |m, (b, v)| if v > m.1 { (b, v) } else { m });
    (far > BLOWUP).then_some(b)
}

/// A Newton direction: the inputs' and edges' new values, every
/// inequality's (dt, dz) and the step length to the boundary.
pub(super) struct Direction {
    pub swept: Swept,
    pub steps: Vec<(DVector<f64>, DVector<f64>)>,
    pub alpha: f64,
}

/// An interior point of the QP: every building's inequalities' slacks t
/// and multipliers z, with their (G, h).
pub(super) struct Interior<'d> {
    pub data: &'d [(DMatrix<f64>, DVector<f64>)],
    pub t: Vec<DVector<f64>>,
    pub z: Vec<DVector<f64>>,
    /// How many inequalities the buildings have in all.
    pub total: usize,
}

impl Interior<'_> {
    /// The mean complementarity z t.
    pub(super) fn mean_zt(&self) -> f64 {
        let sum: f64 = self.z.iter().zip(&self.t).map(|(z, t)| z.dot(t)).sum();
        sum / self.total.max(1) as f64
    }

    /// The mean complementarity after a step of length `alpha` along `steps`.
    pub(super) fn mean_zt_after(&self, steps: &[(DVector<f64>, DVector<f64>)], alpha: f64) -> f64 {
        let sum: f64 = steps
            .iter()
            .zip(self.z.iter().zip(&self.t))
            .map(|((dt, dz), (z, t))| (t + dt * alpha).dot(&(z + dz * alpha)))
            .sum();
        sum / self.total.max(1) as f64
    }
}
