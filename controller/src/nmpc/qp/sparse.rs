//! The sparse layout: the states stay QP variables and the KKT matrix is
//! assembled sparse (CSC) for Clarabel's sparse LDLᵀ, so a network's QP
//! costs about linearly in its number of blocks (SPEC §6.2).
//!
//! The Lagrangian Hessian H is block-diagonal over the model's blocks (a
//! block's dynamics involve only its own variables; the cost is
//! separable), and so is the reduced Hessian on the null space of the
//! dynamics, since a block's states follow from its own inputs alone:
//! with J_x,b Δx_b + J_u,b Δu_b = −r_b, Δx_b = S_b Δu_b + s_b,
//! T_b = [S_b; I], t_b = [s_b; 0],
//!
//! ```text
//! H_r,b = T_bᵀ H_b T_b,   g_r,b = T_bᵀ (H_b t_b + g_b)
//! ```
//!
//! each small (K · inputs of the block) and raised to positive definite on
//! its own. The QP keeps the states and the linearized dynamics as rows:
//!
//! ```text
//! minimize    Σ_b ½ Δu_bᵀ H̃_r,b Δu_b + g_r,bᵀ Δu_b
//! subject to  J Δ = −r                       (Zero cone, sparse per block and interval)
//!             E Δ = e − E z̄                  (Zero cone: mass balances, couplings)
//!             ±Δ_i ≤ ±(bound_i − z̄_i)         (Nonnegative)
//!             G Δ ≤ h − G z̄                  (Nonnegative)
//! ```
//!
//! On the dynamics' null space its cost equals the condensed layout's, so
//! both layouts take the same step (up to where each floors eigenvalues).
//! The true dynamics multipliers follow block by block from
//! J_x,bᵀ y_b = −(H_b Δ_b + g_b + Aᵀλ)_x by a backward substitution.

use clarabel::algebra::CscMatrix;
use nalgebra::{DMatrix, DVector};

use super::{raise_eigenvalues, rows, ClarabelQp, QpError, QpSolution, Workspace};
use crate::nmpc::blocks::{local_indices, BlockDynamics, Placement, Reduction};
use crate::nmpc::linearization::Linearization;
use crate::nmpc::problem::Horizon;

/// The sparsity structure that decides whether Clarabel's workspace can be
/// updated in place: the patterns of P and A and the number of equalities.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Structure {
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    equalities: usize,
}

/// The persistent sparse QP of one horizon structure.
#[derive(Debug, Default)]
pub(crate) struct Qp {
    workspace: Workspace<Structure>,
}

/// Sparse matrix entries collected in any order, compressed by column
/// (duplicates summed, in the order given).
#[derive(Debug, Default)]
struct Triplets {
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    fn push(&mut self, row: usize, col: usize, value: f64) {
        self.entries.push((row, col, value));
    }

    fn into_csc(mut self, m: usize, n: usize) -> CscMatrix<f64> {
        // A stable sort keeps duplicates in the order given, so the sums are
        // deterministic.
        self.entries.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0; n + 1];
        let mut rowval: Vec<usize> = Vec::with_capacity(self.entries.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(self.entries.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in self.entries {
            if last == Some((r, c)) {
                if let Some(x) = nzval.last_mut() {
                    *x += v;
                }
                continue;
            }
            last = Some((r, c));
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        CscMatrix::new(m, n, colptr, rowval, nzval)
    }
}

/// One block's share of the QP: its reduced Hessian (convexified), reduced
/// gradient, the maps T, t, its full-space Hessian and gradient.
struct Reduced {
    h: DMatrix<f64>,
    g: DVector<f64>,
    h_red: DMatrix<f64>,
    g_red: DVector<f64>,
}

/// Raises the eigenvalues of a reduced Hessian only when a Cholesky test
/// says some lie below a bound of the floor: the common positive definite
/// case costs one Cholesky, not an eigendecomposition.
fn convexify(h: &mut DMatrix<f64>) {
    let n = h.nrows();
    let norm = (0..n)
        .map(|i| h.row(i).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    let test = h.clone() - DMatrix::identity(n, n) * (1e-8 * (1.0 + norm));
    if crate::nmpc::cholesky::cholesky(test).is_none() {
        raise_eigenvalues(h);
    }
}

impl Qp {
    /// Solves the QP at z̄ from the linearization `lin` (whose curvature
    /// holds the multipliers' weighting). `bounded` says which variables'
    /// bounds are rows of the QP.
    pub fn solve(
        &mut self,
        horizon: &Horizon,
        lin: &Linearization,
        z_bar: &[f64],
        bounded: impl Fn(usize) -> bool,
    ) -> Result<QpSolution, QpError> {
        let n = horizon.variable_count();
        let nx = horizon.state_count();
        let steps = horizon.steps;
        let dynamics_rows = steps * nx;
        let mut gradient = vec![0.0; n];
        horizon.cost_gradient(z_bar, &mut gradient);
        let placements: Vec<Placement> = lin
            .blocks
            .iter()
            .map(|b| Placement::of(horizon, b))
            .collect();
        let local = local_indices(n, &placements);
        let mut reduced = Vec::with_capacity(lin.blocks.len());
        let mut maps = Vec::with_capacity(lin.blocks.len());
        for (b, place) in placements.iter().enumerate() {
            let (map, red) = reduce(horizon, lin, b, place, &local, &gradient)?;
            maps.push(map);
            reduced.push(red);
        }
        // P: each block's reduced Hessian on its inputs; q likewise.
        let mut p = Triplets::default();
        let mut q = vec![0.0; n];
        for (place, red) in placements.iter().zip(&reduced) {
            for (c, &gc) in place.inputs.iter().enumerate() {
                q[gc] = red.g_red[c];
                for (r, &gr) in place.inputs.iter().enumerate() {
                    if gr <= gc {
                        p.push(gr, gc, red.h_red[(r, c)]);
                    }
                }
            }
        }
        let p = p.into_csc(n, n);
        // A: the dynamics, then the horizon's rows.
        let mut a = Triplets::default();
        let mut b = Vec::new();
        for ((row, col), v) in lin.jacobian_entries(horizon) {
            a.push(row, col, v);
        }
        b.extend(lin.residual.iter().map(|r| -r));
        let (other_rows, equalities) = rows(horizon, bounded);
        for (r, row) in other_rows.iter().enumerate() {
            let mut rhs = row.rhs;
            for (j, coef) in &row.terms {
                rhs -= coef * z_bar[*j];
                a.push(dynamics_rows + r, *j, *coef);
            }
            b.push(rhs);
        }
        let m = b.len();
        let a = a.into_csc(m, n);
        let structure = Structure {
            p_colptr: p.colptr.clone(),
            p_rowval: p.rowval.clone(),
            a_colptr: a.colptr.clone(),
            a_rowval: a.rowval.clone(),
            equalities: dynamics_rows + equalities,
        };
        let sol = self.workspace.solve(
            structure,
            &ClarabelQp {
                p: &p,
                q: &q,
                a: &a,
                b: &b,
                equalities: dynamics_rows + equalities,
            },
        )?;
        let delta = &sol.x;
        // Aᵀλ of the horizon's rows (the dynamics rows excluded).
        let mut a_lambda = vec![0.0; n];
        for (row, lambda) in other_rows.iter().zip(&sol.z[dynamics_rows..]) {
            for (j, coef) in &row.terms {
                a_lambda[*j] += coef * lambda;
            }
        }
        let mut predicted_decrease = 0.0;
        let mut duals = vec![0.0; dynamics_rows];
        for (b, ((block, place), red)) in
            lin.blocks.iter().zip(&placements).zip(&reduced).enumerate()
        {
            let du =
                DVector::from_iterator(place.inputs.len(), place.inputs.iter().map(|&g| delta[g]));
            predicted_decrease -= red.g_red.dot(&du) + 0.5 * du.dot(&(&red.h_red * &du));
            let d_local = DVector::from_iterator(
                place.states.len() + place.inputs.len(),
                place.all().map(|g| delta[g]),
            );
            let v = &red.h * &d_local + &red.g;
            let rhs: Vec<f64> = place
                .states
                .iter()
                .enumerate()
                .map(|(l, &g)| -(v[l] + a_lambda[g]))
                .collect();
            let y = maps[b].adjoint(&rhs);
            let nxb = block.states.len();
            for k in 0..steps {
                for i in 0..nxb {
                    duals[k * nx + block.states.start + i] = y[k * nxb + i];
                }
            }
        }
        let e = horizon.equalities.len();
        Ok(QpSolution {
            z: z_bar.iter().zip(delta).map(|(z, d)| z + d).collect(),
            dynamics_duals: duals,
            equality_duals: sol.z[dynamics_rows..dynamics_rows + e].to_vec(),
            predicted_decrease,
            iterations: sol.iterations,
        })
    }
}

/// Block `b`'s reduced Hessian and gradient, convexified, and its dynamics
/// map (for the multipliers).
fn reduce(
    horizon: &Horizon,
    lin: &Linearization,
    b: usize,
    place: &Placement,
    local: &[usize],
    gradient: &[f64],
) -> Result<(BlockDynamics, Reduced), QpError> {
    let reduction =
        Reduction::of(horizon, lin, b, place, local, gradient).ok_or(QpError::SingularDynamics)?;
    let mut h_red = reduction.w;
    convexify(&mut h_red);
    Ok((
        reduction.map,
        Reduced {
            h: reduction.h,
            g: reduction.g,
            h_red,
            g_red: reduction.g_red,
        },
    ))
}
