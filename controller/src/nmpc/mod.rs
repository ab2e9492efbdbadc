//! Nonlinear MPC machinery (SPEC §3.1): the horizon NLP of a multi-affine
//! prediction model, solved by SQP with Clarabel QPs.

mod problem;
mod qp;
mod sqp;

pub use problem::{Discretization, Dynamics, Horizon, LinearRow};
pub use qp::QpError;
pub use sqp::{Sqp, SqpResult, SqpSettings, Termination};

#[cfg(test)]
pub(crate) use sqp::{linearize, residual as residual_for_tests};
