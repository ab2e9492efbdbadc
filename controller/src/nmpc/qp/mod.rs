//! The SQP's quadratic subproblem at an iterate z̄, in one of two layouts
//! with the same answer, both solved on Clarabel with a pattern built once
//! and data updated in place (the condensed one, if the settings say so,
//! on the dense interior point of [`dense`] first):
//!
//! * [`condensed`] — the states eliminated through the linearized dynamics,
//!   the QP dense in the inputs: the fastest for one small building.
//! * [`sparse`] — the states kept as QP variables, the KKT matrix sparse
//!   (one small dense block per model block), the cost growing about
//!   linearly in the number of blocks: for a network.
//!
//! In both, the Lagrangian Hessian is reduced to the null space of the
//! dynamics and raised to positive definite where it is not (an eigenvalue
//! floor), block by block in the sparse layout, so every QP is strictly
//! convex in the directions the dynamics leave free, and near a minimizer
//! the step is the exact Newton step. The dynamics' multipliers follow from
//! stationarity in the states, J_xᵀ y = −(H Δ + g + Aᵀ λ)_x.

pub(crate) mod condensed;
mod dense;
pub(crate) mod low_rank;
pub(crate) mod sparse;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::{Deserialize, Serialize};

use super::problem::{Horizon, LinearRow};

/// The QP solution.
#[derive(Debug, Clone)]
pub(crate) struct QpSolution {
    /// The new point z̄ + Δ.
    pub z: Vec<f64>,
    /// Multipliers of the dynamics rows.
    pub dynamics_duals: Vec<f64>,
    /// Multipliers of the horizon's linear equalities, in order.
    pub equality_duals: Vec<f64>,
    /// Decrease of the cost the QP model predicts, −(gᵀΔ + ½ ΔᵀHΔ) on the
    /// convexified reduced Hessian.
    pub predicted_decrease: f64,
    /// Clarabel's iterations.
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum QpError {
    /// The linearized constraints have no common point.
    #[error("the QP is infeasible")]
    Infeasible,
    /// The QP's cost is unbounded below (a convexification failure).
    #[error("the QP is unbounded")]
    Unbounded,
    /// Clarabel reached its iteration limit.
    #[error("the QP solver reached its iteration limit")]
    IterationLimit,
    /// Clarabel stopped on numerical trouble or lack of progress.
    #[error("the QP solver stopped on numerical trouble")]
    Numerical,
    /// Clarabel refused the QP's data (setup or update).
    #[error("the QP solver refused the problem data")]
    Setup,
    /// The linearized dynamics cannot be solved for the states.
    #[error("the dynamics Jacobian is singular")]
    SingularDynamics,
    /// The solution holds NaN or infinite values.
    #[error("the QP solution is not finite")]
    NonFinite,
    /// A stop was requested ([`crate::stop`]) before the QP was solved.
    #[error("the solve was asked to stop")]
    Stopped,
}

impl QpError {
    /// The error of a Clarabel status, or None for a usable solution.
    fn of_status(status: SolverStatus) -> Option<QpError> {
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => None,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Some(QpError::Infeasible)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                Some(QpError::Unbounded)
            }
            SolverStatus::MaxIterations => Some(QpError::IterationLimit),
            SolverStatus::Unsolved
            | SolverStatus::MaxTime
            | SolverStatus::NumericalError
            | SolverStatus::InsufficientProgress
            | SolverStatus::CallbackTerminated => Some(QpError::Numerical),
        }
    }
}

/// One constraint row over z and its right-hand side, `a·z (= or ≤) rhs`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Row {
    pub terms: Vec<(usize, f64)>,
    pub rhs: f64,
}

impl Row {
    fn of(r: &LinearRow) -> Row {
        Row {
            terms: r.terms.clone(),
            rhs: r.rhs,
        }
    }
}

/// The constraint rows of a horizon: equalities, then the finite bounds of
/// the variables `bounded` admits (upper, lower per variable), then
/// inequalities. Returns the rows and the number of equalities.
pub(crate) fn rows(horizon: &Horizon, bounded: impl Fn(usize) -> bool) -> (Vec<Row>, usize) {
    let mut rows: Vec<Row> = horizon.equalities.iter().map(Row::of).collect();
    let equalities = rows.len();
    for i in (0..horizon.variable_count()).filter(|i| bounded(*i)) {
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
    rows.extend(horizon.inequalities.iter().map(Row::of));
    (rows, equalities)
}

/// Clarabel's settings for every QP, written out: presolve off and
/// structural zeros kept (required for data updates in place);
/// equilibration off (Clarabel computes it once at setup and reapplies it to
/// updated data, so a QP's answer would depend on the first QP the solver
/// saw; without it a QP's answer depends on its own data only, which makes
/// `dhn solve` replays exact).
fn settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        equilibrate_enable: false,
        iterative_refinement_max_iter: 2,
        max_iter: 100,
        ..DefaultSettings::default()
    }
}

/// A Clarabel solver kept across QPs of one structure: rebuilt when the
/// structure changes, its data updated in place otherwise.
pub(crate) struct Workspace<K: PartialEq> {
    key: Option<K>,
    solver: Option<DefaultSolver<f64>>,
}

impl<K: PartialEq> Default for Workspace<K> {
    fn default() -> Self {
        Workspace {
            key: None,
            solver: None,
        }
    }
}

impl<K: PartialEq> std::fmt::Debug for Workspace<K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace")
            .field("built", &self.solver.is_some())
            .finish_non_exhaustive()
    }
}

/// A QP in Clarabel's form: minimize ½ xᵀPx + qᵀx subject to Ax + s = b,
/// s in `equalities` zero cones then nonnegative.
pub(crate) struct ClarabelQp<'a> {
    /// Upper triangle of P.
    pub p: &'a CscMatrix<f64>,
    pub q: &'a Vec<f64>,
    pub a: &'a CscMatrix<f64>,
    pub b: &'a Vec<f64>,
    pub equalities: usize,
}

/// Clarabel's primal and dual solution.
pub(crate) struct ClarabelSolution {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub iterations: u32,
}

impl<K: PartialEq> Workspace<K> {
    /// Solves `qp`, whose sparsity structure is described by `key`.
    pub fn solve(&mut self, key: K, qp: &ClarabelQp<'_>) -> Result<ClarabelSolution, QpError> {
        let fits = self.solver.is_some() && self.key.as_ref() == Some(&key);
        match self.solver.as_mut().filter(|_| fits) {
            Some(solver) => solver
                .update_P(&qp.p.nzval)
                .and_then(|()| solver.update_q(qp.q))
                .and_then(|()| solver.update_A(&qp.a.nzval))
                .and_then(|()| solver.update_b(qp.b))
                .map_err(|_| QpError::Setup)?,
            None => {
                let m = qp.b.len();
                let mut cones = Vec::new();
                if qp.equalities > 0 {
                    cones.push(SupportedConeT::ZeroConeT(qp.equalities));
                }
                if m > qp.equalities {
                    cones.push(SupportedConeT::NonnegativeConeT(m - qp.equalities));
                }
                let solver = DefaultSolver::new(qp.p, qp.q, qp.a, qp.b, &cones, settings())
                    .map_err(|_| QpError::Setup)?;
                self.solver = Some(solver);
                self.key = Some(key);
            }
        }
        let solver = self.solver.as_mut().ok_or(QpError::Setup)?;
        solver.solve();
        let sol = &solver.solution;
        if let Some(e) = QpError::of_status(sol.status) {
            return Err(e);
        }
        if sol.x.iter().chain(&sol.z).any(|v| !v.is_finite()) {
            return Err(QpError::NonFinite);
        }
        Ok(ClarabelSolution {
            x: sol.x.clone(),
            z: sol.z.clone(),
            iterations: sol.iterations,
        })
    }
}

/// An m × n CSC matrix with the entries `row_columns[i]` of every row i
/// (each row's columns in increasing order).
pub(crate) fn csc_by_rows(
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

/// Raises the eigenvalues of the symmetric matrix `h` to at least
/// 1e-8 (1 + max |λ|) where any lies below: the reduced Hessian's
/// convexification.
pub(crate) fn raise_eigenvalues(h: &mut nalgebra::DMatrix<f64>) {
    // Every eigenvalue is at most the largest absolute row sum: if h less
    // 1e-8 (1 + that) I is positive definite, no eigenvalue lies below the
    // floor and h stays as it is, without the eigendecomposition (a
    // Cholesky factorization costs a tenth of it; the reduced Hessians of
    // the buildings' local steps are mostly well inside).
    let k = h.nrows();
    let row_sum = (0..k)
        .map(|i| h.row(i).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    let margin = 1e-8 * (1.0 + row_sum);
    let shifted = &*h - nalgebra::DMatrix::identity(k, k) * margin;
    if row_sum.is_finite() && crate::nmpc::cholesky::cholesky(shifted).is_some() {
        return;
    }
    let eigen = nalgebra::SymmetricEigen::new(h.clone());
    let top = eigen.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let floor = 1e-8 * (1.0 + top);
    if eigen.eigenvalues.iter().any(|l| *l < floor) {
        let raised = eigen.eigenvalues.map(|l| l.max(floor));
        *h = &eigen.eigenvectors
            * nalgebra::DMatrix::from_diagonal(&raised)
            * eigen.eigenvectors.transpose();
    }
}

#[cfg(test)]
mod tests {
    use super::raise_eigenvalues;
    use nalgebra::DMatrix;

    /// V diag(λ) Vᵀ for an orthogonal V of a fixed fill.
    fn with_eigenvalues(values: &[f64]) -> DMatrix<f64> {
        let k = values.len();
        let m = DMatrix::from_fn(k, k, |i, j| ((i * 5 + j * 3) as f64 * 0.7).sin());
        let v = m.qr().q();
        let h = &v
            * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(values))
            * v.transpose();
        (&h + h.transpose()) * 0.5
    }

    #[test]
    fn a_hessian_well_inside_stays_as_it_is_and_one_below_the_floor_is_raised() {
        let inside = with_eigenvalues(&[1.0, 2.0, 5.0, 40.0]);
        let mut h = inside.clone();
        raise_eigenvalues(&mut h);
        assert_eq!(
            h, inside,
            "no eigenvalue below the floor: unchanged to the bit"
        );
        let indefinite = with_eigenvalues(&[-3.0, 1e-12, 2.0, 10.0]);
        let mut h = indefinite.clone();
        raise_eigenvalues(&mut h);
        let raised = nalgebra::SymmetricEigen::new(h).eigenvalues;
        let floor = 1e-8 * (1.0 + 10.0);
        assert!(
            raised.min() >= 0.99 * floor,
            "raised to the floor: {raised}"
        );
        assert!((raised.max() - 10.0).abs() < 1e-9);
    }
}
