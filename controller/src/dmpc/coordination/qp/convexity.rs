//! A building's own inertia correction of its pivot in the coupled QP.

use nalgebra::DMatrix;

use crate::nmpc::{Pivot, PivotRows, BLOCKED_FROM};

/// A negative eigenvalue λ of a building's W whose pivot must be made
/// convex becomes this × |λ| ([`Convexity`]): positive, so the pivot is
/// convex, and small, so the step still goes far along the direction of
/// negative curvature (mirroring it, 1, gave a step a tenth as long).
/// Measured on the paper's `dmpc-24h` under ALADIN, with the sweep then
/// rooted at the producer: 1 → 91.7 % of the steps within 1 % of CMPC,
/// 0.1 → 94.8 %, 0.01 → 96.9 % (but `line-30`'s worst discomfort 7 % above
/// CMPC's).
const CURVATURE_KEPT: f64 = 0.1;

/// How the buildings' pivots were made convex: first the negative
/// curvature of a building's W made small and positive (W + C has W's
/// eigenvectors, and its positive eigenvalues: the directions of positive
/// curvature keep their Newton step), then, if that is not enough, a shift
/// δ I. The correction is chosen afresh in every Newton system: a
/// building's barrier terms Gᵀ (z/t) G grow on the inequalities the QP
/// makes active, and often give its pivot the right inertia by themselves
/// near the QP's solution, so that the QP solved is the exact one.
/// Keeping the correction of the 10th system to the QP's end (as before)
/// solved the corrected QP instead, and ALADIN then stopped by its rule
/// 1–2 % above the optimum, or drifted away from it round after round
/// (paper `dmpc-24h` at 9000 s: the flow residual 1464 → 4456 over 27
/// rounds). The price: a correction that comes and goes from one system
/// to the next can keep the interior point from settling until
/// [`super::MAX_SWEEPS`] (with the cap at 100 then: 38 of the 446 QPs of
/// the paper's `dmpc-24h` under ALADIN; 0 of the 140 of `line-100`).
/// Keeping the correction and aiming the corrected step at the exact QP
/// (its right-hand side K Δu, a proximal term) was tried and not kept:
/// on the trees the exact QP is often unbounded along the corrected
/// curvature, and that iteration diverges (DEVELOPERS.md). Only a building whose
/// pivot, accepted without a correction, gave a direction beyond
/// [`super::interior::BLOWUP`] keeps its curvature correction to the QP's end.
pub(super) struct Convexity(pub(super) Vec<NodeConvexity>);

/// One building's correction.
#[derive(Debug, Clone, Default)]
pub(super) struct NodeConvexity {
    /// Its C, computed once per QP when first needed.
    correction: Option<DMatrix<f64>>,
    corrected: bool,
    shift: f64,
}

impl Convexity {
    pub(super) fn new(buildings: usize) -> Self {
        Convexity(vec![NodeConvexity::default(); buildings])
    }

    /// No correction (the C stay computed), except the curvature
    /// correction of the buildings in `forced` (building b's:
    /// `correction(b)`, [`curvature_correction`] of its W),
    /// of the buildings `hosted` here.
    pub(super) fn reset(
        &mut self,
        forced: &[bool],
        hosted: impl Fn(usize) -> bool,
        correction: impl Fn(usize) -> DMatrix<f64>,
    ) {
        for (b, c) in self.0.iter_mut().enumerate() {
            if !hosted(b) {
                continue;
            }
            c.corrected = forced[b];
            c.shift = 0.0;
            if c.corrected && c.correction.is_none() {
                c.correction = Some(correction(b));
            }
        }
    }

    /// Whether building b's pivot is changed.
    pub(super) fn is_regularized(&self, b: usize) -> bool {
        let c = &self.0[b];
        c.shift > 0.0 || (c.corrected && c.correction.as_ref().is_some_and(|m| m.amax() > 0.0))
    }
}

/// C with W + C = V Λ' Vᵀ for W = V Λ Vᵀ, every negative eigenvalue λ
/// replaced by [`CURVATURE_KEPT`] |λ| (zero if W has no negative
/// eigenvalue).
///
/// A W of [`BLOCKED_FROM`] inputs or more (a star's center: 1200 of them
/// at 100 leaves) sums the negative eigenvalues' terms as one product
/// V₋ S V₋ᵀ; a smaller one eigenvalue by eigenvalue, the order the
/// shipped results were computed in.
pub(super) fn curvature_correction(w: &DMatrix<f64>) -> DMatrix<f64> {
    let eigen = nalgebra::SymmetricEigen::new((w + w.transpose()) * 0.5);
    if w.nrows() >= BLOCKED_FROM {
        correction_by_product(&eigen)
    } else {
        correction_by_terms(&eigen)
    }
}

/// −(1 + [`CURVATURE_KEPT`]) Σ λ v vᵀ over the negative eigenvalues, term
/// by term.
fn correction_by_terms(eigen: &nalgebra::SymmetricEigen<f64, nalgebra::Dyn>) -> DMatrix<f64> {
    let k = eigen.eigenvalues.len();
    let mut c = DMatrix::zeros(k, k);
    for (i, value) in eigen.eigenvalues.iter().enumerate() {
        if *value < 0.0 {
            let v = eigen.eigenvectors.column(i);
            c += (v * v.transpose()) * (-(1.0 + CURVATURE_KEPT) * value);
        }
    }
    c
}

/// The same sum as one product V₋ S V₋ᵀ.
fn correction_by_product(eigen: &nalgebra::SymmetricEigen<f64, nalgebra::Dyn>) -> DMatrix<f64> {
    let k = eigen.eigenvalues.len();
    let negative: Vec<usize> = (0..k).filter(|&i| eigen.eigenvalues[i] < 0.0).collect();
    let v = eigen.eigenvectors.select_columns(&negative);
    let mut scaled = v.clone();
    for (column, &i) in negative.iter().enumerate() {
        scaled
            .column_mut(column)
            .scale_mut(-(1.0 + CURVATURE_KEPT) * eigen.eigenvalues[i]);
    }
    scaled * v.transpose()
}

impl NodeConvexity {
    /// Whether the building's pivot is taken as it is: no curvature
    /// correction, no shift.
    pub(super) fn is_plain(&self) -> bool {
        !self.corrected && self.shift == 0.0
    }

    /// The building's pivot for its block `a` (its `rows`; `correction`
    /// computes its curvature correction, [`curvature_correction`] of its W),
    /// made convex by its own correction: the curvature correction, then a
    /// shift raised tenfold until the pivot has the inertia of a convex
    /// problem. None if 17 trials do not make it so.
    pub(super) fn pivot(
        &mut self,
        a: DMatrix<f64>,
        correction: impl Fn() -> DMatrix<f64>,
        rows: &PivotRows,
    ) -> Option<Pivot> {
        let k = a.nrows();
        let scale = (0..k).map(|i| a[(i, i)].abs()).fold(1.0, f64::max);
        let mut pivot = None;
        for _ in 0..17 {
            let mut trial = a.clone();
            if self.corrected {
                if let Some(c) = &self.correction {
                    trial += c;
                }
            }
            if self.shift > 0.0 {
                trial += DMatrix::identity(k, k) * self.shift;
            }
            if let Ok(p) = Pivot::new(&trial, rows) {
                pivot = Some(p);
                break;
            }
            if !self.corrected {
                self.corrected = true;
                if self.correction.is_none() {
                    self.correction = Some(correction());
                }
                continue;
            }
            self.shift = if self.shift == 0.0 {
                1e-6 * scale
            } else {
                self.shift * 10.0
            };
        }
        pivot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correction_as_one_product_is_the_sum_of_its_terms() {
        let k = 300;
        let g = DMatrix::from_fn(k, k, |i, j| ((i * 11 + j * 5) % 23) as f64 / 23.0 - 0.5);
        let w = &g + g.transpose();
        let eigen = nalgebra::SymmetricEigen::new(w.clone());
        assert!(eigen.eigenvalues.iter().filter(|v| **v < 0.0).count() > 10);
        let (terms, product) = (correction_by_terms(&eigen), correction_by_product(&eigen));
        let err = (&terms - &product).amax() / terms.amax();
        assert!(err < 1e-12, "the two sums differ by {err:e}");
        // W + C has no negative eigenvalue left.
        let corrected = nalgebra::SymmetricEigen::new(&w + &product);
        assert!(corrected.eigenvalues.min() > -1e-9 * w.amax());
    }
}
