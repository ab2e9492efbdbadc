//! The Cholesky factorization of the large dense matrices: a split node's
//! pivot and normal equations (a star of 100 leaves: about 1200 inputs).
//!
//! nalgebra's `Cholesky::new` is left-looking, one column `axpy` at a time:
//! its n³/3 multiply-adds run at the speed of memory, and it was a quarter
//! of a 100-leaf star's first DMPC step (perf). Above [`BLOCKED_FROM`]
//! rows this one factorizes by blocks of [`BLOCK`] columns (right-looking:
//! the diagonal block by nalgebra, the panel below it by a triangular
//! solve, the trailing matrix's lower part by products, which run in
//! `matrixmultiply`'s kernels). Below, it is nalgebra's, bit for bit: no
//! building of a line, a tree of few children or a generated street has a
//! matrix that large, so their results do not move.

use nalgebra::{Cholesky, DMatrix, Dyn};

/// The size from which the factorization goes by blocks.
pub(crate) const BLOCKED_FROM: usize = 256;

/// The columns of one block.
const BLOCK: usize = 64;

/// The Cholesky factor of the symmetric `m` (its lower triangle read), or
/// None if `m` is not positive definite, as `m.cholesky()`.
pub(crate) fn cholesky(m: DMatrix<f64>) -> Option<Cholesky<f64, Dyn>> {
    let n = m.nrows();
    if n < BLOCKED_FROM {
        return m.cholesky();
    }
    assert!(m.is_square(), "a Cholesky factorization of a square matrix");
    let mut a = m;
    let mut k = 0;
    while k < n {
        let b = BLOCK.min(n - k);
        let l11 = a.view((k, k), (b, b)).clone_owned().cholesky()?.unpack();
        a.view_mut((k, k), (b, b)).copy_from(&l11);
        let rest = n - k - b;
        if rest > 0 {
            // L21 = A21 L11⁻ᵀ: L11 L21ᵀ = A21ᵀ.
            let mut l21t = a.view((k + b, k), (rest, b)).transpose();
            if !l11.solve_lower_triangular_mut(&mut l21t) {
                return None;
            }
            let l21 = l21t.transpose();
            a.view_mut((k + b, k), (rest, b)).copy_from(&l21);
            // A22 −= L21 L21ᵀ on and below the diagonal, a block column
            // at a time (the upper triangle is never read).
            let mut c = 0;
            while c < rest {
                let w = BLOCK.min(rest - c);
                a.view_mut((k + b + c, k + b + c), (rest - c, w)).gemm(
                    -1.0,
                    &l21.rows(c, rest - c),
                    &l21t.columns(c, w),
                    1.0,
                );
                c += w;
            }
        }
        k += b;
    }
    Some(Cholesky::pack_dirty(a))
}

/// (L Lᵀ)⁻¹ B for many right-hand sides along the rows of B, all its
/// columns at once: on Bᵀ (n rows of m right-hand sides, row k of B
/// contiguous), the forward solve L Y = B ([`forward_rows`]) then
/// `backward(l, n, x, m)`, Lᵀ's (`l`: L column major, its lower triangle
/// read).
pub(crate) fn solve_by_rows(
    chol: &Cholesky<f64, Dyn>,
    b: DMatrix<f64>,
    backward: impl Fn(&[f64], usize, &mut [f64], usize),
) -> DMatrix<f64> {
    let l = chol.l_dirty();
    let n = l.nrows();
    let m = b.ncols();
    if n == 0 || m == 0 {
        return b;
    }
    let mut bt = b.transpose();
    let l = l.as_slice();
    let x = bt.as_mut_slice();
    forward_rows(l, n, x, m);
    backward(l, n, x, m);
    bt.transpose()
}

/// The forward solve L Y = B on the rows of `x` ([`solve_by_rows`]), in
/// place. Every entry sees the operations of nalgebra's
/// `solve_lower_triangular_mut`, column by column (y_i ← y_i + (−y_k) L_ik,
/// k ascending), in the same order: the same result to the bit.
fn forward_rows(l: &[f64], n: usize, x: &mut [f64], m: usize) {
    // Row k of the solution, negated.
    let mut minus = vec![0.0; m];
    for k in 0..n {
        settle(x, m, k, l[k * n + k], &mut minus);
        for i in k + 1..n {
            update(&mut x[i * m..(i + 1) * m], l[k * n + i], &minus);
        }
    }
}

/// Row k of `x` (of `m` entries) divided by `diag`, and its negation into
/// `minus`.
pub(crate) fn settle(x: &mut [f64], m: usize, k: usize, diag: f64, minus: &mut [f64]) {
    for (v, out) in x[k * m..(k + 1) * m].iter_mut().zip(minus.iter_mut()) {
        *v /= diag;
        *out = -*v;
    }
}

/// `row` += `minus` × `coef`, entry by entry.
pub(crate) fn update(row: &mut [f64], coef: f64, minus: &[f64]) {
    for (v, r) in row.iter_mut().zip(minus) {
        *v += r * coef;
    }
}

/// (L Lᵀ)⁻¹ B for many right-hand sides, as nalgebra's `Cholesky::solve`
/// computes it column by column and to the bit, but along the rows of B
/// ([`solve_by_rows`]): Lᵀ's solve takes every entry's sum in
/// x_i = (y_i − Σ_k L_ki x_k) / L_ii as nalgebra's `dot` does (eight partial
/// sums over k = i + 1 + 8j + r, joined as (s₀ + s₄) + (s₁ + s₅) +
/// (s₂ + s₆) + (s₃ + s₇), then the remaining terms one by one). A
/// building's local QP solves its normal equations for its equalities'
/// columns in every interior-point iteration: column by column that was
/// about a thirteenth of a street of 1000's DMPC step (perf).
pub(crate) fn solve_matrix(chol: &Cholesky<f64, Dyn>, b: &DMatrix<f64>) -> DMatrix<f64> {
    solve_by_rows(chol, b.clone(), |l, n, x, m| {
        let mut partial = vec![0.0; 8 * m];
        let mut sum = vec![0.0; m];
        for i in (0..n).rev() {
            let terms = n - 1 - i;
            let grouped = terms - terms % 8;
            let (head, below) = x.split_at_mut((i + 1) * m);
            let row = |k: usize| &below[k * m..(k + 1) * m];
            let coef = |k: usize| l[i * n + i + 1 + k];
            if grouped == 0 {
                // Every partial sum is zero: 0 + (0 + 0) four times.
                sum.fill(0.0);
            } else {
                // Each partial sum from 0 + its first term, then its others.
                for (r, p) in partial.chunks_exact_mut(m).enumerate() {
                    let c = coef(r);
                    for (p, v) in p.iter_mut().zip(row(r)) {
                        *p = 0.0 + c * v;
                    }
                }
                for k in 8..grouped {
                    let r = k % 8;
                    update_by(&mut partial[r * m..(r + 1) * m], coef(k), row(k));
                }
                let p = |r: usize, c: usize| partial[r * m + c];
                for (c, s) in sum.iter_mut().enumerate() {
                    let mut v = 0.0;
                    v += p(0, c) + p(4, c);
                    v += p(1, c) + p(5, c);
                    v += p(2, c) + p(6, c);
                    v += p(3, c) + p(7, c);
                    *s = v;
                }
            }
            for k in grouped..terms {
                update_by(&mut sum, coef(k), row(k));
            }
            let diag = l[i * n + i];
            for (v, s) in head[i * m..].iter_mut().zip(&sum) {
                *v = (*v - s) / diag;
            }
        }
    })
}

/// `acc` += `coef` × `row`, entry by entry (the product as nalgebra's
/// `dot` takes it: the matrix's entry first).
fn update_by(acc: &mut [f64], coef: f64, row: &[f64]) {
    for (p, v) in acc.iter_mut().zip(row) {
        *p += coef * v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// A symmetric positive definite matrix of size n with entries of
    /// mixed magnitude.
    fn spd(n: usize) -> DMatrix<f64> {
        let g = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 13) % 17) as f64 / 17.0 - 0.5);
        &g * g.transpose()
            + DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 })
    }

    #[test]
    fn a_large_matrix_factorizes_by_blocks_as_nalgebra_does_to_round_off() {
        for n in [
            BLOCKED_FROM,
            BLOCKED_FROM + 37,
            3 * BLOCK + BLOCKED_FROM + 1,
        ] {
            let m = spd(n);
            let want = m.clone().cholesky().expect("positive definite");
            let got = cholesky(m.clone()).expect("positive definite");
            let (lw, lg) = (want.l(), got.l());
            let err = (&lw - &lg).amax() / lw.amax();
            assert!(err < 1e-12, "n = {n}: factors differ by {err:e}");
            let x = DVector::from_fn(n, |i, _| (i % 5) as f64 - 2.0);
            let solved = got.solve(&(&m * &x));
            assert!(
                (&solved - &x).amax() < 1e-9,
                "n = {n}: solve off by {:e}",
                (&solved - &x).amax()
            );
        }
    }

    #[test]
    fn a_large_indefinite_matrix_is_refused_in_any_block() {
        let n = BLOCKED_FROM + 100;
        // A negative pivot in the first block, in a later one, and in the last.
        for at in [3, BLOCK + 5, n - 1] {
            let mut m = spd(n);
            let shift = m[(at, at)] + m.row(at).abs().sum() * 10.0;
            m[(at, at)] -= shift;
            assert!(m.clone().cholesky().is_none());
            assert!(cholesky(m).is_none(), "a negative pivot at row {at}");
        }
    }

    #[test]
    fn the_row_wise_solve_is_nalgebras_column_by_column_to_the_bit() {
        // Sizes around the eight partial sums' groups, a building's normal
        // equations (28) and a junction's (76); right-hand sides of one to
        // a few dozen columns, some with zero rows.
        for n in [1, 2, 7, 8, 9, 16, 17, 28, 76] {
            let chol = spd(n).cholesky().expect("positive definite");
            for m in [1, 3, 12, 33] {
                let b = DMatrix::from_fn(n, m, |i, j| {
                    if (i + 2 * j) % 5 == 0 {
                        0.0
                    } else {
                        ((i * 29 + j * 11) as f64 * 0.37).sin() * 10f64.powi((i % 7) as i32 - 3)
                    }
                });
                let (got, want) = (solve_matrix(&chol, &b), chol.solve(&b));
                let bits = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "n = {n}, m = {m}");
            }
        }
        let empty = spd(4).cholesky().expect("positive definite");
        assert_eq!(solve_matrix(&empty, &DMatrix::zeros(4, 0)).shape(), (4, 0));
    }

    #[test]
    fn a_small_matrix_is_nalgebra_s_bit_for_bit() {
        let m = spd(BLOCKED_FROM - 1);
        let want = m.clone().cholesky().expect("positive definite");
        let got = cholesky(m).expect("positive definite");
        assert_eq!(want.l_dirty(), got.l_dirty());
    }
}
