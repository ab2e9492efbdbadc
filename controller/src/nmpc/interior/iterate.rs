//! An iterate of the method: the primal point (states rolled out, its
//! cost and residuals) and the dual state.

use super::structure::Structure;
use crate::nmpc::problem::Horizon;

/// Everything the method needs at an iterate (states rolled out).
pub(super) struct Point {
    pub(super) z: Vec<f64>,
    /// The inequalities' slacks (variables: a·u + s = h at a solution).
    pub(super) s: Vec<f64>,
    /// Scaled cost.
    pub(super) cost: f64,
    /// Residuals a·z − b of the equalities.
    pub(super) c: Vec<f64>,
    /// Residuals a·u + s − h of the inequalities.
    pub(super) r: Vec<f64>,
}

pub(super) fn evaluate(
    horizon: &Horizon,
    st: &Structure,
    scale: f64,
    z: Vec<f64>,
    s: Vec<f64>,
) -> Point {
    let c = horizon
        .equalities
        .iter()
        .map(|row| row.terms.iter().map(|(j, a)| a * z[*j]).sum::<f64>() - row.rhs)
        .collect();
    let r = st
        .inequalities
        .iter()
        .zip(&s)
        .map(|(q, s)| s - q.room(&z))
        .collect();
    Point {
        cost: scale * horizon.cost(&z),
        c,
        r,
        z,
        s,
    }
}

impl Point {
    /// ‖c‖₁ + ‖r‖₁.
    pub(super) fn infeasibility(&self) -> f64 {
        self.c.iter().chain(&self.r).map(|v| v.abs()).sum()
    }
}

/// The dual state of the method.
#[derive(Debug, Clone)]
pub(super) struct Duals {
    /// Equalities.
    pub(super) lambda: Vec<f64>,
    /// Bounds.
    pub(super) bound: Vec<f64>,
    /// Inequalities.
    pub(super) ineq: Vec<f64>,
}
