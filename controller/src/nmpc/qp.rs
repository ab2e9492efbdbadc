//! The SQP's quadratic subproblem, condensed onto the inputs and solved
//! on Clarabel with a pattern built once and data updated in place.
//!
//! In the step Δ = z − z̄, the linearized dynamics J_x Δx + J_u Δu = −r(z̄)
//! fix the states: Δx = S Δu + s₀ with S = −J_x⁻¹ J_u, s₀ = −J_x⁻¹ r (J_x
//! is block bidiagonal with invertible diagonal blocks I − T_s ∂f/∂x). With
//! T = [S; I] and t = [s₀; 0], the full-space model ½ ΔᵀHΔ + gᵀΔ
//! (H = diag(2w) + Σ y_i ∇²r_i, the Lagrangian Hessian) becomes
//!
//! ```text
//! minimize    ½ Δuᵀ H_r Δu + g_rᵀ Δu      H_r = Tᵀ H T,  g_r = Tᵀ (H t + g)
//! subject to  (E T) Δu = e − E (z̄ + t)                     (Zero cone)
//!             ±(T Δu)_i ≤ ±(bound_i − z̄_i − t_i)            (Nonnegative)
//!             (G T) Δu ≤ h − G (z̄ + t)                      (Nonnegative)
//! ```
//!
//! H_r is the Hessian on the constraints' null space, the one second-order
//! optimality is about: where it is indefinite its eigenvalues are raised
//! to a small positive floor, so every QP is strictly convex and its step a
//! descent direction, and near a minimizer (H_r positive definite) the
//! step is the exact Newton step. The dynamics' multipliers, needed for
//! the next curvature, follow from stationarity in the states:
//! J_xᵀ y = −(H Δ + g + Aᵀ λ)_x.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use super::problem::{Horizon, LinearRow};

/// The QP solution.
#[derive(Debug, Clone)]
pub(crate) struct QpSolution {
    /// The new point z̄ + Δ.
    pub z: Vec<f64>,
    /// Multipliers of the dynamics rows.
    pub dynamics_duals: Vec<f64>,
    /// Decrease of the cost the QP model predicts, −(g_rᵀΔu + ½ Δuᵀ H_r Δu).
    pub predicted_decrease: f64,
    /// Clarabel's iterations.
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("QP not solved: {0}")]
pub struct QpError(pub String);

/// One constraint row of the condensed QP before condensing: a sparse row
/// over z and its right-hand side, `a·z (= or ≤) rhs`.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    terms: Vec<(usize, f64)>,
    rhs: f64,
}

/// The constraint rows of a horizon: equalities, then finite bounds
/// (upper, lower per variable), then inequalities.
fn rows(horizon: &Horizon) -> (Vec<Row>, usize) {
    let mut rows: Vec<Row> = horizon.equalities.iter().map(row_of).collect();
    let equalities = rows.len();
    for i in 0..horizon.variable_count() {
        if horizon.upper[i].is_finite() {
            rows.push(Row {
                terms: vec![(i, 1.0)],
                rhs: horizon.upper[i],
            });
        }
        if horizon.lower[i].is_finite() {
            rows.push(Row {
                terms: vec![(i, -1.0)],
                rhs: -horizon.lower[i],
            });
        }
    }
    rows.extend(horizon.inequalities.iter().map(row_of));
    (rows, equalities)
}

fn row_of(r: &LinearRow) -> Row {
    Row {
        terms: r.terms.clone(),
        rhs: r.rhs,
    }
}

fn settings() -> DefaultSettings<f64> {
    // Presolve off and structural zeros kept: required for data updates.
    // Equilibration off: Clarabel computes it once at setup and reapplies
    // it to updated data, so a QP's answer would depend on the first QP the
    // solver saw; without it a QP's answer depends on its own data only.
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .equilibrate_enable(false)
        .iterative_refinement_max_iter(2)
        .max_iter(100)
        .build()
        .unwrap_or_default()
}

/// The persistent condensed QP of one horizon structure: dense P (upper
/// triangle), and A with the structural pattern of the condensing: a row's
/// term on input u_k touches that input's column, a term on a state x_k
/// the columns of u_0 … u_{k−1} (the inputs it depends on).
pub(crate) struct Qp {
    inputs: usize,
    row_count: usize,
    equalities: usize,
    /// Columns (inputs) every condensed row can touch.
    row_columns: Vec<Vec<usize>>,
    solver: Option<DefaultSolver<f64>>,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("inputs", &self.inputs)
            .field("rows", &self.row_count)
            .finish_non_exhaustive()
    }
}

/// A dense CSC matrix with every entry stored (column-major), or only the
/// upper triangle.
fn dense_csc(
    m: usize,
    n: usize,
    upper_only: bool,
    value: impl Fn(usize, usize) -> f64,
) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        let last = if upper_only { (j + 1).min(m) } else { m };
        for i in 0..last {
            rowval.push(i);
            nzval.push(value(i, j));
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// An m × n CSC matrix with the entries `row_columns[i]` of every row i.
fn sparse_csc(
    m: usize,
    n: usize,
    row_columns: &[Vec<usize>],
    value: impl Fn(usize, usize) -> f64,
) -> CscMatrix<f64> {
    let mut by_column: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, cols) in row_columns.iter().enumerate() {
        for c in cols {
            by_column[*c].push(i);
        }
    }
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for (j, rows) in by_column.iter().enumerate() {
        for i in rows {
            rowval.push(*i);
            nzval.push(value(*i, j));
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

impl Qp {
    /// An empty QP; its solver is built at the first solve.
    pub fn new() -> Self {
        Qp {
            inputs: 0,
            row_count: 0,
            equalities: 0,
            row_columns: Vec::new(),
            solver: None,
        }
    }

    /// Solves the QP at z̄. `jacobian` holds (row, column, value) entries of
    /// ∂r/∂z, `residual` is r(z̄), `curvature` the Lagrangian curvature as
    /// (a, b, h) entries (a ≤ b; off-diagonal ones count for both
    /// triangles).
    pub fn solve(
        &mut self,
        horizon: &Horizon,
        jacobian: &[((usize, usize), f64)],
        residual: &[f64],
        curvature: &[((usize, usize), f64)],
        z_bar: &[f64],
    ) -> Result<QpSolution, QpError> {
        let n = horizon.variable_count();
        let nxs = horizon.steps * horizon.state_count();
        let nus = n - nxs;
        // Dense J = [J_x J_u] (states come first in z).
        let mut jx = DMatrix::<f64>::zeros(nxs, nxs);
        let mut ju = DMatrix::<f64>::zeros(nxs, nus);
        for ((r, c), v) in jacobian {
            if *c < nxs {
                jx[(*r, *c)] += v;
            } else {
                ju[(*r, *c - nxs)] += v;
            }
        }
        let lu = jx.clone().lu();
        let s = lu
            .solve(&(-&ju))
            .ok_or_else(|| QpError("singular dynamics Jacobian".to_owned()))?;
        let s0 = lu
            .solve(&(-DVector::from_column_slice(residual)))
            .ok_or_else(|| QpError("singular dynamics Jacobian".to_owned()))?;
        // T = [S; I], t = [s0; 0].
        let mut t_mat = DMatrix::<f64>::zeros(n, nus);
        t_mat.view_mut((0, 0), (nxs, nus)).copy_from(&s);
        for j in 0..nus {
            t_mat[(nxs + j, j)] = 1.0;
        }
        let mut t_vec = DVector::<f64>::zeros(n);
        t_vec.rows_mut(0, nxs).copy_from(&s0);
        // Full-space H and g.
        let mut h = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            h[(i, i)] = 2.0 * horizon.weights[i];
        }
        for ((a, b), v) in curvature {
            h[(*a, *b)] += v;
            if a != b {
                h[(*b, *a)] += v;
            }
        }
        let mut g = DVector::<f64>::zeros(n);
        horizon.cost_gradient(z_bar, g.as_mut_slice());
        let ht = &h * &t_mat;
        let mut h_red = t_mat.transpose() * &ht;
        let g_red = t_mat.transpose() * (&h * &t_vec + &g);
        // Symmetrize and raise the eigenvalues to a floor where needed.
        h_red = (&h_red + h_red.transpose()) * 0.5;
        let eigen = nalgebra::SymmetricEigen::new(h_red.clone());
        let top = eigen.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
        let floor = 1e-8 * (1.0 + top);
        if eigen.eigenvalues.iter().any(|l| *l < floor) {
            let raised = eigen.eigenvalues.map(|l| l.max(floor));
            h_red = &eigen.eigenvectors
                * DMatrix::from_diagonal(&raised)
                * eigen.eigenvectors.transpose();
        }
        // Condensed rows: (a T) Δu (= or ≤) rhs − a (z̄ + t).
        let (all_rows, equalities) = rows(horizon);
        let m = all_rows.len();
        let mut a_red = DMatrix::<f64>::zeros(m, nus);
        let mut b = vec![0.0; m];
        for (r, row) in all_rows.iter().enumerate() {
            let mut rhs = row.rhs;
            for (j, a) in &row.terms {
                rhs -= a * (z_bar[*j] + t_vec[*j]);
                for c in 0..nus {
                    a_red[(r, c)] += a * t_mat[(*j, c)];
                }
            }
            b[r] = rhs;
        }
        let nx = horizon.state_count();
        let nu = nus / horizon.steps;
        let row_columns: Vec<Vec<usize>> = all_rows
            .iter()
            .map(|row| {
                let mut cols: Vec<usize> = Vec::new();
                for (j, _) in &row.terms {
                    if *j < nxs {
                        // x_k, k = j / nx + 1, depends on u_0 … u_{k−1}.
                        cols.extend(0..(j / nx + 1) * nu);
                    } else {
                        cols.push(j - nxs);
                    }
                }
                cols.sort_unstable();
                cols.dedup();
                cols
            })
            .collect();
        let p = dense_csc(nus, nus, true, |i, j| h_red[(i, j)]);
        let a = sparse_csc(m, nus, &row_columns, |i, j| a_red[(i, j)]);
        let q: Vec<f64> = g_red.iter().copied().collect();
        let fits = self.solver.is_some()
            && self.inputs == nus
            && self.row_count == m
            && self.equalities == equalities
            && self.row_columns == row_columns;
        if fits {
            if let Some(solver) = self.solver.as_mut() {
                solver
                    .update_P(&p.nzval)
                    .and_then(|()| solver.update_q(&q))
                    .and_then(|()| solver.update_A(&a.nzval))
                    .and_then(|()| solver.update_b(&b))
                    .map_err(|e| QpError(format!("data update: {e}")))?;
            }
        } else {
            let mut cones = Vec::new();
            if equalities > 0 {
                cones.push(SupportedConeT::ZeroConeT(equalities));
            }
            if m > equalities {
                cones.push(SupportedConeT::NonnegativeConeT(m - equalities));
            }
            let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings())
                .map_err(|e| QpError(format!("setup: {e}")))?;
            self.solver = Some(solver);
            self.inputs = nus;
            self.row_count = m;
            self.equalities = equalities;
            self.row_columns = row_columns;
        }
        let solver = self
            .solver
            .as_mut()
            .ok_or_else(|| QpError("no solver".to_owned()))?;
        solver.solve();
        let sol = &solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => return Err(QpError(format!("{other:?}"))),
        }
        if sol.x.iter().any(|v| !v.is_finite()) {
            return Err(QpError("non-finite solution".to_owned()));
        }
        let du = DVector::from_column_slice(&sol.x);
        let predicted_decrease = -(g_red.dot(&du) + 0.5 * du.dot(&(&h_red * &du)));
        let delta = &t_mat * &du + &t_vec;
        // Multipliers of the dynamics: J_xᵀ y = −(H Δ + g + Aᵀ λ)_x.
        let mut v = &h * &delta + &g;
        for (row, lambda) in all_rows.iter().zip(&sol.z) {
            for (j, a) in &row.terms {
                v[*j] += a * lambda;
            }
        }
        let y = jx
            .transpose()
            .lu()
            .solve(&(-v.rows(0, nxs).into_owned()))
            .map(|y| y.iter().copied().collect())
            .unwrap_or_else(|| vec![0.0; nxs]);
        Ok(QpSolution {
            z: z_bar.iter().zip(delta.iter()).map(|(z, d)| z + d).collect(),
            dynamics_duals: y,
            predicted_decrease,
            iterations: sol.iterations,
        })
    }
}
