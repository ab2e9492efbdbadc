//! The problem's fixed structure: where every variable sits, the inputs'
//! finite bounds, the linear inequalities kept as rows, and the tree of
//! blocks the equalities form.

use nalgebra::DVector;

use super::tree::{BlockTree, ReducedRow};
use super::Unsupported;
use crate::nmpc::blocks::Placement;
use crate::nmpc::linearization::second_pattern;
use crate::nmpc::problem::{Dynamics, Horizon};

/// Where every variable of z sits: its block and its index among that
/// block's states or inputs.
#[derive(Debug, Clone, Copy)]
pub(super) enum Slot {
    State { block: usize, local: usize },
    Input { block: usize, local: usize },
}

/// A finite bound of an input: u ≥ value (lower) or u ≤ value.
#[derive(Debug, Clone, Copy)]
pub(super) struct Bound {
    pub(super) var: usize,
    pub(super) block: usize,
    pub(super) local: usize,
    pub(super) value: f64,
    pub(super) lower: bool,
}

impl Bound {
    /// The slack (positive inside) at z.
    pub(super) fn slack(&self, z: &[f64]) -> f64 {
        if self.lower {
            z[self.var] - self.value
        } else {
            self.value - z[self.var]
        }
    }

    /// d slack / d input.
    pub(super) fn sign(&self) -> f64 {
        if self.lower {
            1.0
        } else {
            -1.0
        }
    }
}

/// A linear inequality a·u ≤ h on one block's inputs.
#[derive(Debug, Clone)]
pub(super) struct Inequality {
    pub(super) block: usize,
    /// (local input, coefficient) and the global variables.
    pub(super) terms: Vec<(usize, usize, f64)>,
    pub(super) rhs: f64,
}

impl Inequality {
    /// h − a·u: the slack the row leaves at z.
    pub(super) fn room(&self, z: &[f64]) -> f64 {
        self.rhs - self.terms.iter().map(|(g, _, a)| a * z[*g]).sum::<f64>()
    }

    /// a·Δu.
    pub(super) fn along(&self, dz: &[f64]) -> f64 {
        self.terms.iter().map(|(g, _, a)| a * dz[*g]).sum()
    }
}

/// The problem's fixed structure.
#[derive(Debug)]
pub(super) struct Structure {
    pub(super) placements: Vec<Placement>,
    pub(super) slots: Vec<Slot>,
    /// Per block, the pairs of its variables with a second derivative.
    pub(super) patterns: Vec<Vec<(usize, usize)>>,
    /// Every variable's bounds, tightened by one-input inequalities.
    pub(super) lower: Vec<f64>,
    pub(super) upper: Vec<f64>,
    pub(super) bounds: Vec<Bound>,
    pub(super) inequalities: Vec<Inequality>,
    pub(super) tree: BlockTree,
}

impl Structure {
    pub(super) fn new(horizon: &Horizon, dynamics: &dyn Dynamics) -> Result<Self, Unsupported> {
        let blocks = dynamics.blocks();
        if blocks.len() < 2 {
            return Err(Unsupported::SingleBlock);
        }
        let n = horizon.variable_count();
        let placements: Vec<Placement> = blocks.iter().map(|b| Placement::of(horizon, b)).collect();
        let mut slots = vec![Slot::State { block: 0, local: 0 }; n];
        for (b, p) in placements.iter().enumerate() {
            for (l, &g) in p.states.iter().enumerate() {
                slots[g] = Slot::State { block: b, local: l };
            }
            for (l, &g) in p.inputs.iter().enumerate() {
                slots[g] = Slot::Input { block: b, local: l };
            }
        }
        // The inputs' bounds, tightened by the inequalities on one input
        // (a bound in disguise, such as a rate limit against the previous
        // move); the other inequalities stay rows.
        let mut lower = horizon.lower.clone();
        let mut upper = horizon.upper.clone();
        let mut inequalities = Vec::new();
        for row in &horizon.inequalities {
            let mut block = None;
            let mut terms = Vec::new();
            for &(g, a) in &row.terms {
                match slots[g] {
                    Slot::Input { block: b, local } if block.is_none_or(|x| x == b) => {
                        block = Some(b);
                        terms.push((g, local, a));
                    }
                    _ => return Err(Unsupported::Inequality),
                }
            }
            match (block, terms.as_slice()) {
                (Some(_), [(g, _, a)]) if *a != 0.0 => {
                    let v = row.rhs / a;
                    if *a > 0.0 {
                        upper[*g] = upper[*g].min(v);
                    } else {
                        lower[*g] = lower[*g].max(v);
                    }
                }
                (Some(block), _) => inequalities.push(Inequality {
                    block,
                    terms,
                    rhs: row.rhs,
                }),
                (None, _) => {}
            }
        }
        let mut bounds = Vec::new();
        for (g, slot) in slots.iter().enumerate() {
            if let Slot::Input { block, local } = *slot {
                for (value, lower) in [(lower[g], true), (upper[g], false)] {
                    if value.is_finite() {
                        bounds.push(Bound {
                            var: g,
                            block,
                            local,
                            value,
                            lower,
                        });
                    }
                }
            }
        }
        // The tree from the equalities' blocks (the values do not matter).
        let rows: Vec<ReducedRow> = horizon
            .equalities
            .iter()
            .map(|row| {
                let mut parts: Vec<(usize, DVector<f64>)> = Vec::new();
                for &(g, _) in &row.terms {
                    let b = match slots[g] {
                        Slot::State { block, .. } | Slot::Input { block, .. } => block,
                    };
                    if !parts.iter().any(|(x, _)| *x == b) {
                        parts.push((b, DVector::zeros(0)));
                    }
                }
                ReducedRow { parts }
            })
            .collect();
        let tree = BlockTree::new(blocks.len(), &rows).map_err(|_| Unsupported::NotATree)?;
        let patterns = blocks
            .iter()
            .enumerate()
            .map(|(b, block)| second_pattern(dynamics, b, block.state_count(), block.input_count()))
            .collect();
        Ok(Structure {
            patterns,
            placements,
            slots,
            lower,
            upper,
            bounds,
            inequalities,
            tree,
        })
    }
}
