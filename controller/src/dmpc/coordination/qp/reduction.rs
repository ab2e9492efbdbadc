//! A building's coupled step on the inputs its mass balances leave free.

use nalgebra::{DMatrix, DVector};

use crate::dmpc::subproblem::{Inequality, Sensitivity};

/// A singular value of a building's mass balances below this × their
/// largest is zero: its right singular vector is a free direction.
const RANK_TOLERANCE: f64 = 1e-10;

/// A building's mass balances E Δu = 0 eliminated once per QP: Δu = Z v,
/// Z an orthonormal basis of E's null space (from E's SVD), and its
/// sensitivities on v: W' = Zᵀ W Z, g' = Zᵀ g, its inequalities' and
/// edges' rows times Z, no equalities. The balances then hold exactly;
/// as rows of the pivot (each with a regularization 1e-9 × the edges')
/// they were 12 of a consumer's 28 rows on its 20 inputs (8 free), in
/// every Newton system. Only a building at the end of a branch is
/// reduced: its pivot has no neighbour's update, and its barrier terms
/// (a bound's row becomes dense in v) stay as cheap as before; on a
/// junction the neighbours' updates, dense in v, would cost more than
/// the rows save (by a count of the products' multiplications, not
/// measured).
pub(super) struct Reduction {
    z: DMatrix<f64>,
    sens: Sensitivity,
}

impl Reduction {
    /// The reduction of `s`; None if it has no mass balances, or they
    /// leave no input free, or their SVD does not converge (the building
    /// keeps its balances as rows of its pivot).
    pub(super) fn of(s: &Sensitivity) -> Option<Reduction> {
        let n = s.w.nrows();
        let rows = s.equalities.nrows();
        if rows == 0 || n == 0 {
            return None;
        }
        // E with zero rows below it to at least a square: its SVD's Vᵀ is
        // then complete (n × n). With U as well: nalgebra's SVD without U
        // gave other bits on the sweeps' threads than on the main thread
        // (the street of 100's results.csv differed between one thread and
        // two); with U it gives the main thread's on any.
        let mut padded = DMatrix::zeros(rows.max(n), n);
        padded.rows_mut(0, rows).copy_from(&s.equalities);
        let svd = padded.try_svd(true, true, f64::EPSILON, 0)?;
        let v_t = svd.v_t?;
        let largest = svd.singular_values.max();
        let free: Vec<usize> = (0..n)
            .filter(|&i| svd.singular_values[i] <= RANK_TOLERANCE * largest)
            .collect();
        if free.is_empty() {
            return None;
        }
        let z = v_t.select_rows(&free).transpose();
        let zt = z.transpose();
        let w = congruence(&z, &s.w);
        let sens = Sensitivity {
            w: (&w + w.transpose()) * 0.5,
            g: &zt * &s.g,
            s: &s.s * &z,
            equalities: DMatrix::zeros(0, free.len()),
            inequalities: s
                .inequalities
                .iter()
                .map(|q| Inequality {
                    row: &zt * &q.row,
                    slack: q.slack,
                })
                .collect(),
            to_parent: s.to_parent.as_ref().map(|m| m * &z),
            to_children: s.to_children.iter().map(|m| m * &z).collect(),
            structure: None,
        };
        Some(Reduction { z, sens })
    }

    /// The building's sensitivities on its free inputs.
    pub(super) fn sensitivity(&self) -> &Sensitivity {
        &self.sens
    }

    /// A matrix on every input, `m`, on the free inputs: Zᵀ m Z.
    pub(super) fn on_free_inputs(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        congruence(&self.z, m)
    }

    /// The step of every input, Z v, from the free inputs' step v.
    pub(super) fn inputs(&self, v: &DVector<f64>) -> DVector<f64> {
        &self.z * v
    }
}

/// Zᵀ m Z.
fn congruence(z: &DMatrix<f64>, m: &DMatrix<f64>) -> DMatrix<f64> {
    z.transpose() * m * z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_on_the_free_inputs_keeps_the_balances_and_its_rows() {
        // Three inputs, u₁ = u₂ + u₃ (and the same balance twice, scaled:
        // rank one), a bound on u₁ and an edge's row on u₂.
        let row = |v: [f64; 3]| DVector::from_column_slice(&v);
        let s = Sensitivity {
            w: DMatrix::from_row_slice(3, 3, &[2.0, 0.5, 0.0, 0.5, 1.0, 0.2, 0.0, 0.2, 3.0]),
            g: row([1.0, -2.0, 0.5]),
            s: DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]),
            equalities: DMatrix::from_row_slice(2, 3, &[1.0, -1.0, -1.0, 2.0, -2.0, -2.0]),
            inequalities: vec![Inequality {
                row: row([1.0, 0.0, 0.0]),
                slack: 0.5,
            }],
            to_parent: Some(DMatrix::from_row_slice(1, 3, &[0.0, 1.0, 0.0])),
            to_children: Vec::new(),
            structure: None,
        };
        let r = Reduction::of(&s).expect("two free inputs");
        assert_eq!(r.z.shape(), (3, 2));
        assert!((r.z.transpose() * &r.z - DMatrix::identity(2, 2)).amax() < 1e-14);
        let v = DVector::from_column_slice(&[0.3, -0.7]);
        let du = r.inputs(&v);
        assert!((&s.equalities * &du).amax() < 1e-14, "the balances hold");
        // Every row and the cost read the same on v as on Δu = Z v.
        let close = |a: f64, b: f64| (a - b).abs() < 1e-13;
        let t = r.sensitivity();
        assert!(close(
            t.inequalities[0].row.dot(&v),
            s.inequalities[0].row.dot(&du)
        ));
        let parent =
            |m: &Option<DMatrix<f64>>, x: &DVector<f64>| (m.as_ref().expect("a row") * x)[0];
        assert!(close(parent(&t.to_parent, &v), parent(&s.to_parent, &du)));
        assert!(close((&t.s * &v)[0], (&s.s * &du)[0]));
        let cost =
            |w: &DMatrix<f64>, g: &DVector<f64>, x: &DVector<f64>| 0.5 * x.dot(&(w * x)) + g.dot(x);
        assert!(close(cost(&t.w, &t.g, &v), cost(&s.w, &s.g, &du)));
        assert_eq!(t.equalities.shape(), (0, 2));
    }

    #[test]
    fn balances_that_fix_every_input_or_none_are_not_reduced() {
        let s = |equalities: DMatrix<f64>| Sensitivity {
            w: DMatrix::identity(2, 2),
            g: DVector::zeros(2),
            s: DMatrix::zeros(0, 2),
            equalities,
            inequalities: Vec::new(),
            to_parent: None,
            to_children: Vec::new(),
            structure: None,
        };
        assert!(Reduction::of(&s(DMatrix::zeros(0, 2))).is_none());
        assert!(Reduction::of(&s(DMatrix::identity(2, 2))).is_none());
    }
}
