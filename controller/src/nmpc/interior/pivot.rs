//! One node's pivot of the Newton system of [`super::tree`]: its
//! factorization by the congruence that reads off its inertia (the module
//! doc of `tree` derives it), the columns of its inverse that its parent
//! and the substitution need, and its solve. Shared by the centralized
//! interior point (`tree::factor`) and ALADIN's coupled QP, whose
//! buildings factorize their pivots in every Newton system.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::nmpc::cholesky::{cholesky, settle, solve_by_rows, update};
use crate::nmpc::structured::{negative_count, Structured, StructuredFactor, Unfactored};

/// Q's factorization: dense, or by its structure (a split node of many
/// children, [`Pivot::new_structured`]).
#[derive(Debug, Clone)]
enum QFactor {
    Dense(Cholesky<f64, Dyn>),
    Structured(Box<StructuredFactor>),
}

impl QFactor {
    fn solve_vector(&self, b: &DVector<f64>) -> DVector<f64> {
        match self {
            QFactor::Dense(chol) => chol.solve(b),
            QFactor::Structured(f) => f.solve_vector(b),
        }
    }

    fn solve_matrix(&self, b: DMatrix<f64>) -> DMatrix<f64> {
        match self {
            QFactor::Dense(chol) => cholesky_solve(chol, b),
            QFactor::Structured(f) => f.solve_matrix(&b),
        }
    }
}

/// −S = D + C E Q⁻¹ Eᵀ C factorized: by Cholesky where Q is positive
/// definite (the dense path, and a structure that is), by LU where Q has
/// negative eigenvalues that −S makes up for (then it has as many).
#[derive(Debug, Clone)]
enum SchurFactor {
    Definite(Cholesky<f64, Dyn>),
    Indefinite(nalgebra::LU<f64, Dyn, Dyn>),
}

impl SchurFactor {
    /// −S factorized if M has the inertia of a convex problem given Q's
    /// `q_negatives` negative eigenvalues: by the congruence of the module
    /// doc, In(M) = In(Q) + In(S), so M has n positive and m negative
    /// eigenvalues exactly when −S has `q_negatives` negative ones (and no
    /// zero one).
    /// Err(NotConvex) if it has not, Err(CannotTell) if an eigenvalue is
    /// too near zero to count.
    fn new(minus_s: DMatrix<f64>, q_negatives: usize) -> Result<SchurFactor, Unfactored> {
        if q_negatives == 0 {
            return cholesky(minus_s)
                .map(SchurFactor::Definite)
                .ok_or(Unfactored::NotConvex);
        }
        let eigen = nalgebra::SymmetricEigen::new((&minus_s + minus_s.transpose()) * 0.5);
        if negative_count(&eigen.eigenvalues)? != q_negatives {
            return Err(Unfactored::NotConvex);
        }
        Ok(SchurFactor::Indefinite(minus_s.lu()))
    }

    fn solve_matrix(&self, b: DMatrix<f64>) -> DMatrix<f64> {
        match self {
            SchurFactor::Definite(chol) => cholesky_solve(chol, b),
            SchurFactor::Indefinite(lu) => lu.solve(&b).expect("nonsingular: no zero eigenvalue"),
        }
    }

    fn solve_vector(&self, b: &DVector<f64>) -> DVector<f64> {
        match self {
            SchurFactor::Definite(chol) => chol.solve(b),
            SchurFactor::Indefinite(lu) => lu.solve(b).expect("nonsingular: no zero eigenvalue"),
        }
    }
}

/// One node's factorized pivot M = [A, Eᵀ; E, −D] (A: the node's block of
/// the system with its children's updates, E: its rows on its own inputs,
/// D: its rows' regularization), with the columns of M⁻¹ on its rows that
/// its parent and the substitution need. Everything in it is the node's
/// own: a distributed agent builds it from its data and its children's
/// messages.
#[derive(Debug, Clone)]
pub(crate) struct Pivot {
    /// The node's rows on its own inputs (rows × inputs), and Eᵀ.
    e: DMatrix<f64>,
    et: DMatrix<f64>,
    rho: f64,
    /// C = I − ρ D, diagonal.
    c: DVector<f64>,
    /// Q = A + Eᵀ (2ρ I − ρ² D) E factorized.
    q: QFactor,
    /// Q⁻¹ Eᵀ.
    qe: DMatrix<f64>,
    /// D + C E Q⁻¹ Eᵀ C (= −S) factorized.
    s: SchurFactor,
    /// The rows whose columns of M⁻¹ [0; I] it keeps ([`PivotRows::keeping`]).
    kept: std::ops::Range<usize>,
    /// Those columns of M⁻¹ [0; I]: its input part (inputs × kept rows) and
    /// its multiplier part (rows × kept rows). With B = [0; F] (rows on the
    /// parent's inputs, zero outside the kept rows), M⁻¹ B = [y_u; y_l] F.
    y_u: DMatrix<f64>,
    y_l: DMatrix<f64>,
}

/// A pivot whose Q is not positive definite: the system does not have the
/// inertia of a convex problem (more regularization needed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct WrongInertia {
    /// The block whose pivot failed.
    pub block: usize,
}

/// (L Lᵀ)⁻¹ b for many right-hand sides: the forward solve on L and the
/// backward one on its transpose, on bᵀ so that every update runs along a
/// contiguous row of b (all its columns at once). Every entry sees the same
/// operations in the same order as in nalgebra's column-by-column
/// `solve_lower_triangular_mut` and `solve_upper_triangular_mut` on Lᵀ (the
/// results are the same to the bit); on a pivot's blocks (28 inputs, 24
/// columns) it takes about 60 % of their time.
fn cholesky_solve(chol: &Cholesky<f64, Dyn>, b: DMatrix<f64>) -> DMatrix<f64> {
    solve_by_rows(chol, b, |l, n, x, m| {
        let mut minus = vec![0.0; m];
        for k in (0..n).rev() {
            settle(x, m, k, l[k * n + k], &mut minus);
            for i in 0..k {
                update(&mut x[i * m..(i + 1) * m], l[i * n + k], &minus);
            }
        }
    })
}

/// `m` with its rows scaled by `d`.
fn scale_rows(d: &DVector<f64>, m: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = m.clone();
    for (i, v) in d.iter().enumerate() {
        let mut row = out.row_mut(i);
        row *= *v;
    }
    out
}

/// A pivot's rows E and their regularization D, with the products EᵀE and
/// Eᵀ D E every factorization of the pivot needs, and the rows whose
/// columns of M⁻¹ the pivot keeps (those its parent's update and the
/// substitution read). An interior point factorizes a node's pivot with the
/// same rows in every Newton system: a caller that keeps them (ALADIN's
/// coupled QP) builds them once per QP.
#[derive(Debug, Clone)]
pub(crate) struct PivotRows {
    e: DMatrix<f64>,
    d: DVector<f64>,
    ete: DMatrix<f64>,
    etde: DMatrix<f64>,
    kept: std::ops::Range<usize>,
}

impl PivotRows {
    /// The rows `e` (rows × inputs) and their regularization `d` (> 0),
    /// every row's column of M⁻¹ kept.
    pub fn new(e: DMatrix<f64>, d: DVector<f64>) -> Self {
        let rows = e.nrows();
        Self::keeping(e, d, 0..rows)
    }

    /// The same, only the columns of M⁻¹ of the rows `kept` kept (a
    /// building's rows of its edge toward the center: its mass balances
    /// touch no neighbour, and a third fewer columns cost a third less
    /// of the pivot's last three products).
    pub fn keeping(e: DMatrix<f64>, d: DVector<f64>, kept: std::ops::Range<usize>) -> Self {
        assert!(kept.end <= e.nrows(), "the kept rows are rows of the pivot");
        let ete = e.transpose() * &e;
        let etde = e.transpose() * scale_rows(&d, &e);
        PivotRows {
            e,
            d,
            ete,
            etde,
            kept,
        }
    }
}

impl Pivot {
    /// Factorizes M = [A, Eᵀ; E, −D] (D > 0 diagonal); Err if it does not
    /// have the inertia of a convex problem (Q not positive definite for
    /// any ρ tried).
    pub fn new(a: &DMatrix<f64>, rows: &PivotRows) -> Result<Pivot, WrongInertia> {
        let PivotRows {
            e, d, ete, etde, ..
        } = rows;
        let n = a.nrows();
        let d_max = d.iter().fold(1e-300f64, |m, v| m.max(*v));
        let scale = (0..n).map(|i| a[(i, i)].abs()).fold(1.0, f64::max);
        let e_norm = e.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        // ρ of the order that makes Eᵀ(2ρ − ρ²D)E weigh like the pivot, and
        // ρ D ≪ 1 (C positive).
        let rho_cap = 0.25 / d_max;
        let mut rho = (scale / (e_norm * e_norm)).min(rho_cap);
        let mut q_factor = None;
        for _ in 0..4 {
            // (Eᵀ D E ρ) ρ: ρ² alone overflows when the pivot has no rows.
            let q = a + ete * (2.0 * rho) - (etde * rho) * rho;
            if let Some(chol) = cholesky(q) {
                q_factor = Some(chol);
                break;
            }
            if rho >= rho_cap {
                break;
            }
            rho = (rho * 100.0).min(rho_cap);
        }
        let wrong = WrongInertia { block: usize::MAX };
        let q = q_factor.ok_or(wrong)?;
        Pivot::with_q(QFactor::Dense(q), rows, rho, 0).map_err(|_| wrong)
    }

    /// Factorizes M = [A, Eᵀ; E, −D] for an A known by its structure (a
    /// split node of many children: [`Structured`]), as [`Pivot::new`]
    /// does a dense one; Err(CannotTell) if the structure cannot tell,
    /// Err(NotPositive) if no factorization of Q passed its tests (a no
    /// the dense path may overturn), Err(NotConvex) if Q was factorized
    /// and M has not the inertia of a convex problem (measured on the
    /// stars of 50 and 100 leaves' CMPC: the dense path said the same
    /// every time, 17 of 17).
    pub fn new_structured(a: &Structured, rows: &PivotRows) -> Result<Pivot, Unfactored> {
        let PivotRows { e, d, .. } = rows;
        let diagonal = a.diagonal();
        let d_max = d.iter().fold(1e-300f64, |m, v| m.max(*v));
        let scale = diagonal.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let e_norm = e.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let rho_cap = 0.25 / d_max;
        // ρ = 0 first (Q = A, the rows kept out of the low-rank part), then
        // the dense path's: the rows' weight 2ρ, of the order of A's
        // largest entry, swamps its smallest (2e-4 beside 1e8 on a star),
        // and the Woodbury solve then loses Q⁻¹ Eᵀ to cancellation.
        let mut rhos = vec![0.0];
        let mut rho = (scale / (e_norm * e_norm)).min(rho_cap);
        for _ in 0..4 {
            rhos.push(rho);
            if rho >= rho_cap {
                break;
            }
            rho = (rho * 100.0).min(rho_cap);
        }
        let et = e.transpose();
        for rho in rhos {
            let mut q = a.clone();
            if e.nrows() > 0 && rho > 0.0 {
                let weights = d.map(|v| rho * (2.0 - rho * v));
                let c = DMatrix::from_diagonal(&weights);
                let c_inv = DMatrix::from_diagonal(&weights.map(|v| 1.0 / v));
                q.add_low_rank(&et, &c, &c_inv);
            }
            // Q may be indefinite where the rows make up for it (A's
            // negative curvature on directions the rows hold).
            match q.try_factor_indefinite() {
                Ok((factor, negatives)) => {
                    let q = QFactor::Structured(Box::new(factor));
                    return Pivot::with_q(q, rows, rho, negatives);
                }
                // Another ρ changes the low-rank part only (and Q's
                // factorization says nothing of M's convexity).
                Err(Unfactored::CannotTell | Unfactored::NotConvex) => {
                    return Err(Unfactored::CannotTell)
                }
                Err(Unfactored::NotPositive) => {}
            }
        }
        Err(Unfactored::NotPositive)
    }

    /// The pivot of a factorized Q = A + Eᵀ (2ρ I − ρ² D) E of
    /// `q_negatives` negative eigenvalues.
    fn with_q(
        q: QFactor,
        rows: &PivotRows,
        rho: f64,
        q_negatives: usize,
    ) -> Result<Pivot, Unfactored> {
        let PivotRows { e, d, kept, .. } = rows;
        let c = d.map(|v| 1.0 - rho * v);
        let m = e.nrows();
        let et = e.transpose();
        let qe = q.solve_matrix(et.clone());
        let eqe = e * &qe;
        let mut minus_s = scale_rows(&c, &scale_rows(&c, &eqe).transpose());
        for i in 0..m {
            minus_s[(i, i)] += d[i];
        }
        let s = SchurFactor::new(minus_s, q_negatives)?;
        // The kept columns of M⁻¹ [0; I]: w_λ = −(−S)⁻¹ (I − ρ C E Q⁻¹Eᵀ),
        // w_u = Q⁻¹Eᵀ (ρ I − C w_λ), v_λ = ρ E w_u + w_λ.
        let k = kept.len();
        let identity = DMatrix::identity(m, m).columns(kept.start, k).into_owned();
        let ce = scale_rows(&c, &eqe.columns(kept.start, k).into_owned());
        let w_l = -s.solve_matrix(&identity - ce * rho);
        let y_u = &qe * (&identity * rho - scale_rows(&c, &w_l));
        let y_l = e * &y_u * rho + w_l;
        Ok(Pivot {
            e: e.clone(),
            et,
            rho,
            c,
            q,
            qe,
            s,
            kept: kept.clone(),
            y_u,
            y_l,
        })
    }

    /// M⁻¹ [r_u; r_λ] by the congruence M⁻¹ = Pᵀ M'⁻¹ P, P = [I ρEᵀ; 0 I],
    /// M' = [Q, Eᵀ C; C E, −D], for the right-hand side (`r_u`, `r_l`):
    /// w_λ = −(D + C E Q⁻¹ Eᵀ C)⁻¹ (b_λ − C E Q⁻¹ b_u), w_u = Q⁻¹ (b_u − Eᵀ C w_λ).
    pub fn solve_vector(
        &self,
        r_u: &DVector<f64>,
        r_l: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let pu = r_u + &self.et * r_l * self.rho;
        let qb = self.q.solve_vector(&pu);
        let wl = -self
            .s
            .solve_vector(&(r_l - self.c.component_mul(&(&self.e * &qb))));
        let wu = qb - &self.qe * self.c.component_mul(&wl);
        let vl = &self.e * &wu * self.rho + wl;
        (wu, vl)
    }

    /// The block of M⁻¹'s multiplier part on the rows `rows` (what the
    /// parent's update −Fᵀ Y F needs, F being zero on the other rows;
    /// `rows` within the kept rows).
    pub fn rows_block(&self, rows: std::ops::Range<usize>) -> DMatrix<f64> {
        let column = self.kept_column(&rows);
        self.y_l
            .view((rows.start, column), (rows.len(), rows.len()))
            .into_owned()
    }

    /// The substitution: the node's solution (u, λ) from its forward one
    /// (y_u, y_l) once its rows `rows` (within the kept rows) know
    /// q = F Δu_parent.
    pub fn substitute(
        &self,
        (mut u, mut l): (DVector<f64>, DVector<f64>),
        rows: std::ops::Range<usize>,
        q: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let column = self.kept_column(&rows);
        u -= self.y_u.columns(column, rows.len()) * q;
        l -= self.y_l.columns(column, rows.len()) * q;
        (u, l)
    }

    /// The kept columns of M⁻¹ [0; I]'s multiplier part (rows × kept
    /// rows): the parent's update is −Fᵀ (this) F.
    pub fn multiplier_columns(&self) -> &DMatrix<f64> {
        &self.y_l
    }

    /// Where the kept columns of `rows` start.
    fn kept_column(&self, rows: &std::ops::Range<usize>) -> usize {
        assert!(
            rows.is_empty() || (self.kept.start <= rows.start && rows.end <= self.kept.end),
            "rows {rows:?} outside the kept rows {:?}",
            self.kept
        );
        rows.start.saturating_sub(self.kept.start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmpc::structured::Entries;

    /// A pivot of a building's shape (28 inputs, 8 local rows with a tiny
    /// regularization, 16 edge rows), with a deterministic fill.
    fn building_pivot() -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let (n, m) = (28, 24);
        let value = |i: usize, j: usize, s: f64| ((i * 31 + j * 17) as f64 * s).sin();
        let b = DMatrix::from_fn(n, n, |i, j| value(i, j, 0.37));
        let a = &b * b.transpose() + DMatrix::identity(n, n);
        let e = DMatrix::from_fn(m, n, |i, j| {
            if (i + j) % 3 == 0 {
                value(i, j, 0.11)
            } else {
                0.0
            }
        });
        let d = DVector::from_fn(m, |i, _| if i < 8 { 1e-15 } else { 1e-6 });
        (a, e, d)
    }

    #[test]
    fn the_row_wise_cholesky_solve_is_nalgebras_to_the_bit() {
        let (a, e, _) = building_pivot();
        let chol = a.clone().cholesky().expect("positive definite");
        let mut want = e.transpose();
        chol.l_dirty().solve_lower_triangular_mut(&mut want);
        chol.l_dirty()
            .transpose()
            .solve_upper_triangular_mut(&mut want);
        let got = cholesky_solve(&chol, e.transpose());
        assert_eq!(got, want);
        // And it solves: Q X = Eᵀ.
        assert!((&a * &got - e.transpose()).amax() < 1e-9);
    }

    #[test]
    fn a_pivot_keeping_some_rows_has_those_columns_of_the_full_one() {
        let (a, e, d) = building_pivot();
        let full = Pivot::new(&a, &PivotRows::new(e.clone(), d.clone())).expect("convex");
        let edge = 8..24;
        let kept = Pivot::new(&a, &PivotRows::keeping(e, d, edge.clone())).expect("convex");
        assert_eq!(kept.y_u.ncols(), 16);
        assert_eq!(kept.rows_block(edge.clone()), full.rows_block(edge.clone()));
        let forward = (
            DVector::from_element(28, 0.5),
            DVector::from_element(24, -0.25),
        );
        let q = DVector::from_fn(16, |i, _| i as f64 * 0.1);
        assert_eq!(
            kept.substitute(forward.clone(), edge.clone(), &q),
            full.substitute(forward, edge, &q)
        );
    }

    /// A star's pivot: 40 children's blocks of 3 inputs whose diagonals
    /// run from 2e-4 to 1e8 (a barrier's), a hub of 2 every child touches,
    /// and 2 rows through every child's first input and the hub, barely
    /// regularized.
    fn star_pivot() -> (Structured, PivotRows) {
        star_pivot_with_corner(50.0, false)
    }

    /// [`star_pivot`] whose hub input 120 has the curvature `corner`, with
    /// a third row pinning that input if `pinned`.
    fn star_pivot_with_corner(corner: f64, pinned: bool) -> (Structured, PivotRows) {
        let (children, n) = (40, 122);
        let mut entries: Entries = Vec::new();
        for c in 0..children {
            let grade = 10f64.powf(-3.7 + 12.0 * (c as f64 / (children - 1) as f64));
            let i = 3 * c;
            entries.extend([
                ((i, i), grade),
                ((i + 1, i + 1), 1.0),
                ((i + 2, i + 2), 678.0),
            ]);
            entries.extend([((i, i + 1), 0.1 * grade.min(1.0)), ((i + 1, 120), 0.2)]);
            entries.push(((i + 2, 121), -0.3));
        }
        entries.extend([((120, 120), corner), ((121, 121), 80.0), ((120, 121), 1.0)]);
        let mut a = Structured::new(n, entries);
        a.split_hub(&[120, 121]);
        let m = 2 + usize::from(pinned);
        let e = DMatrix::from_fn(m, n, |r, j| match (r, j) {
            (0, j) if j < 120 && j % 3 == 0 => 1.0,
            (1, j) if j < 120 && j % 3 == 1 => -1.0,
            (0, 120) | (1, 121) => -1.0,
            (2, 120) => 1.0,
            _ => 0.0,
        });
        (a, PivotRows::new(e, DVector::from_element(m, 1e-9)))
    }

    #[test]
    fn a_graded_star_pivot_is_taken_by_its_structure_and_solves_it() {
        let (a, rows) = star_pivot();
        let dense = Pivot::new(&a.to_dense(), &rows).expect("convex");
        let structured = Pivot::new_structured(&a, &rows).expect("convex by its structure too");
        let r_u = DVector::from_fn(a.order(), |i, _| (i as f64 * 0.37).sin());
        let r_l = DVector::from_fn(2, |i, _| 1.0 + i as f64);
        // The residual of M [u; λ] = [r_u; r_l] on the inputs.
        let m = a.to_dense();
        let residual =
            |(u, l): (DVector<f64>, DVector<f64>)| (&m * u + rows.e.transpose() * l - &r_u).amax();
        let dense_residual = residual(dense.solve_vector(&r_u, &r_l));
        let structured_residual = residual(structured.solve_vector(&r_u, &r_l));
        // The dense pivot's ρ (1e8, of A's largest entry) costs it digits:
        // its residual is 1e-4; the structure's, at ρ = 0, is round-off.
        assert!(structured_residual < 1e-12, "{structured_residual:e}");
        assert!(structured_residual < dense_residual, "{dense_residual:e}");
    }

    #[test]
    fn an_indefinite_block_whose_rows_hold_its_negative_curvature_is_taken_by_its_structure() {
        // With the hub's curvature negative, A is indefinite; the rows
        // (which reach the hub) make the pivot the one of a convex problem
        // or not, and the structure must agree with the dense path on
        // which, and solve the same.
        let mut indefinite_taken = 0;
        for (corner, pinned) in [
            (50.0, true),
            (-5.0, false),
            (-0.5, true),
            (-50.0, true),
            (-5e3, true),
        ] {
            let (a, rows) = star_pivot_with_corner(corner, pinned);
            let m = a.to_dense();
            let dense = Pivot::new(&m, &rows);
            let structured = Pivot::new_structured(&a, &rows);

            assert_eq!(structured.is_ok(), dense.is_ok(), "corner {corner}");
            let (Ok(dense), Ok(structured)) = (dense, structured) else {
                continue;
            };
            if m.clone().cholesky().is_none() {
                indefinite_taken += 1;
            }
            let r_u = DVector::from_fn(a.order(), |i, _| (i as f64 * 0.37).sin());
            let rows_count = rows.e.nrows();
            let r_l = DVector::from_fn(rows_count, |i, _| 1.0 + i as f64);
            let residual = |(u, l): (DVector<f64>, DVector<f64>)| {
                let top = (&m * &u + rows.e.transpose() * &l - &r_u).amax();
                let d_l = DVector::from_fn(rows_count, |i, _| rows.d[i] * l[i]);
                let bottom = (&rows.e * &u - d_l - &r_l).amax();
                top.max(bottom)
            };
            let (d, s) = (
                residual(dense.solve_vector(&r_u, &r_l)),
                residual(structured.solve_vector(&r_u, &r_l)),
            );
            assert!(
                s < 1e-10 && s <= d.max(1e-12),
                "corner {corner}: {s:e} against {d:e}"
            );
        }
        assert!(
            indefinite_taken > 0,
            "no case with A indefinite and the pivot convex"
        );
    }

    #[test]
    #[should_panic(expected = "outside the kept rows")]
    fn a_pivot_refuses_the_columns_it_did_not_keep() {
        let (a, e, d) = building_pivot();
        let kept = Pivot::new(&a, &PivotRows::keeping(e, d, 8..24)).expect("convex");
        let _ = kept.rows_block(0..8);
    }
}
