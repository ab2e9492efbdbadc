//! One building's DMPC subproblem (SPEC §3.3) and the agent that solves
//! it with nothing but its own data and its neighbours' messages.
//!
//! States x = [T_F, T_S1, T_S2, T_b, T_S3, T_R] (+ T_B for a leaf).
//! Inputs u = [ṁ_U, T_in, ṁ_F, ṁ_O, ṁ_R, ṁ_next, T_next] for a building
//! with one child (a line's), then (ṁ_O, ṁ_next, T_next) for every further
//! child of a split node (SPEC §6.4); a leaf has no child: its ṁ_O is the
//! bypass flow ṁ_B (which is also its ṁ_next) and T_next is its own state
//! T_B, so u = [ṁ_U, T_in, ṁ_F, ṁ_B, ṁ_R]. For the root T_in, ṁ_F are the
//! producer's set-points T_HP, ṁ_HP. The heat balances are
//! [`models::BuildingCoefficients::rates`] (and the bypass
//! [`models::thermal::Volume`]), with
//!
//! ```text
//! inlet = (ṁ_F, T_in), returns = (ṁ_next,j, T_next,j) per child j,
//! ṁ_F = ṁ_U + Σ_j ṁ_O,j, ṁ_R = ṁ_U + Σ_j ṁ_next,j
//! ```
//!
//! (a leaf's sums run over its bypass alone)
//!
//! (the mass balances are linear equalities of the horizon). Cost over the
//! horizon (states k = 1..K against T_set, T_amb at t_0 + k T_s; inputs
//! k = 0..K−1):
//!
//! ```text
//! Q_d (T_b − T_set)² + Σ_{p ∈ F, S1, S3, R} Q_loss,p G_p (T_p − T_amb)² + R_U ṁ_U² (+ R_B ṁ_B²)
//! ```
//!
//! plus, in ADMM, λᵀ r + δ/2 ‖r‖² of every coupling pair the building is
//! part of, with r = x_u − x_d and the neighbour's copy held.

mod agent;
mod coupling;
mod problem;

pub use agent::{Agent, AgentSolve};
pub(crate) use agent::{Inequality, Sensitivity, Solution};
pub use coupling::{Class, Coupling, Message, Penalties, Side};
pub(crate) use problem::{BuildingProblem, Known, LocalModel, M_U};
pub use problem::{ColdStart, Draw, DrawReturn, LocalData, Role};
#[cfg(test)]
pub(crate) use problem::{M_F, T_IN};

#[cfg(test)]
mod tests;
