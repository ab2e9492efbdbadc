//! The warm start: the multipliers of the last solve, carried to the next
//! solve of the same structure one step later.

use super::iterate::Duals;
use super::structure::Structure;
use crate::nmpc::problem::Horizon;

/// A row's identity across solves: its variables and coefficients.
type Signature = Vec<(usize, u64)>;

/// The multipliers of the last solve, by what they belong to, in the
/// problem's original (unscaled) units, to start the next solve of the same
/// structure one step later (SPEC §3: the horizon recedes). A row or bound
/// of the new problem takes the multiplier of the old one at the next step
/// (the last step's its own), the way the plan is shifted.
#[derive(Debug, Default)]
pub(crate) struct Memory {
    shape: Option<(usize, usize, usize)>,
    bounds: std::collections::HashMap<(usize, bool), f64>,
    equalities: std::collections::HashMap<Signature, f64>,
    inequalities: std::collections::HashMap<Signature, f64>,
}

fn signature(terms: impl Iterator<Item = (usize, f64)>) -> Signature {
    let mut s: Signature = terms.map(|(g, a)| (g, a.to_bits())).collect();
    s.sort_unstable();
    s
}

/// The variable one step later (the last step stays).
fn later(horizon: &Horizon, g: usize) -> usize {
    let (k, nx) = (horizon.steps, horizon.state_count());
    let states = k * nx;
    if g < states {
        let (step, i) = (g / nx, g % nx);
        (step + 1).min(k - 1) * nx + i
    } else {
        let nu = (horizon.variable_count() - states) / k;
        let (step, j) = ((g - states) / nu, (g - states) % nu);
        states + (step + 1).min(k - 1) * nu + j
    }
}

impl Memory {
    fn shape_of(horizon: &Horizon) -> (usize, usize, usize) {
        (
            horizon.steps,
            horizon.state_count(),
            horizon.variable_count(),
        )
    }

    pub(super) fn keep(&mut self, horizon: &Horizon, st: &Structure, duals: &Duals, scale: f64) {
        self.shape = Some(Memory::shape_of(horizon));
        self.bounds = st
            .bounds
            .iter()
            .zip(&duals.bound)
            .map(|(b, z)| ((b.var, b.lower), z / scale))
            .collect();
        self.equalities = horizon
            .equalities
            .iter()
            .zip(&duals.lambda)
            .map(|(row, l)| (signature(row.terms.iter().copied()), l / scale))
            .collect();
        self.inequalities = st
            .inequalities
            .iter()
            .zip(&duals.ineq)
            .map(|(q, z)| {
                (
                    signature(q.terms.iter().map(|(g, _, a)| (*g, *a))),
                    z / scale,
                )
            })
            .collect();
    }

    /// The warm multipliers for the new problem (scaled), if the last solve
    /// had its shape.
    pub(super) fn recall(&self, horizon: &Horizon, st: &Structure, scale: f64) -> Option<Duals> {
        if self.shape != Some(Memory::shape_of(horizon)) {
            return None;
        }
        let shifted = |terms: &mut dyn Iterator<Item = (usize, f64)>| {
            signature(terms.map(|(g, a)| (later(horizon, g), a)))
        };
        Some(Duals {
            lambda: horizon
                .equalities
                .iter()
                .map(|row| {
                    let sig = shifted(&mut row.terms.iter().copied());
                    self.equalities.get(&sig).map_or(0.0, |l| l * scale)
                })
                .collect(),
            bound: st
                .bounds
                .iter()
                .map(|b| {
                    self.bounds
                        .get(&(later(horizon, b.var), b.lower))
                        .map_or(0.0, |z| z * scale)
                })
                .collect(),
            ineq: st
                .inequalities
                .iter()
                .map(|q| {
                    let sig = shifted(&mut q.terms.iter().map(|(g, _, a)| (*g, *a)));
                    self.inequalities.get(&sig).map_or(0.0, |z| z * scale)
                })
                .collect(),
        })
    }
}
