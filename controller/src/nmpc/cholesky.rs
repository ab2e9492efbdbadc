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
    fn a_small_matrix_is_nalgebra_s_bit_for_bit() {
        let m = spd(BLOCKED_FROM - 1);
        let want = m.clone().cholesky().expect("positive definite");
        let got = cholesky(m).expect("positive definite");
        assert_eq!(want.l_dirty(), got.l_dirty());
    }
}
