//! A primal-dual interior-point method for the horizon NLP of a
//! multi-block model (a network's centralized problem, SPEC §6.2), with the
//! exact Lagrangian Hessian and an inertia correction, its Newton systems
//! solved by elimination along the tree of blocks ([`tree`]).
//!
//! Every iterate is on the dynamics: the states are rolled out from the
//! inputs, so the unknowns are the inputs u, and the states' sensitivities
//! S_b = ∂x_b/∂u_b (block by block) turn every quantity into the inputs'
//! space (the reduced Hessian W_b = T_bᵀ H_b T_b, the reduced gradient, the
//! rows of the linear equalities that touch states). The bounds of the
//! inputs and the linear inequalities (which must act on one block's inputs)
//! enter through a logarithmic barrier μ; the states' bounds are not
//! imposed (a network's temperatures stay far from 0 K). One iteration
//! solves
//!
//! ```text
//! [ W + Σ + δ_w I   Ẽᵀ    ] [Δu]     [ ĝ + Ẽᵀλ + ∇(barrier) ]
//! [ Ẽ            −δ_c I   ] [Δλ] = − [ c(u)                 ]
//! ```
//!
//! (Σ: the barrier's primal-dual curvature, Ẽ: the equalities' reduced
//! rows, c: their residuals), with δ_w raised until the system has the
//! inertia of a convex problem (IPOPT's inertia correction: the Hessian
//! positive definite on the constraints' null space — not on the whole
//! space, so negative curvature that the couplings or active bounds block
//! is kept and the method converges fast where an SQP on a convex QP
//! solver creeps). Steps keep the slacks inside (fraction to the boundary)
//! and are accepted by backtracking on the ℓ1 merit
//! φ_μ = cost − μ Σ ln(slacks) + ν ‖c‖₁. The barrier falls when the barrier
//! problem is solved to κ_ε μ; the method stops when the KKT conditions of
//! the problem itself hold to the tolerance.
//!
//! The objective is scaled internally so that its gradient at the start is
//! at most 100 (IPOPT's gradient-based scaling).

mod direction;
mod filter;
mod iterate;
mod memory;
pub(crate) mod pivot;
mod reduced;
mod solve;
mod structure;
#[cfg(test)]
mod tests;
pub(crate) mod tree;

pub(crate) use memory::Memory;
pub(crate) use solve::solve;

/// Why the interior-point method does not take a problem (the SQP does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unsupported {
    /// A linear inequality has a term on a state, or on two blocks.
    Inequality,
    /// The equalities do not join the blocks into a tree.
    NotATree,
    /// The model has a single block (the SQP's condensed QP serves it).
    SingleBlock,
}
