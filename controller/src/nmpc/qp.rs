//! The SQP's quadratic subproblem on Clarabel, with a sparsity pattern
//! built once and data updated in place between iterations.
//!
//! In the step Δ = z − z̄ (so that the objective's magnitude is that of
//! the cost's change and Clarabel's relative tolerances mean something):
//!
//! ```text
//! minimize    ½ Δᵀ P Δ + ∇cost(z̄)ᵀ Δ    P = diag(2 w) + H
//! subject to  J Δ = −r(z̄)               (linearized dynamics, Zero cone)
//!             E Δ = e − E z̄             (linear equalities, Zero cone)
//!             ±Δ_i ≤ ±(bound_i − z̄_i)   (finite bounds, Nonnegative cone)
//!             G Δ ≤ h − G z̄             (linear inequalities, Nonnegative cone)
//! ```

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::problem::Horizon;

/// A sparse matrix assembled from (row, column) entries in a fixed order;
/// `positions[e]` is entry e's place in the CSC value array.
#[derive(Debug, Clone)]
struct Pattern {
    matrix: CscMatrix<f64>,
    positions: Vec<usize>,
}

impl Pattern {
    fn new(rows: usize, cols: usize, entries: &[(usize, usize)]) -> Self {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_by_key(|&e| (entries[e].1, entries[e].0));
        let mut colptr = vec![0usize; cols + 1];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut positions = vec![0usize; entries.len()];
        for (p, &e) in order.iter().enumerate() {
            let (r, c) = entries[e];
            colptr[c + 1] += 1;
            rowval.push(r);
            positions[e] = p;
        }
        for c in 0..cols {
            colptr[c + 1] += colptr[c];
        }
        let nzval = vec![0.0; entries.len()];
        Pattern {
            matrix: CscMatrix::new(rows, cols, colptr, rowval, nzval),
            positions,
        }
    }

    fn set(&mut self, values: &[f64]) {
        for (e, v) in values.iter().enumerate() {
            self.matrix.nzval[self.positions[e]] = *v;
        }
    }
}

/// What identifies the structure of the QP: when it changes, the solver is
/// rebuilt.
#[derive(Debug, Clone, PartialEq)]
struct Signature {
    variables: usize,
    jacobian: Vec<(usize, usize)>,
    hessian: Vec<(usize, usize)>,
    equalities: Vec<Vec<usize>>,
    inequalities: Vec<Vec<usize>>,
    lower: Vec<bool>,
    upper: Vec<bool>,
}

/// The QP solution.
#[derive(Debug, Clone)]
pub(crate) struct QpSolution {
    /// Primal solution z.
    pub z: Vec<f64>,
    /// Multipliers of the linearized dynamics rows.
    pub dynamics_duals: Vec<f64>,
    /// Multipliers of the remaining rows (equalities, bounds, inequalities).
    pub other_duals: Vec<f64>,
    /// Clarabel's iterations.
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("QP not solved: {0}")]
pub struct QpError(pub String);

/// The persistent QP solver of one horizon structure.
pub(crate) struct Qp {
    signature: Signature,
    a: Pattern,
    /// Row of every entry of the non-dynamics part of A, for gradients.
    other_rows: Vec<(usize, usize, f64)>,
    dynamics_rows: usize,
    /// Rows of the simple bounds.
    bound_rows: std::ops::Range<usize>,
    rows: usize,
    solver: Option<DefaultSolver<f64>>,
    p: Pattern,
    cones: Vec<SupportedConeT<f64>>,
    b_static: Vec<f64>,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("rows", &self.rows)
            .field("variables", &self.signature.variables)
            .finish_non_exhaustive()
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
        .max_iter(100)
        .build()
        .unwrap_or_default()
}

impl Qp {
    /// The QP of `horizon` with the dynamics Jacobian pattern `jacobian`
    /// (entries (row, column), rows 0..dynamics_rows) and the strictly
    /// upper-triangular pattern `hessian` of the Lagrangian's curvature.
    pub fn new(
        horizon: &Horizon,
        dynamics_rows: usize,
        jacobian: &[(usize, usize)],
        hessian: &[(usize, usize)],
    ) -> Self {
        let n = horizon.variable_count();
        let signature = Signature {
            variables: n,
            jacobian: jacobian.to_vec(),
            hessian: hessian.to_vec(),
            equalities: rows_pattern(&horizon.equalities),
            inequalities: rows_pattern(&horizon.inequalities),
            lower: horizon.lower.iter().map(|v| v.is_finite()).collect(),
            upper: horizon.upper.iter().map(|v| v.is_finite()).collect(),
        };
        let mut entries = jacobian.to_vec();
        let mut other_rows = Vec::new();
        let mut row = dynamics_rows;
        let mut b_static = Vec::new();
        let push_row = |entries: &mut Vec<(usize, usize)>,
                        other: &mut Vec<(usize, usize, f64)>,
                        terms: &[(usize, f64)],
                        row: usize| {
            for (j, a) in terms {
                entries.push((row, *j));
                other.push((row, *j, *a));
            }
        };
        for eq in &horizon.equalities {
            push_row(&mut entries, &mut other_rows, &eq.terms, row);
            b_static.push(eq.rhs);
            row += 1;
        }
        let equality_rows = row;
        let bounds_start = row;
        for i in 0..n {
            if horizon.upper[i].is_finite() {
                push_row(&mut entries, &mut other_rows, &[(i, 1.0)], row);
                b_static.push(horizon.upper[i]);
                row += 1;
            }
            if horizon.lower[i].is_finite() {
                push_row(&mut entries, &mut other_rows, &[(i, -1.0)], row);
                b_static.push(-horizon.lower[i]);
                row += 1;
            }
        }
        let bound_rows = bounds_start..row;
        for ineq in &horizon.inequalities {
            push_row(&mut entries, &mut other_rows, &ineq.terms, row);
            b_static.push(ineq.rhs);
            row += 1;
        }
        let rows = row;
        let mut a = Pattern::new(rows, n, &entries);
        let mut values = vec![0.0; jacobian.len()];
        values.extend(other_rows.iter().map(|(_, _, v)| *v));
        a.set(&values);
        let mut p_entries: Vec<(usize, usize)> = (0..n).map(|i| (i, i)).collect();
        p_entries.extend_from_slice(hessian);
        let p = Pattern::new(n, n, &p_entries);
        let mut cones = vec![SupportedConeT::ZeroConeT(equality_rows)];
        if rows > equality_rows {
            cones.push(SupportedConeT::NonnegativeConeT(rows - equality_rows));
        }
        Qp {
            signature,
            a,
            other_rows,
            dynamics_rows,
            bound_rows,
            rows,
            solver: None,
            p,
            cones,
            b_static,
        }
    }

    /// Whether this QP fits `horizon`, `jacobian` and `hessian` (else
    /// build a new one).
    pub fn fits(
        &self,
        horizon: &Horizon,
        jacobian: &[(usize, usize)],
        hessian: &[(usize, usize)],
    ) -> bool {
        self.signature.variables == horizon.variable_count()
            && self.signature.jacobian == jacobian
            && self.signature.hessian == hessian
            && self.signature.equalities == rows_pattern(&horizon.equalities)
            && self.signature.inequalities == rows_pattern(&horizon.inequalities)
            && self
                .signature
                .lower
                .iter()
                .zip(&horizon.lower)
                .all(|(f, v)| *f == v.is_finite())
            && self
                .signature
                .upper
                .iter()
                .zip(&horizon.upper)
                .all(|(f, v)| *f == v.is_finite())
    }

    /// Adds Aᵀ y of the linear equality and inequality rows (not the simple
    /// bounds, whose multipliers the caller eliminates) to `grad`.
    pub fn add_linear_rows_transposed(&self, duals: &[f64], grad: &mut [f64]) {
        for (row, col, a) in &self.other_rows {
            if !self.bound_rows.contains(row) {
                grad[*col] += a * duals[row - self.dynamics_rows];
            }
        }
    }

    /// Solves the QP linearized at z̄ for the step: Jacobian values (in
    /// pattern order), the residual r(z̄), the curvature H (diagonal, then
    /// the `hessian` pattern's values). Returns z̄ + Δ.
    pub fn solve(
        &mut self,
        horizon: &Horizon,
        jacobian_values: &[f64],
        residual: &[f64],
        curvature: &[f64],
        z_bar: &[f64],
    ) -> Result<QpSolution, QpError> {
        let n = horizon.variable_count();
        let mut p_values: Vec<f64> = horizon.weights.iter().map(|w| 2.0 * w).collect();
        p_values.extend_from_slice(&curvature[n..]);
        for (p, h) in p_values.iter_mut().zip(&curvature[..n]) {
            *p += h;
        }
        let mut q = vec![0.0; n];
        horizon.cost_gradient(z_bar, &mut q);
        let mut b: Vec<f64> = residual.iter().map(|r| -r).collect();
        let dot = |terms: &[(usize, f64)]| terms.iter().map(|(j, a)| a * z_bar[*j]).sum::<f64>();
        let mut statics = Vec::with_capacity(self.b_static.len());
        statics.extend(horizon.equalities.iter().map(|r| r.rhs - dot(&r.terms)));
        for ((lo, hi), z) in horizon.lower.iter().zip(&horizon.upper).zip(z_bar) {
            if hi.is_finite() {
                statics.push(hi - z);
            }
            if lo.is_finite() {
                statics.push(z - lo);
            }
        }
        statics.extend(horizon.inequalities.iter().map(|r| r.rhs - dot(&r.terms)));
        self.b_static = statics;
        b.extend_from_slice(&self.b_static);
        let others = other_values(horizon);
        for (entry, v) in self.other_rows.iter_mut().zip(&others) {
            entry.2 = *v;
        }
        let mut a_values = jacobian_values.to_vec();
        a_values.extend(others);

        // Values go into the CSC arrays through the patterns (entry order is
        // not CSC order).
        self.a.set(&a_values);
        self.p.set(&p_values);
        match self.solver.as_mut() {
            Some(solver) => {
                solver
                    .update_P(&self.p.matrix.nzval)
                    .and_then(|()| solver.update_q(&q))
                    .and_then(|()| solver.update_A(&self.a.matrix.nzval))
                    .and_then(|()| solver.update_b(&b))
                    .map_err(|e| QpError(format!("data update: {e}")))?;
            }
            None => {
                let solver = DefaultSolver::new(
                    &self.p.matrix,
                    &q,
                    &self.a.matrix,
                    &b,
                    &self.cones,
                    settings(),
                )
                .map_err(|e| QpError(format!("setup: {e}")))?;
                self.solver = Some(solver);
            }
        }
        let solver = self
            .solver
            .as_mut()
            .ok_or_else(|| QpError("no solver".to_owned()))?;
        solver.solve();
        let s = &solver.solution;
        match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => return Err(QpError(format!("{other:?}"))),
        }
        if s.x.iter().any(|v| !v.is_finite()) {
            return Err(QpError("non-finite solution".to_owned()));
        }
        Ok(QpSolution {
            z: s.x.iter().zip(z_bar).map(|(d, z)| z + d).collect(),
            dynamics_duals: s.z[..self.dynamics_rows].to_vec(),
            other_duals: s.z[self.dynamics_rows..self.rows].to_vec(),
            iterations: s.iterations,
        })
    }
}

fn rows_pattern(rows: &[super::problem::LinearRow]) -> Vec<Vec<usize>> {
    rows.iter()
        .map(|r| r.terms.iter().map(|(j, _)| *j).collect())
        .collect()
}

/// Coefficients of the non-dynamics rows in pattern order.
fn other_values(horizon: &Horizon) -> Vec<f64> {
    let mut values = Vec::new();
    for eq in &horizon.equalities {
        values.extend(eq.terms.iter().map(|(_, a)| *a));
    }
    for i in 0..horizon.variable_count() {
        if horizon.upper[i].is_finite() {
            values.push(1.0);
        }
        if horizon.lower[i].is_finite() {
            values.push(-1.0);
        }
    }
    for ineq in &horizon.inequalities {
        values.extend(ineq.terms.iter().map(|(_, a)| *a));
    }
    values
}
