//! A dense primal–dual interior point for the condensed QP (a building's
//! local step: about 28 inputs and 60–110 rows), in Clarabel's form and
//! with its sign conventions:
//!
//! ```text
//! minimize ½ xᵀPx + qᵀx   subject to   A_e x = b_e,   G x + s = h,  s ≥ 0
//! ```
//!
//! (A_e: the first `equalities` rows of A, G the others), with the dual
//! (y, z ≥ 0) of Px + q + A_eᵀy + Gᵀz = 0. Every iteration factorizes the
//! normal equations H = P + Gᵀ (z/s) G once (a Cholesky of the inputs'
//! size; a bound row adds to one diagonal entry) and, with equalities,
//! their Schur complement A_e H⁻¹ A_eᵀ, and solves them twice: Mehrotra's
//! predictor and corrector. Clarabel builds and factorizes the sparse KKT
//! system of inputs and rows instead, and refines its solves: a warm
//! building SQP on Clarabel takes 0.84 ms, on this 0.45 ms (the
//! `building_solve` benchmark), at about as many QP iterations (40, 38).
//!
//! The method has no infeasibility certificates: a QP it does not solve to
//! its tolerances within [`MAX_ITERATIONS`] (an infeasible or degenerate
//! one) returns an error, on which the caller falls back to Clarabel.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use super::{ClarabelSolution, QpError};
use crate::nmpc::cholesky::{self, cholesky};
use crate::nmpc::SparseRows;

/// The most iterations before giving the QP to Clarabel.
const MAX_ITERATIONS: u32 = 60;

/// Clarabel's default tolerances: feasibility, and the duality gap absolute
/// and relative.
const TOL_FEAS: f64 = 1e-8;
const TOL_GAP_ABS: f64 = 1e-8;
const TOL_GAP_REL: f64 = 1e-8;

/// The fraction of the way to the boundary a step goes.
const TO_BOUNDARY: f64 = 0.99;

/// The QP's data (see the module doc): P symmetric positive definite.
pub(crate) struct DenseQp<'a> {
    pub p: &'a dyn Hessian,
    pub q: &'a DVector<f64>,
    pub a: &'a DMatrix<f64>,
    pub b: &'a [f64],
    pub equalities: usize,
}

/// The QP's P: a dense matrix, or one known by its structure (a node of
/// many children: [`super::low_rank`]), with the products and the
/// factorization of the normal equations the interior point needs.
pub(crate) trait Hessian {
    /// P x.
    fn times(&self, x: &DVector<f64>) -> DVector<f64>;
    /// H = P + Gᵀ diag(w) G factorized.
    fn normal(&self, g: &SparseRows, w: &DVector<f64>) -> Result<Box<dyn Factored + '_>, QpError>;
}

/// A factorized positive definite H.
pub(crate) trait Factored {
    /// H⁻¹ b.
    fn solve_vector(&self, b: &DVector<f64>) -> DVector<f64>;
    /// H⁻¹ B.
    fn solve_matrix(&self, b: &DMatrix<f64>) -> DMatrix<f64>;
}

impl Hessian for DMatrix<f64> {
    fn times(&self, x: &DVector<f64>) -> DVector<f64> {
        self * x
    }

    fn normal(&self, g: &SparseRows, w: &DVector<f64>) -> Result<Box<dyn Factored + '_>, QpError> {
        let mut h = self.clone();
        g.add_weighted_gram(&mut h, w);
        Ok(Box::new(cholesky(h).ok_or(QpError::Numerical)?))
    }
}

impl Factored for Cholesky<f64, Dyn> {
    fn solve_vector(&self, b: &DVector<f64>) -> DVector<f64> {
        self.solve(b)
    }

    fn solve_matrix(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        cholesky::solve_matrix(self, b)
    }
}

/// The normal equations factorized for one scaling W = z/s.
struct Normal<'a> {
    h: Box<dyn Factored + 'a>,
    /// H⁻¹ A_eᵀ and the Cholesky of A_e H⁻¹ A_eᵀ (with equalities).
    schur: Option<(DMatrix<f64>, Cholesky<f64, Dyn>)>,
}

impl DenseQp<'_> {
    /// Factorizes H = P + Gᵀ W G and the equalities' Schur complement
    /// (A_e with its transpose, both built once per QP).
    fn normal(
        &self,
        (ae, aet): (&DMatrix<f64>, &DMatrix<f64>),
        g: &SparseRows,
        w: &DVector<f64>,
    ) -> Result<Normal<'_>, QpError> {
        let h = self.p.normal(g, w)?;
        let schur = if ae.nrows() > 0 {
            let hat = h.solve_matrix(aet);
            let mut s = ae * &hat;
            // A tiny static regularization: dependent equalities stay
            // factorizable.
            let scale = (0..s.nrows()).map(|i| s[(i, i)]).fold(0.0, f64::max);
            for i in 0..s.nrows() {
                s[(i, i)] += 1e-13 * (1.0 + scale);
            }
            Some((hat, cholesky(s).ok_or(QpError::Numerical)?))
        } else {
            None
        };
        Ok(Normal { h, schur })
    }
}

impl Normal<'_> {
    /// Solves H dx + A_eᵀ dy = f, A_e dx = e.
    fn solve(
        &self,
        ae: &DMatrix<f64>,
        f: &DVector<f64>,
        e: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let hf = self.h.solve_vector(f);
        match &self.schur {
            Some((hat, s)) => {
                let dy = s.solve(&(ae * &hf - e));
                let dx = hf - hat * &dy;
                (dx, dy)
            }
            None => (hf, DVector::zeros(0)),
        }
    }
}

/// The longest step that keeps v + α dv ≥ 0 (infinite if dv ≥ 0).
fn max_step(v: &DVector<f64>, dv: &DVector<f64>) -> f64 {
    v.iter()
        .zip(dv.iter())
        .filter(|(_, d)| **d < 0.0)
        .map(|(x, d)| -x / d)
        .fold(f64::INFINITY, f64::min)
}

/// Solves `qp`; an error when it does not reach the tolerances (the
/// caller's cue to hand the QP to Clarabel).
pub(crate) fn solve(qp: &DenseQp<'_>) -> Result<ClarabelSolution, QpError> {
    let me = qp.equalities;
    let mi = qp.a.nrows() - me;
    let ae = qp.a.rows(0, me).into_owned();
    let aet = ae.transpose();
    let g = SparseRows::of_matrix(&qp.a.rows(me, mi).into_owned());
    let be = DVector::from_column_slice(&qp.b[..me]);
    let hv = DVector::from_column_slice(&qp.b[me..]);
    // The start (CVXOPT's): the solve with W = I, s = h − Gx and z = −s,
    // each shifted inside if it is not.
    let normal = qp.normal((&ae, &aet), &g, &DVector::from_element(mi, 1.0))?;
    let (mut x, mut y) = normal.solve(&ae, &(g.transpose_times(&hv) - qp.q), &be);
    let s_hat = &hv - g.times(&x);
    let shift = |v: DVector<f64>| {
        let low = -v.min();
        if mi == 0 || low < 0.0 {
            v
        } else {
            v.add_scalar(1.0 + low)
        }
    };
    let mut s = shift(s_hat.clone());
    let mut z = shift(-s_hat);
    let b_norm = be.amax().max(hv.amax());
    let q_norm = qp.q.amax();
    let mut iterations = 0;
    loop {
        if crate::stop::requested() {
            return Err(QpError::Stopped);
        }
        let px = qp.p.times(&x);
        let gtz = g.transpose_times(&z);
        let aty = &aet * &y;
        let r_d = &px + qp.q + &aty + &gtz;
        let r_e = &ae * &x - &be;
        let r_i = g.times(&x) + &s - &hv;
        let gap = s.dot(&z);
        let pobj = 0.5 * x.dot(&px) + qp.q.dot(&x);
        let feasible_p =
            r_e.amax().max(r_i.amax()) <= TOL_FEAS * (1.0 + b_norm + x.amax() + s.amax());
        let feasible_d =
            r_d.amax() <= TOL_FEAS * (1.0 + q_norm + px.amax() + gtz.amax() + aty.amax());
        let small_gap = gap <= TOL_GAP_ABS || gap <= TOL_GAP_REL * pobj.abs().max(1.0);
        if feasible_p && feasible_d && (mi == 0 || small_gap) {
            if x.iter()
                .chain(y.iter())
                .chain(z.iter())
                .all(|v| v.is_finite())
            {
                let mut duals: Vec<f64> = y.iter().copied().collect();
                duals.extend(z.iter());
                return Ok(ClarabelSolution {
                    x: x.iter().copied().collect(),
                    z: duals,
                    iterations,
                });
            }
            return Err(QpError::NonFinite);
        }
        if iterations >= MAX_ITERATIONS {
            return Err(QpError::IterationLimit);
        }
        if mi == 0 {
            // Without inequalities the start solved the QP; it missed the
            // tolerances on round-off alone.
            return Err(QpError::Numerical);
        }
        iterations += 1;
        let w = z.component_div(&s);
        let normal = qp.normal((&ae, &aet), &g, &w)?;
        // The direction for the complementarity target r_c (s∘z → s∘z − r_c):
        // dz = W (G dx + r_i − r_c/z), ds = −(r_c + s∘dz)/z.
        let direction = |r_c: &DVector<f64>| {
            let v = w.component_mul(&(&r_i - r_c.component_div(&z)));
            let f = -&r_d - g.transpose_times(&v);
            let (dx, dy) = normal.solve(&ae, &f, &(-&r_e));
            let dz = w.component_mul(&(g.times(&dx) + &r_i - r_c.component_div(&z)));
            let ds = -(r_c + s.component_mul(&dz)).component_div(&z);
            (dx, dy, ds, dz)
        };
        let mu = gap / mi as f64;
        let affine = direction(&s.component_mul(&z));
        let alpha_aff = max_step(&s, &affine.2)
            .min(max_step(&z, &affine.3))
            .min(1.0);
        let mu_aff = (&s + &affine.2 * alpha_aff).dot(&(&z + &affine.3 * alpha_aff)) / mi as f64;
        let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
        let r_c = s.component_mul(&z) + affine.2.component_mul(&affine.3)
            - DVector::from_element(mi, sigma * mu);
        let (dx, dy, ds, dz) = direction(&r_c);
        let alpha = (TO_BOUNDARY * max_step(&s, &ds).min(max_step(&z, &dz))).min(1.0);
        if alpha.is_nan() || alpha <= 1e-12 {
            return Err(QpError::Numerical);
        }
        x += dx * alpha;
        y += dy * alpha;
        s += ds * alpha;
        z += dz * alpha;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmpc::qp::{csc_by_rows, ClarabelQp, Workspace};

    /// A building-shaped QP: `n` inputs with bounds ±1 (around a start
    /// that leaves some of them active), `general` dense inequalities and
    /// `equalities` equalities, from a deterministic fill.
    fn qp(
        n: usize,
        general: usize,
        equalities: usize,
    ) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>, Vec<f64>) {
        // A hash-like fill in (−1, 1), of full rank.
        let value = |i: usize, j: usize, s: f64| {
            let v = ((i as f64 * 12.9898 + j as f64 * 78.233) * s).sin() * 43758.5453;
            2.0 * (v - v.floor()) - 1.0
        };
        let m = DMatrix::from_fn(n, n, |i, j| value(i, j, 0.23));
        let p = &m * m.transpose() + DMatrix::identity(n, n) * 0.1;
        let q = DVector::from_fn(n, |i, _| 40.0 * value(i, 3, 0.71));
        let rows = equalities + 2 * n + general;
        let mut a = DMatrix::zeros(rows, n);
        let mut b = vec![0.0; rows];
        for r in 0..equalities {
            for j in 0..n {
                a[(r, j)] = value(r, j, 0.37);
            }
            b[r] = 0.1 * value(r, 1, 0.5);
        }
        for j in 0..n {
            a[(equalities + 2 * j, j)] = 1.0;
            a[(equalities + 2 * j + 1, j)] = -1.0;
            b[equalities + 2 * j] = 1.0;
            b[equalities + 2 * j + 1] = 1.0;
        }
        for r in 0..general {
            let row = equalities + 2 * n + r;
            for j in 0..n {
                a[(row, j)] = value(r + 7, j, 0.19);
            }
            b[row] = 0.5;
        }
        (p, q, a, b)
    }

    fn clarabel(
        p: &DMatrix<f64>,
        q: &DVector<f64>,
        a: &DMatrix<f64>,
        b: &[f64],
        equalities: usize,
    ) -> Result<ClarabelSolution, QpError> {
        let n = p.nrows();
        let upper: Vec<Vec<usize>> = (0..n).map(|i| (i..n).collect()).collect();
        let all: Vec<Vec<usize>> = (0..a.nrows()).map(|_| (0..n).collect()).collect();
        let p_csc = csc_by_rows(n, n, &upper, |i, j| p[(i, j)]);
        let a_csc = csc_by_rows(a.nrows(), n, &all, |i, j| a[(i, j)]);
        let q: Vec<f64> = q.iter().copied().collect();
        let b = b.to_vec();
        Workspace::default().solve(
            0,
            &ClarabelQp {
                p: &p_csc,
                q: &q,
                a: &a_csc,
                b: &b,
                equalities,
            },
        )
    }

    #[test]
    fn the_dense_interior_point_finds_clarabels_solution_and_multipliers() {
        for (general, equalities) in [(0, 0), (6, 0), (6, 4), (20, 8)] {
            let (p, q, a, b) = qp(28, general, equalities);
            let qp = DenseQp {
                p: &p as &dyn Hessian,
                q: &q,
                a: &a,
                b: &b,
                equalities,
            };
            let dense = solve(&qp).expect("solved");
            let reference = clarabel(&p, &q, &a, &b, equalities).expect("Clarabel solves it");
            let active = reference
                .z
                .iter()
                .skip(equalities)
                .filter(|z| **z > 1e-6)
                .count();
            assert!(active > 0, "{general} {equalities}: some bound is active");
            // The same cost to the tolerances; a bound that is active
            // with a zero multiplier (degenerate) converges to them only.
            let cost = |x: &[f64]| {
                let x = DVector::from_column_slice(x);
                0.5 * x.dot(&(&p * &x)) + q.dot(&x)
            };
            let (got, want) = (cost(&dense.x), cost(&reference.x));
            assert!(
                (got - want).abs() < 1e-7 * (1.0 + want.abs()),
                "{general} {equalities}: cost {got} against {want}"
            );
            for (x, want) in dense.x.iter().zip(&reference.x) {
                assert!(
                    (x - want).abs() < 1e-4,
                    "{general} {equalities}: x {x} against {want}"
                );
            }
            for (z, want) in dense.z.iter().zip(&reference.z) {
                assert!(
                    (z - want).abs() < 1e-4 * (1.0 + want.abs()),
                    "{general} {equalities}: z {z} against {want}"
                );
            }
            let x = DVector::from_column_slice(&dense.x);
            let rows = &a * &x;
            for (r, (v, rhs)) in rows.iter().zip(&b).enumerate() {
                let excess = if r < equalities {
                    (v - rhs).abs()
                } else {
                    v - rhs
                };
                assert!(
                    excess < 1e-7,
                    "{general} {equalities}: row {r} off by {excess}"
                );
            }
            assert!(dense.iterations > 0 && dense.iterations < MAX_ITERATIONS);
        }
    }

    #[test]
    fn an_equality_constrained_qp_is_solved_by_the_start_and_an_infeasible_one_is_refused() {
        let (p, q, a, b) = qp(10, 0, 3);
        let equalities_only = DenseQp {
            p: &p as &dyn Hessian,
            q: &q,
            a: &a.rows(0, 3).into_owned(),
            b: &b[..3],
            equalities: 3,
        };
        let sol = solve(&equalities_only).expect("solved");
        assert_eq!(sol.iterations, 0);
        let residual =
            a.rows(0, 3) * DVector::from_column_slice(&sol.x) - DVector::from_column_slice(&b[..3]);
        assert!(residual.amax() < 1e-9);
        // x₀ ≤ −2 and −x₀ ≤ 1 (x₀ ≥ −1): no common point.
        let mut a = a;
        let mut b = b;
        let row = 3 + 1;
        a.row_mut(3).fill(0.0);
        a[(3, 0)] = 1.0;
        b[3] = -2.0;
        assert_eq!(a[(row, 0)], -1.0);
        let infeasible = DenseQp {
            p: &p as &dyn Hessian,
            q: &q,
            a: &a,
            b: &b,
            equalities: 3,
        };
        assert!(solve(&infeasible).is_err());
        assert_eq!(
            clarabel(&p, &q, &a, &b, 3).map(|_| ()).err(),
            Some(QpError::Infeasible)
        );
    }
}
