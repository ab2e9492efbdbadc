//! Nonlinear MPC machinery (SPEC §3.1): the horizon NLP of a multi-affine
//! prediction model, solved by SQP with QPs in a condensed or a sparse
//! layout (on Clarabel, or a dense interior point for the condensed one).

mod blocks;
mod cholesky;
mod interior;
mod linearization;
mod problem;
mod qp;
mod rows;
mod sqp;
mod structured;

pub(crate) use blocks::{reduce_single, reduce_wide};
pub(crate) use cholesky::BLOCKED_FROM;
/// The structure of a split node's reduced Hessian (`qp::low_rank`).
pub(crate) mod qp_structure {
    pub(crate) use super::qp::low_rank::{is_wide, LowRank, SPARSE_ROW};
    pub(crate) use super::structured::{
        add_symmetric, nonzero_columns, subtract_on, update_entries, Entries,
    };
}
pub(crate) use interior::pivot::{Pivot, PivotRows};
pub use problem::{Block, Discretization, Dynamics, Horizon, LinearRow, Stream};
pub use qp::QpError;
pub(crate) use rows::SparseRows;
pub use sqp::{
    NlpMethod, QpLayout, QpSolver, Sqp, SqpResult, SqpSettings, Termination, MAX_SQP_ITERATIONS,
};

#[cfg(test)]
pub(crate) use linearization::{linearize, residual as residual_for_tests};

/// ẋ = u₀ − x, one state and `inputs` inputs (u₀ the only one in the
/// rate): the smallest model a solver's test needs.
#[cfg(test)]
pub(crate) struct FirstOrder {
    pub inputs: usize,
}

#[cfg(test)]
impl Dynamics for FirstOrder {
    fn state_count(&self) -> usize {
        1
    }
    fn input_count(&self) -> usize {
        self.inputs
    }
    fn rate(&self, _: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        dx[0] = u[0] - x[0];
    }
}
