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

use nalgebra::{DMatrix, DVector};

use super::pivot::{Pivot, PivotRows, WrongInertia};
use crate::nmpc::structured::{
    nonzero_columns, subtract_on, update_entries, Structured, Unfactored,
};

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

/// One block of the system's A: dense, or known by its structure (a split
/// node of many children, `qp::low_rank::is_wide`: W = D + V Q Vᵀ), whose
/// children's updates are kept on the columns each touches (a child's own
/// copies, and the parent's inputs every child's rows reach, such as the
/// supply temperature's: those are the hub, eliminated last when the pivot
/// is factorized, `Structured::split_hub`), so that its pivot costs O(n r²)
/// instead of O(n³).
#[derive(Debug, Clone)]
pub(crate) enum BlockMatrix {
    /// Every entry.
    Dense(DMatrix<f64>),
    /// By its structure, with how many children's updates touch each
    /// column.
    Structured {
        /// The matrix.
        a: Structured,
        /// Per column, the children's updates on it.
        touched: Vec<usize>,
    },
}

impl BlockMatrix {
    /// A block known by its structure, no child's update on it yet.
    pub fn structured(a: Structured, order: usize) -> Self {
        BlockMatrix::Structured {
            a,
            touched: vec![0; order],
        }
    }

    /// Adds `v` to the entries (i, j) and (j, i), once on the diagonal.
    pub fn add_symmetric(&mut self, i: usize, j: usize, v: f64) {
        match self {
            BlockMatrix::Dense(m) => {
                m[(i, j)] += v;
                if i != j {
                    m[(j, i)] += v;
                }
            }
            BlockMatrix::Structured { a, .. } => a.add_entries([((i.min(j), i.max(j)), v)]),
        }
    }

    /// Adds w aᵀa for a row a of few nonzeros (local input, coefficient),
    /// a barrier's curvature of an inequality.
    pub fn add_row_curvature(&mut self, w: f64, row: &[(usize, f64)]) {
        match self {
            BlockMatrix::Dense(m) => {
                for &(la, aa) in row {
                    for &(lb, ab) in row {
                        m[(la, lb)] += w * aa * ab;
                    }
                }
            }
            BlockMatrix::Structured { a, .. } => {
                for (x, &(la, aa)) in row.iter().enumerate() {
                    a.add_entries([((la, la), w * aa * aa)]);
                    for &(lb, ab) in &row[x + 1..] {
                        // An off-diagonal entry stands for both triangles;
                        // a repeated index is on the diagonal twice.
                        let v = w * aa * ab;
                        let times = if la == lb { 2.0 } else { 1.0 };
                        a.add_entries([((la.min(lb), la.max(lb)), times * v)]);
                    }
                }
            }
        }
    }

    /// The block plus δ I and the proximal term `prox` |A_ii| (at least
    /// 1e-8) on the diagonal.
    pub fn shifted(&self, delta: f64, prox: f64) -> BlockMatrix {
        match self {
            BlockMatrix::Dense(ab) => {
                let k = ab.nrows();
                let mut m = ab + DMatrix::identity(k, k) * delta;
                for i in 0..k {
                    m[(i, i)] += prox * ab[(i, i)].abs().max(1e-8);
                }
                BlockMatrix::Dense(m)
            }
            BlockMatrix::Structured { a, touched } => {
                let mut m = a.clone();
                let diagonal = if prox == 0.0 {
                    DVector::zeros(touched.len())
                } else {
                    a.diagonal()
                };
                m.add_entries(
                    diagonal
                        .iter()
                        .enumerate()
                        .map(|(i, d)| ((i, i), delta + prox * d.abs().max(1e-8))),
                );
                BlockMatrix::Structured {
                    a: m,
                    touched: touched.clone(),
                }
            }
        }
    }

    /// Subtracts a child's update Fᵀ Y F (F: the child's rows on this
    /// block's inputs, Y: the multiplier part of the child's M⁻¹ on them),
    /// symmetrized.
    fn subtract_update(&mut self, f: &DMatrix<f64>, y: &DMatrix<f64>) {
        match self {
            BlockMatrix::Dense(a) => {
                // On F's nonzero columns: bit for bit the dense product.
                let columns = nonzero_columns(f);
                let fc = f.select_columns(&columns);
                let update = fc.transpose() * (y * &fc);
                subtract_on(a, &columns, &((&update + update.transpose()) * 0.5));
            }
            BlockMatrix::Structured { a, touched } => {
                let (columns, entries) = update_entries(f, y);
                columns.iter().for_each(|&i| touched[i] += 1);
                a.add_entries(entries);
            }
        }
    }

    /// The block's pivot with its `rows`: a structured block by its
    /// structure, and densely wherever the structure says no (it does not
    /// pay, its sparse part alone is not positive definite, or its test of
    /// the inertia rejects the pivot).
    fn pivot(self, rows: &PivotRows) -> Result<Pivot, WrongInertia> {
        match self {
            BlockMatrix::Dense(a) => Pivot::new(&a, rows),
            BlockMatrix::Structured { mut a, touched } => {
                let hub: Vec<usize> = (0..touched.len()).filter(|&i| touched[i] > 1).collect();
                a.split_hub(&hub);
                // Where the structure counted M's inertia and found it not
                // convex, the dense pivot would count the same; where it
                // could not tell, or no factorization passed its tests
                // (`Unfactored::NotPositive`), the dense pivot decides.
                match Pivot::new_structured(&a, rows) {
                    Ok(pivot) => Ok(pivot),
                    Err(Unfactored::NotConvex) => Err(WrongInertia { block: usize::MAX }),
                    Err(_) => Pivot::new(&a.to_dense(), rows),
                }
            }
        }
    }

    /// Every entry (what the tests compare with).
    #[cfg(test)]
    pub fn to_dense(&self) -> DMatrix<f64> {
        match self {
            BlockMatrix::Dense(a) => a.clone(),
            BlockMatrix::Structured { a, .. } => a.to_dense(),
        }
    }

    /// Its order.
    fn order(&self) -> usize {
        match self {
            BlockMatrix::Dense(a) => a.nrows(),
            BlockMatrix::Structured { touched, .. } => touched.len(),
        }
    }
}

/// The factorization of the whole system.
#[derive(Debug, Clone)]
pub(crate) struct Factor {
    nodes: Vec<Pivot>,
    /// Every node's rows on its parent's inputs.
    f: Vec<DMatrix<f64>>,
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

/// Factorizes the system for the blocks' A (each square, over the block's
/// inputs; consumed: the children's updates are added in place), the rows
/// and every row's regularization δ_r > 0 (the diagonal D of the rows'
/// block).
pub(crate) fn factor(
    tree: &BlockTree,
    mut a: Vec<BlockMatrix>,
    rows: &[ReducedRow],
    delta: &[f64],
) -> Result<Factor, WrongInertia> {
    let blocks = a.len();
    let mut nodes: Vec<Option<Pivot>> = vec![None; blocks];
    let mut fs: Vec<DMatrix<f64>> = vec![DMatrix::zeros(0, 0); blocks];
    for &b in &tree.post_order {
        let n = a[b].order();
        let own = &tree.node_rows[b];
        let e = coefficients(rows, own, b, n);
        let d = DVector::from_iterator(own.len(), own.iter().map(|&r| delta[r]));
        let block = std::mem::replace(&mut a[b], BlockMatrix::Dense(DMatrix::zeros(0, 0)));
        let pivot = block
            .pivot(&PivotRows::new(e, d))
            .map_err(|_| WrongInertia { block: b })?;
        if let Some(p) = tree.parent[b] {
            let f = coefficients(rows, own, p, a[p].order());
            // Parent update −Bᵀ M⁻¹ B = −Fᵀ y_λ F.
            a[p].subtract_update(&f, pivot.multiplier_columns());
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
        let blocks = a.iter().cloned().map(BlockMatrix::Dense).collect();
        let Ok(factor) = factor(&tree, blocks, &rows, &vec![delta; m]) else {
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

    /// A star: a parent of `children` × 3 inputs and 2 of its own (the
    /// hub every child's rows reach), a row of its own through every
    /// child's first input, and three edge rows per child, one of them
    /// also on the hub and carrying round-off (1e-30) on every other
    /// column, as a sensitivity row does. Returns the blocks' A (the
    /// parent's W = D + U C Uᵀ as entries and a low-rank part) and the
    /// rows.
    fn star(children: usize) -> (Structured, Vec<DMatrix<f64>>, Vec<ReducedRow>) {
        let value = |i: usize, j: usize, s: f64| ((i * 7 + j * 13 + 3) as f64 * s).sin();
        let n = 2 + 3 * children;
        let mut entries: crate::nmpc::structured::Entries = (0..n)
            .map(|i| ((i, i), 2.0 + value(i, i, 0.3).abs()))
            .collect();
        entries.extend(
            (0..children).map(|c| ((2 + 3 * c + 1, 2 + 3 * c + 2), 0.4 * value(c, 1, 0.7))),
        );
        let mut parent = Structured::new(n, entries);
        let u = DMatrix::from_fn(n, 2, |i, j| 0.2 * value(i, j, 0.11));
        let c = DMatrix::from_row_slice(2, 2, &[1.5, 0.3, 0.3, 0.8]);
        let c_inv = c.clone().try_inverse().expect("invertible");
        parent.add_low_rank(&u, &c, &c_inv);
        let a: Vec<DMatrix<f64>> = (0..children)
            .map(|c| {
                let m = DMatrix::from_fn(3, 3, |i, j| value(i + c, j, 0.5));
                &m * m.transpose() + DMatrix::identity(3, 3)
            })
            .collect();
        let mut rows = vec![ReducedRow {
            parts: vec![(
                0,
                DVector::from_fn(n, |i, _| {
                    f64::from(u8::from(i == 0 || (i >= 2 && (i - 2) % 3 == 0)))
                }),
            )],
        }];
        for c in 0..children {
            for k in 0..3 {
                let mut on_parent = DVector::zeros(n);
                on_parent[2 + 3 * c + k] = -1.0;
                if k == 1 {
                    on_parent[0] = 0.5;
                    on_parent[1] = -0.25;
                    for i in 2..n {
                        if on_parent[i] == 0.0 {
                            on_parent[i] = 1e-30;
                        }
                    }
                }
                let mut on_child = DVector::zeros(3);
                on_child[k] = 1.0;
                on_child[(k + 1) % 3] = 0.1 * value(c, k, 0.9);
                rows.push(ReducedRow {
                    parts: vec![(0, on_parent), (1 + c, on_child)],
                });
            }
        }
        (parent, a, rows)
    }

    /// The structured parent's sweep solves what the dense one does: its
    /// children's updates on the columns they touch (the round-off left
    /// out), the hub eliminated last.
    #[test]
    fn a_structured_split_node_sweeps_as_the_dense_one() {
        let children = 30;
        let (parent, a, rows) = star(children);
        let tree = BlockTree::new(1 + children, &rows).expect("a star");
        let delta = vec![1e-9; rows.len()];
        let order = parent.to_dense().nrows();
        let dense: Vec<BlockMatrix> = std::iter::once(parent.to_dense())
            .chain(a.iter().cloned())
            .map(BlockMatrix::Dense)
            .collect();
        let structured: Vec<BlockMatrix> = std::iter::once(BlockMatrix::structured(parent, order))
            .chain(a.iter().cloned().map(BlockMatrix::Dense))
            .collect();
        let want_factor = factor(&tree, dense, &rows, &delta).expect("convex");
        let got_factor = factor(&tree, structured, &rows, &delta).expect("convex");
        let r_u: Vec<DVector<f64>> = (0..=children)
            .map(|b| {
                let size = if b == 0 { order } else { 3 };
                DVector::from_fn(size, |i, _| ((b * 5 + i) as f64 * 0.37).cos())
            })
            .collect();
        let r_l: Vec<f64> = (0..rows.len()).map(|r| (r as f64 * 0.23).sin()).collect();
        let (want_u, want_l) = want_factor.solve(&tree, &r_u, &r_l);
        let (got_u, got_l) = got_factor.solve(&tree, &r_u, &r_l);
        for (w, g) in want_u.iter().zip(&got_u) {
            assert!((w - g).amax() < 1e-7 * (1.0 + w.amax()), "{w} {g}");
        }
        for (w, g) in want_l.iter().zip(&got_l) {
            assert!((w - g).abs() < 1e-6 * (1.0 + w.abs()), "{w} {g}");
        }
        // And the parent's pivot was taken by its structure: every child's
        // update reaches its own three columns and the hub only.
        let mut touched = BlockMatrix::structured(Structured::new(order, Vec::new()), order);
        let f = coefficients(&rows, &tree.node_rows[1], 0, order);
        touched.subtract_update(&f, &DMatrix::identity(3, 3));
        let BlockMatrix::Structured { touched, .. } = touched else {
            unreachable!("made structured")
        };
        let reached: Vec<usize> = (0..order).filter(|&i| touched[i] > 0).collect();
        assert_eq!(reached, vec![0, 1, 2, 3, 4]);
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
}
