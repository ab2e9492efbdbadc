//! A symmetric matrix known by its structure, S = A + U C Uᵀ: A by its
//! nonzeros, which fall into small blocks of indices, and a part of low
//! rank (U n × r, C r × r symmetric and invertible, given with C⁻¹). The
//! matrices of a split node of many children have this form (a child's
//! few inputs in a block of their own; what reaches every child — the
//! node's states through S = ∂x/∂u, its mass balances, its own inputs —
//! of low rank): factorizing S by its structure costs O(n r²) instead of
//! the dense O(n³).
//!
//! The indices every block touches (a split node's own supply temperature
//! and inflow, which all its children's updates reach) are A's *hub*: A
//! is then an arrowhead, its blocks and a dense border, factorized by the
//! blocks' Choleskys and the hub's Schur complement (exactly as a dense
//! Cholesky that takes the hub last). Kept as a low-rank part instead (X
//! E_hᵀ + E_h Xᵀ), the hub's Schur complement is the small difference of
//! two large numbers inside K, whose eigenvalues lose it: the inertia test
//! then said no to pivots the dense Cholesky found positive definite.
//!
//! [`Structured::factor`] factorizes A so and solves S by the
//! Woodbury identity, S⁻¹ b = A⁻¹ b − Z K⁻¹ Uᵀ A⁻¹ b with Z = A⁻¹ U and
//! K = C⁻¹ + Uᵀ Z, and reads off whether S is positive definite from
//! Haynsworth's inertia additivity on [A, U; Uᵀ, −C⁻¹]: with A
//! nonsingular, In(S) + In(−C⁻¹) = In(A) + In(−K), so S is positive
//! definite exactly when K has as many negative eigenvalues as C and A
//! together, and none zero. A's blocks must be positive definite; its
//! negative eigenvalues are then those of the hub's Schur complement.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, SymmetricEigen, LU};

/// A symmetric matrix's nonzeros (i ≤ j; an off-diagonal entry stands for
/// both triangles; repeated entries add).
pub(crate) type Entries = Vec<((usize, usize), f64)>;

/// The largest block of indices A may have: beyond it the blocks are no
/// cheaper than the dense matrix.
const MAX_BLOCK: usize = 96;

/// S = A + U C Uᵀ (module doc).
#[derive(Debug, Clone)]
pub(crate) struct Structured {
    n: usize,
    entries: Entries,
    u: DMatrix<f64>,
    c: DMatrix<f64>,
    c_inv: DMatrix<f64>,
    /// The border of the arrowhead ([`Structured::split_hub`]), sorted.
    hub: Vec<usize>,
}

/// Disjoint sets of indices, joined by a pattern of nonzeros.
pub(crate) fn blocks_of(n: usize, pairs: impl Iterator<Item = (usize, usize)>) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (i, j) in pairs {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut index = vec![usize::MAX; n];
    let mut blocks: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        let r = root(&mut parent, i);
        if index[r] == usize::MAX {
            index[r] = blocks.len();
            blocks.push(Vec::new());
        }
        blocks[index[r]].push(i);
    }
    blocks
}

/// Entries of a row below this fraction of the row's largest are
/// round-off ([`reached_columns`]).
const ROUND_OFF: f64 = 1e-13;

/// A neighbour's update −Fᵀ Y F (F: its rows on this node's inputs, Y
/// symmetrized) as entries on the columns F reaches, and those columns
/// (each node counts how many neighbours reach a column: those reached
/// by more than one are its hub, `Structured::split_hub`).
pub(crate) fn update_entries(f: &DMatrix<f64>, y: &DMatrix<f64>) -> (Vec<usize>, Entries) {
    let columns = reached_columns(f);
    let fc = f.select_columns(&columns);
    let update = fc.transpose() * y * &fc;
    let mut entries = Vec::new();
    for (x, &i) in columns.iter().enumerate() {
        for (z, &j) in columns.iter().enumerate().skip(x) {
            entries.push(((i, j), -0.5 * (update[(x, z)] + update[(z, x)])));
        }
    }
    (columns, entries)
}

/// nalgebra multiplies dynamic matrices in `matrixmultiply`'s kernels
/// when the product's rows and columns and its inner dimension all
/// exceed 5, by its own loop otherwise.
const KERNEL_FROM: usize = 6;

/// The columns of F that hold a nonzero entry, with as many more (the
/// first others) as make them [`KERNEL_FROM`] (or all of F's), ascending.
/// A product with F on them gives each entry of the product with all of F
/// bit for bit: the other columns add exact zeros only, and the product
/// takes nalgebra's same path (`matrixmultiply`'s kernel sums every entry
/// over the inner dimension in order, whatever the outer sizes). A
/// junction's rows toward a child reach 8–32 of its 40–76 inputs.
pub(crate) fn nonzero_columns(f: &DMatrix<f64>) -> Vec<usize> {
    let n = f.ncols();
    let mut nonzero: Vec<bool> = (0..n)
        .map(|j| f.column(j).iter().any(|v| *v != 0.0))
        .collect();
    let mut count = nonzero.iter().filter(|&&z| z).count();
    for z in nonzero.iter_mut() {
        if count >= KERNEL_FROM {
            break;
        }
        if !*z {
            *z = true;
            count += 1;
        }
    }
    (0..n).filter(|&j| nonzero[j]).collect()
}

/// `a` −= `update` on the rows and columns `columns` (update's rows and
/// columns in that order).
pub(crate) fn subtract_on(a: &mut DMatrix<f64>, columns: &[usize], update: &DMatrix<f64>) {
    for (z, &j) in columns.iter().enumerate() {
        for (x, &i) in columns.iter().enumerate() {
            a[(i, j)] -= update[(x, z)];
        }
    }
}

/// Adds `entries` (each (i, j) once, i ≤ j) to the symmetric dense `s`,
/// on both sides of the diagonal.
pub(crate) fn add_symmetric(s: &mut DMatrix<f64>, entries: &[((usize, usize), f64)]) {
    for &((i, j), v) in entries {
        s[(i, j)] += v;
        if i != j {
            s[(j, i)] += v;
        }
    }
}

/// The columns a neighbour's rows F reach (its update Fᵀ Y F touches
/// them): those with an entry above [`ROUND_OFF`] of its row's largest.
/// The rest are the round-off of the states' sensitivities (1e-32 of a
/// row where the exact value is 0): kept, they made every child's update
/// of a star's center reach every input of a step.
fn reached_columns(f: &DMatrix<f64>) -> Vec<usize> {
    let largest: Vec<f64> = f.row_iter().map(|r| r.amax()).collect();
    (0..f.ncols())
        .filter(|&j| {
            f.column(j)
                .iter()
                .zip(&largest)
                .any(|(v, m)| v.abs() > ROUND_OFF * m)
        })
        .collect()
}

impl Structured {
    /// A of `n` indices by its `entries`, no low-rank part yet.
    pub fn new(n: usize, entries: Entries) -> Structured {
        Structured {
            n,
            entries,
            u: DMatrix::zeros(n, 0),
            c: DMatrix::zeros(0, 0),
            c_inv: DMatrix::zeros(0, 0),
            hub: Vec::new(),
        }
    }

    /// The order n.
    #[cfg(test)]
    pub fn order(&self) -> usize {
        self.n
    }

    /// Adds U_k C_k U_kᵀ (C_k⁻¹ given).
    pub fn add_low_rank(&mut self, u: &DMatrix<f64>, c: &DMatrix<f64>, c_inv: &DMatrix<f64>) {
        let (r0, r) = (self.u.ncols(), u.ncols());
        let mut wide = DMatrix::zeros(self.n, r0 + r);
        wide.columns_mut(0, r0).copy_from(&self.u);
        wide.columns_mut(r0, r).copy_from(u);
        self.u = wide;
        let grow = |old: &DMatrix<f64>, new: &DMatrix<f64>| {
            let mut m = DMatrix::zeros(r0 + r, r0 + r);
            m.view_mut((0, 0), (r0, r0)).copy_from(old);
            m.view_mut((r0, r0), (r, r)).copy_from(new);
            m
        };
        self.c = grow(&self.c, c);
        self.c_inv = grow(&self.c_inv, c_inv);
    }

    /// Adds entries to A.
    pub fn add_entries(&mut self, entries: impl IntoIterator<Item = ((usize, usize), f64)>) {
        self.entries.extend(entries);
    }

    /// Makes the indices `hub` the border of an arrowhead: A's blocks are
    /// then joined without them (the hub does not join every block it
    /// touches into one), and the factorization eliminates the hub last,
    /// by its Schur complement H = A_hh − A_hb A_bb⁻¹ A_bh. The matrix is
    /// unchanged.
    pub fn split_hub(&mut self, hub: &[usize]) {
        let mut hub = hub.to_vec();
        hub.sort_unstable();
        hub.dedup();
        self.hub = hub;
    }

    /// S's diagonal.
    pub fn diagonal(&self) -> DVector<f64> {
        let mut d = DVector::zeros(self.n);
        for &((i, j), v) in &self.entries {
            if i == j {
                d[i] += v;
            }
        }
        let uc = &self.u * &self.c;
        for i in 0..self.n {
            d[i] += uc.row(i).dot(&self.u.row(i));
        }
        d
    }

    /// S x.
    pub fn times(&self, x: &DVector<f64>) -> DVector<f64> {
        let m = DMatrix::from_column_slice(x.len(), 1, x.as_slice());
        DVector::from_column_slice(self.times_matrix(&m).as_slice())
    }

    /// S X.
    fn times_matrix(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let mut y = &self.u * (&self.c * self.u.tr_mul(x));
        for c in 0..x.ncols() {
            let (xc, mut yc) = (x.column(c), y.column_mut(c));
            for &((i, j), v) in &self.entries {
                yc[i] += v * xc[j];
                if i != j {
                    yc[j] += v * xc[i];
                }
            }
        }
        y
    }

    /// S as a dense matrix (what the tests compare with, and the dense
    /// path of a structure that does not pay).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let mut s = &self.u * &self.c * self.u.transpose();
        add_symmetric(&mut s, &self.entries);
        s
    }

    /// Where every index sits: in the hub (its place there), or not.
    fn hub_slots(&self) -> Vec<Option<usize>> {
        let mut slot = vec![None; self.n];
        for (k, &i) in self.hub.iter().enumerate() {
            slot[i] = Some(k);
        }
        slot
    }

    /// A's blocks of indices outside the hub.
    fn blocks(&self) -> Vec<Vec<usize>> {
        let slot = self.hub_slots();
        let inside = |&((i, j), _): &((usize, usize), f64)| slot[i].is_none() && slot[j].is_none();
        let mut blocks = blocks_of(
            self.n,
            self.entries
                .iter()
                .filter(|e| inside(e))
                .map(|&((i, j), _)| (i, j)),
        );
        blocks.retain(|b| slot[b[0]].is_none());
        blocks
    }

    /// Whether A's blocks (and its hub) are small enough for the structure
    /// to pay.
    pub fn blocks_fit(&self) -> bool {
        self.fit(&self.blocks())
    }

    /// Whether these blocks and the hub are small enough.
    fn fit(&self, blocks: &[Vec<usize>]) -> bool {
        self.hub.len() <= MAX_BLOCK && blocks.iter().all(|b| b.len() <= MAX_BLOCK)
    }

    /// S factorized, if it is positive definite and A's blocks are small
    /// (module doc).
    pub fn factor(&self) -> Option<StructuredFactor> {
        self.try_factor().ok()
    }

    /// [`Structured::factor`], saying why not ([`Unfactored`]).
    pub fn try_factor(&self) -> Result<StructuredFactor, Unfactored> {
        match self.try_factor_indefinite()? {
            (factor, 0) => Ok(factor),
            _ => Err(Unfactored::NotPositive),
        }
    }

    /// The factorization of a nonsingular S whatever its inertia, with the
    /// number of its negative eigenvalues (by Haynsworth, from A's, C's
    /// and K's): its solves hold as well, and a pivot whose rows make up
    /// for those negatives takes it ([`crate::nmpc::Pivot::new_structured`]).
    pub fn try_factor_indefinite(&self) -> Result<(StructuredFactor, usize), Unfactored> {
        let blocks = self.blocks();
        if !self.fit(&blocks) {
            return Err(Unfactored::CannotTell);
        }
        let slot = self.hub_slots();
        let mut at = vec![(0, 0); self.n];
        for (b, members) in blocks.iter().enumerate() {
            for (k, &i) in members.iter().enumerate() {
                at[i] = (b, k);
            }
        }
        let h = self.hub.len();
        let mut dense: Vec<DMatrix<f64>> = blocks
            .iter()
            .map(|b| DMatrix::zeros(b.len(), b.len()))
            .collect();
        // A_bh (n × h, zero on the hub's rows) and A_hh.
        let mut border = DMatrix::zeros(self.n, h);
        let mut corner = DMatrix::zeros(h, h);
        for &((i, j), v) in &self.entries {
            match (slot[i], slot[j]) {
                (None, None) => {
                    let ((b, ki), (_, kj)) = (at[i], at[j]);
                    dense[b][(ki, kj)] += v;
                    if i != j {
                        dense[b][(kj, ki)] += v;
                    }
                }
                (Some(k), None) => border[(j, k)] += v,
                (None, Some(k)) => border[(i, k)] += v,
                (Some(k), Some(l)) => {
                    corner[(k, l)] += v;
                    if k != l {
                        corner[(l, k)] += v;
                    }
                }
            }
        }
        let factors = dense
            .into_iter()
            .map(crate::nmpc::cholesky::cholesky)
            .collect::<Option<Vec<_>>>()
            .ok_or(Unfactored::CannotTell)?;
        let mut factor = StructuredFactor {
            blocks,
            factors,
            hub: self.hub.clone(),
            border: DMatrix::zeros(self.n, 0),
            border_solved: DMatrix::zeros(self.n, 0),
            schur: None,
            matrix: self.clone(),
            z: DMatrix::zeros(0, 0),
            lu: None,
        };
        // The hub's Schur complement may be indefinite (the curvature of
        // the node's own products ṁ_F T_in) where S is not: A's inertia is
        // then the blocks' n − |hub| positives and H's.
        let mut hub_negative = 0;
        if h > 0 {
            let solved = factor.block_solve(&border);
            let schur = &corner - border.tr_mul(&solved);
            let eigen = SymmetricEigen::new((&schur + schur.transpose()) * 0.5);
            hub_negative = negative_count(&eigen.eigenvalues)?;
            factor.schur = Some(eigen);
            factor.border = border;
            factor.border_solved = solved;
        }
        if self.u.ncols() == 0 {
            return Ok((factor, hub_negative));
        }
        let z = factor.arrow_solve(&self.u);
        let k = &self.c_inv + self.u.tr_mul(&z);
        let k = (&k + k.transpose()) * 0.5;
        let k_positive = positive_eigenvalues(&k);
        let c_positive = positive_eigenvalues(&((&self.c + self.c.transpose()) * 0.5));
        // S's negatives: A's (the hub's) and K's positives less C's.
        let Some(negative) = (hub_negative + k_positive).checked_sub(c_positive) else {
            return Err(Unfactored::CannotTell);
        };
        factor.z = z;
        factor.lu = Some(k.lu());
        // K's small eigenvalues may be lost to rounding (a star's: 1e-9
        // beside 1e5), and with them the solve: a probe's residual, b = S 1
        // solved, must be of the rounding a dense Cholesky leaves (its
        // backward error, the residual over S's largest entry — its
        // diagonal's — times x's).
        let ones = DVector::from_element(self.n, 1.0);
        let b = self.times(&ones);
        let x = factor.solve_vector(&b);
        let largest = self.diagonal().amax();
        let error = (self.times(&x) - &b).amax() / (largest * x.amax());
        if error.is_nan() || error > PROBE_ERROR {
            return Err(Unfactored::NotPositive);
        }
        Ok((factor, negative))
    }
}

/// Why a [`Structured`] was not factorized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unfactored {
    /// The structure cannot tell: A's blocks (or its hub) are too large,
    /// a block is not positive definite, or the hub's Schur complement is
    /// too near singular (the inertia test needs A's inertia).
    CannotTell,
    /// S is not positive definite by K's inertia, or its solve is not
    /// accurate (K too near singular for its inertia to be read).
    NotPositive,
    /// Q was factorized with its inertia, and the pivot's rows' Schur
    /// complement shows that M has not the inertia of a convex problem
    /// ([`crate::nmpc::Pivot::new_structured`]): the count the dense path
    /// would make.
    NotConvex,
}

/// The count of negative `eigenvalues` (of a symmetric matrix);
/// Err(CannotTell) if one is within 1e-13 of the largest magnitude of
/// zero, or they are not finite: an inertia that cannot be read.
pub(crate) fn negative_count(eigenvalues: &DVector<f64>) -> Result<usize, Unfactored> {
    let top = eigenvalues.amax();
    if !top.is_finite() || eigenvalues.iter().any(|l| l.abs() <= 1e-13 * top) {
        return Err(Unfactored::CannotTell);
    }
    Ok(eigenvalues.iter().filter(|l| **l < 0.0).count())
}

/// A symmetric matrix's count of positive eigenvalues.
fn positive_eigenvalues(m: &DMatrix<f64>) -> usize {
    let eigen = SymmetricEigen::new(m.clone());
    eigen.eigenvalues.iter().filter(|l| **l > 0.0).count()
}

/// The largest backward error of the probe's solve a factorization may
/// leave.
const PROBE_ERROR: f64 = 1e-12;

/// A nonsingular [`Structured`] factorized (positive definite unless
/// [`Structured::try_factor_indefinite`] said otherwise).
#[derive(Debug, Clone)]
pub(crate) struct StructuredFactor {
    /// A's blocks outside the hub, factorized.
    blocks: Vec<Vec<usize>>,
    factors: Vec<Cholesky<f64, Dyn>>,
    /// The hub, A_bh (n × h, zero on the hub's rows), A_bb⁻¹ A_bh and the
    /// hub's Schur complement by its eigenvalues (none without a hub).
    hub: Vec<usize>,
    border: DMatrix<f64>,
    border_solved: DMatrix<f64>,
    schur: Option<SymmetricEigen<f64, Dyn>>,
    /// S itself (its solves are refined by their residual).
    matrix: Structured,
    /// A⁻¹ U.
    z: DMatrix<f64>,
    /// K = C⁻¹ + Uᵀ A⁻¹ U (none without a low-rank part).
    lu: Option<LU<f64, Dyn, Dyn>>,
}

impl StructuredFactor {
    /// A_bb⁻¹ B on the rows outside the hub, block by block (zero on the
    /// hub's rows).
    fn block_solve(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(b.nrows(), b.ncols());
        for (members, chol) in self.blocks.iter().zip(&self.factors) {
            let part = DMatrix::from_fn(members.len(), b.ncols(), |k, c| b[(members[k], c)]);
            let solved = chol.solve(&part);
            for (k, &i) in members.iter().enumerate() {
                out.row_mut(i).copy_from(&solved.row(k));
            }
        }
        out
    }

    /// A⁻¹ B: the blocks, then the hub by its Schur complement H,
    /// x_h = H⁻¹ (b_h − A_hbᵀ A_bb⁻¹ b_b), x_b = A_bb⁻¹ b_b − A_bb⁻¹ A_bh x_h.
    fn arrow_solve(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let mut y = self.block_solve(b);
        let Some(schur) = &self.schur else {
            return y;
        };
        let on_hub = b.select_rows(&self.hub) - self.border.tr_mul(&y);
        let mut x_h = schur.eigenvectors.tr_mul(&on_hub);
        for (mut row, l) in x_h.row_iter_mut().zip(schur.eigenvalues.iter()) {
            row /= *l;
        }
        let x_h = &schur.eigenvectors * x_h;
        y -= &self.border_solved * &x_h;
        for (k, &i) in self.hub.iter().enumerate() {
            y.row_mut(i).copy_from(&x_h.row(k));
        }
        y
    }

    /// S⁻¹ B, refined once by its residual B − S X: the Woodbury
    /// identity subtracts terms larger than its result where the low-rank
    /// part outweighs A, and ALADIN's rounds feel what that leaves.
    pub fn solve_matrix(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let x = self.solve_once(b);
        let residual = b - self.matrix.times_matrix(&x);
        x + self.solve_once(&residual)
    }

    /// S⁻¹ B by the Woodbury identity.
    fn solve_once(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let y = self.arrow_solve(b);
        match &self.lu {
            None => y,
            Some(lu) => {
                let t = self.matrix.u.tr_mul(&y);
                let s = lu
                    .solve(&t)
                    .unwrap_or_else(|| DMatrix::zeros(t.nrows(), t.ncols()));
                y - &self.z * s
            }
        }
    }

    /// S⁻¹ b.
    pub fn solve_vector(&self, b: &DVector<f64>) -> DVector<f64> {
        let m = DMatrix::from_column_slice(b.len(), 1, b.as_slice());
        DVector::from_column_slice(self.solve_matrix(&m).as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_update_on_the_nonzero_columns_is_the_dense_one_to_the_bit() {
        // F of 16 rows (4 K) or 4 (a horizon of 1) on 20–76 inputs,
        // reaching 1 to all of them; Y with entries of mixed magnitude.
        for (m, n) in [(16, 20), (16, 76), (4, 40), (24, 52)] {
            let y = DMatrix::from_fn(m, m, |i, j| ((i * 13 + j * 7) as f64 * 0.71).sin() * 1e3);
            for every in [1, 2, 5, 9, n] {
                let f = DMatrix::from_fn(m, n, |i, j| {
                    if j % every == 0 && (i + j) % 3 != 1 {
                        ((i * 5 + j * 3) as f64 * 0.29).cos() * 10f64.powi((j % 5) as i32 - 2)
                    } else {
                        0.0
                    }
                });
                let columns = nonzero_columns(&f);
                assert!(columns.len() >= KERNEL_FROM.min(n));
                let fc = f.select_columns(&columns);
                let a = DMatrix::from_fn(n, n, |i, j| ((i + j) as f64 * 0.13).sin());
                // ALADIN's association, (Fᵀ Y) F, and CMPC's, Fᵀ (Y F).
                let mut dense = a.clone();
                dense -= f.transpose() * &y * &f;
                let mut on = a.clone();
                subtract_on(&mut on, &columns, &(fc.transpose() * &y * &fc));
                assert_eq!(on, dense, "(FᵀY)F, {m} × {n}, every {every}");
                let mut dense = a.clone();
                dense -= f.transpose() * (&y * &f);
                let mut on = a.clone();
                subtract_on(&mut on, &columns, &(fc.transpose() * (&y * &fc)));
                assert_eq!(on, dense, "Fᵀ(YF), {m} × {n}, every {every}");
            }
        }
    }

    /// `children` blocks of 3 indices (one off-diagonal pair each) and
    /// `own` more, a dense low-rank part of `r` columns with an indefinite C.
    fn example(children: usize, own: usize, r: usize) -> Structured {
        let n = 3 * children + own;
        let value = |i: usize, j: usize, s: f64| ((i * 31 + j * 17 + 5) as f64 * s).sin();
        let mut entries: Entries = (0..n)
            .map(|i| ((i, i), 50.0 + 10.0 * value(i, i, 0.3).abs()))
            .collect();
        entries.extend((0..children).map(|c| ((3 * c + 1, 3 * c + 2), 2.0 * value(c, 1, 0.7))));
        let mut s = Structured::new(n, entries);
        let u = DMatrix::from_fn(n, 2 * r, |i, j| 0.3 * value(i, j, 0.11));
        let b = DMatrix::from_fn(r, r, |i, j| value(i, j, 0.19));
        let h = &b * b.transpose();
        let mut c = DMatrix::zeros(2 * r, 2 * r);
        let mut c_inv = DMatrix::zeros(2 * r, 2 * r);
        c.view_mut((0, 0), (r, r)).copy_from(&h);
        c_inv.view_mut((r, r), (r, r)).copy_from(&(-h.clone()));
        for i in 0..r {
            c[(i, r + i)] = 1.0;
            c[(r + i, i)] = 1.0;
            c_inv[(i, r + i)] = 1.0;
            c_inv[(r + i, i)] = 1.0;
        }
        s.add_low_rank(&u, &c, &c_inv);
        s
    }

    #[test]
    fn a_structured_solve_is_the_dense_one() {
        let s = example(40, 8, 6);
        let dense = s.to_dense();
        let x = DVector::from_fn(s.order(), |i, _| (i as f64 * 0.21).cos());
        assert!((s.times(&x) - &dense * &x).amax() < 1e-9);
        let diagonal = s.diagonal();
        for i in 0..s.order() {
            assert!((diagonal[i] - dense[(i, i)]).abs() < 1e-9);
        }
        let want = dense.cholesky().expect("positive definite").solve(&x);
        let got = s.factor().expect("positive definite").solve_vector(&x);
        assert!((&got - &want).amax() < 1e-9 * (1.0 + want.amax()));
    }

    #[test]
    fn the_inertia_test_agrees_with_the_dense_cholesky() {
        for scale in [1.0, 1e3, 1e5] {
            let mut s = example(10, 4, 3);
            // A negative direction of the low-rank part, of growing weight.
            let u = DMatrix::from_fn(s.order(), 1, |i, _| ((i * 7) as f64 * 0.3).cos());
            s.add_low_rank(
                &u,
                &DMatrix::from_element(1, 1, -scale),
                &DMatrix::from_element(1, 1, -1.0 / scale),
            );
            let dense_pd = s.to_dense().cholesky().is_some();
            assert_eq!(s.factor().is_some(), dense_pd, "scale {scale}");
        }
    }

    #[test]
    fn a_hub_split_off_leaves_the_matrix_as_it_was() {
        let mut s = example(6, 4, 2);
        // Every child block touches the hub 18, 19.
        s.add_entries((0..6).flat_map(|c| [((3 * c, 18), 0.5), ((3 * c + 2, 19), -0.25)]));
        let before = s.to_dense();
        s.split_hub(&[18, 19]);
        assert!((s.to_dense() - &before).amax() < 1e-12);
        let blocks = s.blocks();
        assert!(blocks.iter().all(|b| b.len() <= 3), "{blocks:?}");
        let x = DVector::from_fn(s.order(), |i, _| i as f64);
        let want = before.cholesky().expect("positive definite").solve(&x);
        let got = s.factor().expect("positive definite").solve_vector(&x);
        assert!((&got - &want).amax() < 1e-9 * (1.0 + want.amax()));
    }

    /// A hub coupled so strongly to 40 soft blocks that its Schur
    /// complement (`margin`) is about 1e-6 of its diagonal, with a
    /// positive low-rank part of `rank` 0 or 1.
    fn strong_hub(margin: f64, rank: usize) -> Structured {
        let (children, n) = (40, 121);
        let mut entries: Entries = Vec::new();
        for c in 0..children {
            let d = 1e-3 * (1.0 + (c as f64 * 0.37).sin().abs());
            entries.extend([((3 * c, 3 * c), d), ((3 * c + 1, 3 * c + 1), 2.0 * d)]);
            entries.extend([((3 * c + 2, 3 * c + 2), 1.0), ((3 * c, 3 * c + 1), 0.5 * d)]);
            entries.push(((3 * c, 120), 1.0 + 0.1 * c as f64));
        }
        let mut s = Structured::new(n, entries);
        let dense = s.to_dense();
        let blocks = dense.view((0, 0), (120, 120)).into_owned();
        let border = dense.view((0, 120), (120, 1)).into_owned();
        let schur = border.tr_mul(&blocks.cholesky().expect("blocks").solve(&border))[(0, 0)];
        s.add_entries([((120, 120), schur + margin)]);
        let u = DMatrix::from_fn(n, rank, |i, _| (i as f64 * 0.7).cos());
        let c = DMatrix::identity(rank, rank);
        s.add_low_rank(&u, &c, &c);
        s.split_hub(&[120]);
        s
    }

    #[test]
    fn a_strongly_coupled_hub_keeps_the_inertia_of_the_dense_cholesky() {
        let s = strong_hub(1e-1, 1);
        let dense = s.to_dense();
        let x = DVector::from_fn(s.order(), |i, _| (i as f64 * 0.21).cos());
        let want = dense.cholesky().expect("positive definite").solve(&x);
        let got = s
            .factor()
            .expect("positive definite by its structure too")
            .solve_vector(&x);
        assert!(
            (&got - &want).amax() < 1e-6 * want.amax(),
            "{}",
            (&got - &want).amax()
        );
        let not = strong_hub(-1e-1, 0);
        assert!(not.to_dense().cholesky().is_none());
        assert!(not.factor().is_none());
    }

    #[test]
    fn an_indefinite_hub_made_definite_by_the_low_rank_part_is_told_apart() {
        // The hub's Schur complement is −0.1; a low-rank part w e_h e_hᵀ
        // makes S positive definite for w > 0.1 only.
        for w in [0.02, 0.05, 0.2, 0.5, 3.0] {
            let mut s = strong_hub(-1e-1, 0);
            let u = DMatrix::from_fn(s.order(), 1, |i, _| if i == 120 { 1.0 } else { 0.0 });
            s.add_low_rank(
                &u,
                &DMatrix::from_element(1, 1, w),
                &DMatrix::from_element(1, 1, 1.0 / w),
            );
            let dense_pd = s.to_dense().cholesky().is_some();
            assert_eq!(dense_pd, w > 0.1, "weight {w}");
            assert_eq!(s.factor().is_some(), dense_pd, "weight {w}");
        }
    }

    #[test]
    fn blocks_join_what_a_pattern_connects() {
        let blocks = blocks_of(6, [(0, 2), (2, 4), (3, 3)].into_iter());
        assert_eq!(blocks, vec![vec![0, 2, 4], vec![1], vec![3], vec![5]]);
    }
}
