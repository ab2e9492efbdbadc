//! Matrix exponential by scaling and squaring with a Padé approximant
//! (Higham, "The scaling and squaring method for the matrix exponential
//! revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3).
//!
//! The degree m ∈ {3, 5, 7, 9, 13} and the scaling 2^s are chosen from the
//! exact 1-norm of the matrix so that the backward error is below the unit
//! round-off; the products reuse preallocated buffers (this runs once per
//! plant step with new inputs, so it is the plant's hot path).

use nalgebra::DMatrix;

/// θ_m: largest 1-norm for which the degree-m Padé approximant is accurate
/// to double precision (Higham 2005, Table 2.3).
const THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
    (13, 5.371_920_351_148_152e0),
];

/// Coefficients b_0..b_m of the degree-m Padé approximant of exp.
fn coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17_297_280.0,
            8_648_640.0,
            1_995_840.0,
            277_200.0,
            25_200.0,
            1512.0,
            56.0,
            1.0,
        ],
        9 => &[
            17_643_225_600.0,
            8_821_612_800.0,
            2_075_673_600.0,
            302_702_400.0,
            30_270_240.0,
            2_162_160.0,
            110_880.0,
            3960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64_764_752_532_480_000.0,
            32_382_376_266_240_000.0,
            7_771_770_303_897_600.0,
            1_187_353_796_428_800.0,
            129_060_195_264_000.0,
            10_559_470_521_600.0,
            670_442_572_800.0,
            33_522_128_640.0,
            1_323_241_920.0,
            40_840_800.0,
            960_960.0,
            16_380.0,
            182.0,
            1.0,
        ],
    }
}

fn one_norm(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// exp(a · t). Returns `None` if the Padé denominator is singular (which
/// cannot happen for finite input within the θ bounds).
pub(crate) fn expm(a: &DMatrix<f64>, t: f64) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut scaled = a * t;
    let norm = one_norm(&scaled);
    let (m, squarings) = match THETA.iter().find(|(_, theta)| norm <= *theta) {
        Some(&(m, _)) => (m, 0),
        None => {
            let theta13 = THETA[4].1;
            let s = (norm / theta13).log2().ceil().max(0.0);
            // Norms beyond 2^1000 only come from non-finite input.
            if !s.is_finite() || s > 1000.0 {
                return None;
            }
            (13, s as i32)
        }
    };
    if squarings > 0 {
        scaled *= 0.5f64.powi(squarings);
    }
    let b = coefficients(m);
    let identity = DMatrix::<f64>::identity(n, n);
    let a2 = &scaled * &scaled;
    // U = A Σ b_odd A^(2k), V = Σ b_even A^(2k).
    let (u_inner, v) = if m == 13 {
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let mut low_u = DMatrix::zeros(n, n);
        let mut low_v = DMatrix::zeros(n, n);
        let mut high_u = DMatrix::zeros(n, n);
        let mut high_v = DMatrix::zeros(n, n);
        for i in 0..n * n {
            let (p2, p4, p6) = (a2[i], a4[i], a6[i]);
            high_u[i] = b[13] * p6 + b[11] * p4 + b[9] * p2;
            high_v[i] = b[12] * p6 + b[10] * p4 + b[8] * p2;
            low_u[i] = b[7] * p6 + b[5] * p4 + b[3] * p2;
            low_v[i] = b[6] * p6 + b[4] * p4 + b[2] * p2;
        }
        for i in 0..n {
            low_u[(i, i)] += b[1];
            low_v[(i, i)] += b[0];
        }
        low_u.gemm(1.0, &a6, &high_u, 1.0);
        low_v.gemm(1.0, &a6, &high_v, 1.0);
        (low_u, low_v)
    } else {
        // Powers A^0, A^2, …, A^(m−1).
        let mut powers = vec![identity.clone(), a2.clone()];
        while powers.len() < m.div_ceil(2) {
            let next = powers[powers.len() - 1].clone() * &a2;
            powers.push(next);
        }
        let mut u_inner = DMatrix::zeros(n, n);
        let mut v = DMatrix::zeros(n, n);
        for (k, p) in powers.iter().enumerate() {
            u_inner += p * b[2 * k + 1];
            v += p * b[2 * k];
        }
        (u_inner, v)
    };
    let u = &scaled * u_inner;
    let denominator = &v - &u;
    let mut r = v + u;
    if !denominator.lu().solve_mut(&mut r) {
        return None;
    }
    let mut buffer = DMatrix::zeros(n, n);
    for _ in 0..squarings {
        buffer.gemm(1.0, &r, &r, 0.0);
        std::mem::swap(&mut r, &mut buffer);
    }
    Some(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn taylor(a: &DMatrix<f64>, t: f64) -> DMatrix<f64> {
        // exp by 2^10 squarings of a 30-term Taylor series (slow, simple).
        let n = a.nrows();
        let h = a * (t / 2f64.powi(10));
        let mut term = DMatrix::identity(n, n);
        let mut sum = term.clone();
        for k in 1..30 {
            term = &term * &h / k as f64;
            sum += &term;
        }
        for _ in 0..10 {
            sum = &sum * &sum;
        }
        sum
    }

    #[test]
    fn agrees_with_scaled_taylor_at_every_degree() {
        // A stiff, non-normal matrix like the plant's: a chain with one fast
        // and one slow mode.
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                -0.2, 0.0, 0.0, 0.0, 0.2, -0.21, 0.001, 0.0, 0.0, 0.02, -0.021, 0.0, 0.0, 0.0, 0.5,
                -0.5,
            ],
        );
        for t in [1e-3, 0.5, 3.0, 20.0, 900.0, 3600.0] {
            let exact = taylor(&a, t);
            let e = expm(&a, t).expect("finite");
            let err = (&e - &exact).abs().max();
            assert!(err < 1e-10, "t = {t}: {err}");
        }
    }

    #[test]
    fn exponential_of_zero_is_identity() {
        let z = DMatrix::<f64>::zeros(3, 3);
        assert_eq!(expm(&z, 5.0), Some(DMatrix::identity(3, 3)));
    }
}
