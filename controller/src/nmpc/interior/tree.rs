//! The interior-point method's Newton system, solved by elimination along a
//! tree of blocks (SPEC §6.2, §6.3's "sweep"):
//!
//! ```text
//! [ A    Eᵀ   ] [Δu]   [r_u]
//! [ E   −δ_c I] [Δλ] = [r_λ]
//! ```
//!
//! A is block-diagonal over the model's blocks (a network's buildings: the
//! reduced Lagrangian Hessian plus the barrier terms), and every row of E
//! touches one block or two blocks that are neighbours in a tree (a
//! network's edges). Each row is assigned to its block, or for an edge row
//! to the edge's child. Blocks are eliminated children first: node b's
//! pivot is
//!
//! ```text
//! M_b = [ A_b + Σ_children updates   E_bᵀ ]     (E_b: node b's rows on its own inputs,
//!       [ E_b                      −δ_c I ]      F_b: the same rows on the parent's inputs)
//! ```
//!
//! and it sends its parent the update −B_bᵀ M_b⁻¹ B_b, B_b = [0; F_b] (a
//! positive semidefinite term on the parent's inputs along the edge: the
//! child's best response). By Haynsworth's inertia additivity the inertia
//! of the whole system is the sum of the pivots' inertias, so the system
//! has the inertia of a convex problem (n positive, m negative eigenvalues:
//! the Hessian positive definite on the constraints' null space) when every
//! pivot has (n_b, m_b). A pivot's inertia is read off a congruence,
//!
//! ```text
//! P M_b Pᵀ = [ A_b + ρ' E_bᵀE_b   c E_bᵀ ]     P = [I ρE_bᵀ; 0 I],  ρ' = 2ρ − ρ²δ_c,  c = 1 − ρδ_c
//!            [ c E_b             −δ_c I ]
//! ```
//!
//! which is quasi-definite when Q_b = A_b + ρ' E_bᵀE_b is positive definite:
//! one Cholesky factorization tells, and the directions of A_b that the
//! node's own rows constrain (a building's copies of its neighbours'
//! quantities) need no regularization. The solve is one sweep from the
//! leaves to the roots (right-hand sides) and one back (substitution).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// A constraint row in the reduced (input) space: its coefficients on the
/// inputs of one block, or of two blocks.
#[derive(Debug, Clone)]
pub(crate) struct ReducedRow {
    /// (block, coefficients on that block's inputs).
    pub parts: Vec<(usize, DVector<f64>)>,
}

/// Why the rows do not form a tree of blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct NotATree;

/// The blocks as a forest: every block's parent, an elimination order with
/// children before parents, and the rows each node eliminates.
#[derive(Debug, Clone)]
pub(crate) struct BlockTree {
    parent: Vec<Option<usize>>,
    post_order: Vec<usize>,
    node_rows: Vec<Vec<usize>>,
}

impl BlockTree {
    /// The forest of `blocks` blocks joined by the two-block rows of `rows`,
    /// rooted at the lowest block of each component.
    pub fn new(blocks: usize, rows: &[ReducedRow]) -> Result<Self, NotATree> {
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); blocks];
        for row in rows {
            match row.parts.as_slice() {
                [_] => {}
                [(a, _), (b, _)] if a != b => {
                    if !neighbours[*a].contains(b) {
                        neighbours[*a].push(*b);
                        neighbours[*b].push(*a);
                    }
                }
                _ => return Err(NotATree),
            }
        }
        let mut parent = vec![None; blocks];
        let mut seen = vec![false; blocks];
        let mut pre_order = Vec::with_capacity(blocks);
        for root in 0..blocks {
            if seen[root] {
                continue;
            }
            seen[root] = true;
            let mut stack = vec![root];
            while let Some(b) = stack.pop() {
                pre_order.push(b);
                let mut next: Vec<usize> = neighbours[b].clone();
                next.sort_unstable();
                for c in next.into_iter().rev() {
                    if Some(c) == parent[b] {
                        continue;
                    }
                    if seen[c] {
                        // A second path to c: a cycle.
                        return Err(NotATree);
                    }
                    seen[c] = true;
                    parent[c] = Some(b);
                    stack.push(c);
                }
            }
        }
        let mut node_rows = vec![Vec::new(); blocks];
        for (r, row) in rows.iter().enumerate() {
            let owner = match row.parts.as_slice() {
                [(a, _)] => *a,
                [(a, _), (b, _)] => {
                    if parent[*b] == Some(*a) {
                        *b
                    } else if parent[*a] == Some(*b) {
                        *a
                    } else {
                        return Err(NotATree);
                    }
                }
                _ => return Err(NotATree),
            };
            node_rows[owner].push(r);
        }
        Ok(BlockTree {
            parent,
            post_order: pre_order.into_iter().rev().collect(),
            node_rows,
        })
    }

    /// Every block's parent.
    #[cfg(test)]
    pub fn parent(&self, b: usize) -> Option<usize> {
        self.parent[b]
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
    /// Cholesky of Q = A + Eᵀ (2ρ I − ρ² D) E.
    q: Cholesky<f64, Dyn>,
    /// Q⁻¹ Eᵀ.
    qe: DMatrix<f64>,
    /// Cholesky of D + C E Q⁻¹ Eᵀ C (= −S).
    s: Cholesky<f64, Dyn>,
    /// The rows whose columns of M⁻¹ [0; I] it keeps ([`PivotRows::keeping`]).
    kept: std::ops::Range<usize>,
    /// Those columns of M⁻¹ [0; I]: its input part (inputs × kept rows) and
    /// its multiplier part (rows × kept rows). With B = [0; F] (rows on the
    /// parent's inputs, zero outside the kept rows), M⁻¹ B = [y_u; y_l] F.
    y_u: DMatrix<f64>,
    y_l: DMatrix<f64>,
}

/// The factorization of the whole system.
#[derive(Debug, Clone)]
pub(crate) struct Factor {
    nodes: Vec<Pivot>,
    /// Every node's rows on its parent's inputs.
    f: Vec<DMatrix<f64>>,
}

/// A pivot whose Q is not positive definite: the system does not have the
/// inertia of a convex problem (more regularization needed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct WrongInertia {
    /// The block whose pivot failed.
    pub block: usize,
}

/// The coefficient matrix of `rows` (indices into `all`) on block `block`'s
/// `n` inputs.
fn coefficients(all: &[ReducedRow], rows: &[usize], block: usize, n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(rows.len(), n);
    for (i, &r) in rows.iter().enumerate() {
        for (b, coef) in &all[r].parts {
            if *b == block {
                m.row_mut(i).copy_from(&coef.transpose());
            }
        }
    }
    m
}

/// (L Lᵀ)⁻¹ b for many right-hand sides: the forward solve on L and the
/// backward one on its transpose, on bᵀ so that every update runs along a
/// contiguous row of b (all its columns at once). Every entry sees the same
/// operations in the same order as in nalgebra's column-by-column
/// `solve_lower_triangular_mut` and `solve_upper_triangular_mut` on Lᵀ (the
/// results are the same to the bit); on a pivot's blocks (28 inputs, 24
/// columns) it takes about 60 % of their time.
fn cholesky_solve(chol: &Cholesky<f64, Dyn>, b: DMatrix<f64>) -> DMatrix<f64> {
    let l = chol.l_dirty();
    let n = l.nrows();
    let m = b.ncols();
    if n == 0 || m == 0 {
        return b;
    }
    let mut bt = b.transpose();
    let l = l.as_slice();
    let x = bt.as_mut_slice();
    // Row k of the solution, negated.
    let mut minus = vec![0.0; m];
    let settle = |x: &mut [f64], k: usize, minus: &mut [f64]| {
        let diag = l[k * n + k];
        for (v, out) in x[k * m..(k + 1) * m].iter_mut().zip(minus.iter_mut()) {
            *v /= diag;
            *out = -*v;
        }
    };
    let update = |x: &mut [f64], i: usize, coef: f64, minus: &[f64]| {
        for (v, r) in x[i * m..(i + 1) * m].iter_mut().zip(minus) {
            *v += r * coef;
        }
    };
    for k in 0..n {
        settle(x, k, &mut minus);
        for i in k + 1..n {
            update(x, i, l[k * n + i], &minus);
        }
    }
    for k in (0..n).rev() {
        settle(x, k, &mut minus);
        for i in 0..k {
            update(x, i, l[i * n + k], &minus);
        }
    }
    bt.transpose()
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
            e,
            d,
            ete,
            etde,
            kept,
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
            if let Some(chol) = q.cholesky() {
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
        let c = d.map(|v| 1.0 - rho * v);
        let m = e.nrows();
        let et = e.transpose();
        let qe = cholesky_solve(&q, et.clone());
        let eqe = e * &qe;
        let mut minus_s = scale_rows(&c, &scale_rows(&c, &eqe).transpose());
        for i in 0..m {
            minus_s[(i, i)] += d[i];
        }
        let s = minus_s.cholesky().ok_or(wrong)?;
        // The kept columns of M⁻¹ [0; I]: w_λ = −(−S)⁻¹ (I − ρ C E Q⁻¹Eᵀ),
        // w_u = Q⁻¹Eᵀ (ρ I − C w_λ), v_λ = ρ E w_u + w_λ.
        let k = kept.len();
        let identity = DMatrix::identity(m, m).columns(kept.start, k).into_owned();
        let ce = scale_rows(&c, &eqe.columns(kept.start, k).into_owned());
        let w_l = -cholesky_solve(&s, &identity - ce * rho);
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
        let qb = self.q.solve(&pu);
        let wl = -self
            .s
            .solve(&(r_l - self.c.component_mul(&(&self.e * &qb))));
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

/// Factorizes the system for the blocks' A (each square, over the block's
/// inputs; consumed: the children's updates are added in place), the rows
/// and every row's regularization δ_r > 0 (the diagonal D of the rows'
/// block).
pub(crate) fn factor(
    tree: &BlockTree,
    mut a: Vec<DMatrix<f64>>,
    rows: &[ReducedRow],
    delta: &[f64],
) -> Result<Factor, WrongInertia> {
    let blocks = a.len();
    let mut nodes: Vec<Option<Pivot>> = vec![None; blocks];
    let mut fs: Vec<DMatrix<f64>> = vec![DMatrix::zeros(0, 0); blocks];
    for &b in &tree.post_order {
        let n = a[b].nrows();
        let own = &tree.node_rows[b];
        let e = coefficients(rows, own, b, n);
        let d = DVector::from_iterator(own.len(), own.iter().map(|&r| delta[r]));
        let pivot =
            Pivot::new(&a[b], &PivotRows::new(e, d)).map_err(|_| WrongInertia { block: b })?;
        if let Some(p) = tree.parent[b] {
            let f = coefficients(rows, own, p, a[p].nrows());
            // Parent update −Bᵀ M⁻¹ B = −Fᵀ y_λ F.
            let update = f.transpose() * (&pivot.y_l * &f);
            a[p] -= (&update + update.transpose()) * 0.5;
            fs[b] = f;
        }
        nodes[b] = Some(pivot);
    }
    Ok(Factor {
        nodes: nodes
            .into_iter()
            .map(|n| n.expect("every block is a node"))
            .collect(),
        f: fs,
    })
}

impl Factor {
    /// Solves the system for right-hand sides per block (inputs) and per row.
    pub fn solve(
        &self,
        tree: &BlockTree,
        r_u: &[DVector<f64>],
        r_l: &[f64],
    ) -> (Vec<DVector<f64>>, Vec<f64>) {
        let mut r_u: Vec<DVector<f64>> = r_u.to_vec();
        let blocks = self.nodes.len();
        // Leaves to roots: y_b = M_b⁻¹ r_b, parent's right-hand side −= Bᵀ y_b.
        let mut y: Vec<(DVector<f64>, DVector<f64>)> =
            vec![(DVector::zeros(0), DVector::zeros(0)); blocks];
        for &b in &tree.post_order {
            let rl = DVector::from_iterator(
                tree.node_rows[b].len(),
                tree.node_rows[b].iter().map(|&r| r_l[r]),
            );
            let (yu, yl) = self.nodes[b].solve_vector(&r_u[b], &rl);
            if let Some(p) = tree.parent[b] {
                r_u[p] -= self.f[b].transpose() * &yl;
            }
            y[b] = (yu, yl);
        }
        // Roots to leaves: v_b = y_b − X_b Δu_parent.
        let mut du: Vec<DVector<f64>> = vec![DVector::zeros(0); blocks];
        let mut dl = vec![0.0; r_l.len()];
        for &b in tree.post_order.iter().rev() {
            let (u, l) = match tree.parent[b] {
                Some(p) => {
                    let q = &self.f[b] * &du[p];
                    self.nodes[b].substitute(y[b].clone(), 0..q.len(), &q)
                }
                None => y[b].clone(),
            };
            for (i, &r) in tree.node_rows[b].iter().enumerate() {
                dl[r] = l[i];
            }
            du[b] = u;
        }
        (du, dl)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Symmetric blocks shifted by −σ I and rows on a line of three blocks:
    /// the sweep's inertia test agrees with the dense system's inertia, and
    /// when it accepts, its solution is the dense solve's.
    /// Returns (accepted, some block indefinite on its own).
    fn sweep_against_dense(sigma: f64) -> (bool, bool) {
        let sizes = [3usize, 4, 2];
        let value = |i: usize, j: usize, s: f64| ((i * 7 + j * 13) as f64 * s).sin();
        let a: Vec<DMatrix<f64>> = sizes
            .iter()
            .enumerate()
            .map(|(b, &n)| {
                let m = DMatrix::from_fn(n, n, |i, j| value(i + b, j, 0.7));
                &m * m.transpose() - DMatrix::identity(n, n) * sigma
            })
            .collect();
        let row = |parts: Vec<(usize, Vec<f64>)>| ReducedRow {
            parts: parts
                .into_iter()
                .map(|(b, v)| (b, DVector::from_vec(v)))
                .collect(),
        };
        let rows = vec![
            row(vec![
                (0, vec![1.0, 0.0, 0.5]),
                (1, vec![-1.0, 0.0, 0.0, 0.3]),
            ]),
            row(vec![(1, vec![0.0, 1.0, 0.0, 0.0]), (2, vec![-1.0, 0.2])]),
            row(vec![(1, vec![0.0, 0.0, 1.0, -1.0])]),
            row(vec![(0, vec![0.0, 1.0, 0.0])]),
            row(vec![(2, vec![0.3, 1.0])]),
        ];
        let indefinite = a
            .iter()
            .any(|ab| nalgebra::SymmetricEigen::new(ab.clone()).eigenvalues.min() < -1e-9);
        let tree = BlockTree::new(3, &rows).expect("a line");
        assert_eq!(tree.parent(1), Some(0));
        assert_eq!(tree.parent(2), Some(1));
        let delta = 1e-9;
        let offsets = [0usize, 3, 7];
        let n: usize = sizes.iter().sum();
        let m = rows.len();
        let mut k = DMatrix::zeros(n + m, n + m);
        for (b, ab) in a.iter().enumerate() {
            k.view_mut((offsets[b], offsets[b]), (sizes[b], sizes[b]))
                .copy_from(ab);
        }
        for (r, row) in rows.iter().enumerate() {
            for (b, coef) in &row.parts {
                for (j, v) in coef.iter().enumerate() {
                    k[(n + r, offsets[*b] + j)] = *v;
                    k[(offsets[*b] + j, n + r)] = *v;
                }
            }
            k[(n + r, n + r)] = -delta;
        }
        let eigen = nalgebra::SymmetricEigen::new(k.clone());
        let negative = eigen.eigenvalues.iter().filter(|l| **l < 0.0).count();
        let Ok(factor) = factor(&tree, a.clone(), &rows, &vec![delta; m]) else {
            assert_ne!(negative, m, "σ = {sigma}: rejected a convex system");
            return (false, indefinite);
        };
        assert_eq!(negative, m, "σ = {sigma}: accepted a nonconvex system");
        let rhs = DVector::from_fn(n + m, |i, _| (i as f64 * 0.37).cos());
        let dense = k.lu().solve(&rhs).expect("nonsingular");
        let r_u: Vec<DVector<f64>> = (0..3)
            .map(|b| rhs.rows(offsets[b], sizes[b]).into_owned())
            .collect();
        let r_l: Vec<f64> = rhs.rows(n, m).iter().copied().collect();
        let (du, dl) = factor.solve(&tree, &r_u, &r_l);
        for b in 0..3 {
            for j in 0..sizes[b] {
                let want = dense[offsets[b] + j];
                assert!(
                    (du[b][j] - want).abs() < 1e-7 * (1.0 + want.abs()),
                    "{b} {j}"
                );
            }
        }
        for r in 0..m {
            let want = dense[n + r];
            assert!((dl[r] - want).abs() < 1e-6 * (1.0 + want.abs()), "row {r}");
        }
        (true, indefinite)
    }

    #[test]
    fn the_sweep_solves_what_a_dense_solve_solves_and_knows_its_inertia() {
        assert_eq!(
            sweep_against_dense(0.0),
            (true, false),
            "positive definite blocks"
        );
        // Blocks indefinite on their own, made convex by the rows.
        let carried = [1e-4, 1e-3, 1e-2, 0.02, 0.05]
            .iter()
            .filter(|s| sweep_against_dense(**s) == (true, true))
            .count();
        assert!(carried > 0, "no indefinite block was carried by its rows");
        // Too indefinite for any row to help.
        assert!(!sweep_against_dense(50.0).0);
    }

    #[test]
    fn a_cycle_of_rows_is_not_a_tree() {
        let v = |x: f64| DVector::from_vec(vec![x]);
        let rows = vec![
            ReducedRow {
                parts: vec![(0, v(1.0)), (1, v(1.0))],
            },
            ReducedRow {
                parts: vec![(1, v(1.0)), (2, v(1.0))],
            },
            ReducedRow {
                parts: vec![(2, v(1.0)), (0, v(1.0))],
            },
        ];
        assert_eq!(BlockTree::new(3, &rows).map(|_| ()), Err(NotATree));
    }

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

    #[test]
    #[should_panic(expected = "outside the kept rows")]
    fn a_pivot_refuses_the_columns_it_did_not_keep() {
        let (a, e, d) = building_pivot();
        let kept = Pivot::new(&a, &PivotRows::keeping(e, d, 8..24)).expect("convex");
        let _ = kept.rows_block(0..8);
    }
}
