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

pub(crate) mod tree;

use nalgebra::{DMatrix, DVector};

use super::blocks::{BlockDynamics, Placement};
use super::linearization::{
    linearize_with, residual, roll_out, second_pattern, Curvature, Linearization,
};
use super::problem::{Dynamics, Horizon};
use super::sqp::{SqpResult, SqpSettings, Termination};
use tree::{BlockTree, ReducedRow};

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

/// Fraction-to-the-boundary factor's floor τ_min.
const TAU_MIN: f64 = 0.99;
/// Barrier reduction factor κ_μ and exponent θ_μ.
const KAPPA_MU: f64 = 0.2;
const THETA_MU: f64 = 1.5;
/// The barrier problem counts as solved at an error ≤ κ_ε μ.
const KAPPA_EPSILON: f64 = 10.0;
/// Initial barrier parameter (scaled units), cold and warm (multipliers
/// from the last solve).
const MU_INIT: f64 = 1e-1;
const MU_WARM: f64 = 1e-3;
/// Slack of a start at a bound: at least this fraction of max(1, |bound|).
const BOUND_PUSH: f64 = 1e-2;
/// The rows' regularization δ_c (scaled units).
const DELTA_C: f64 = 1e-9;
/// Filter line search constants (Wächter & Biegler 2006, IPOPT's values).
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const DELTA_SWITCH: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
const ETA_PHI: f64 = 1e-8;

/// The filter: (θ, φ) pairs a trial must not be dominated by, and the
/// bounds on θ.
#[derive(Debug, Clone)]
struct Filter {
    entries: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
}

impl Filter {
    fn new(theta0: f64) -> Self {
        Filter {
            entries: Vec::new(),
            theta_max: 1e4 * theta0.max(1.0),
            theta_min: 1e-4 * theta0.max(1.0),
        }
    }

    fn admits(&self, theta: f64, phi: f64) -> bool {
        self.entries.iter().all(|(t, p)| theta < *t || phi < *p)
    }

    fn add(&mut self, theta: f64, phi: f64) {
        self.entries.retain(|(t, p)| !(theta <= *t && phi <= *p));
        self.entries.push((theta, phi));
    }
}

/// Where every variable of z sits: its block and its index among that
/// block's states or inputs.
#[derive(Debug, Clone, Copy)]
enum Slot {
    State { block: usize, local: usize },
    Input { block: usize, local: usize },
}

/// A finite bound of an input: u ≥ value (lower) or u ≤ value.
#[derive(Debug, Clone, Copy)]
struct Bound {
    var: usize,
    block: usize,
    local: usize,
    value: f64,
    lower: bool,
}

impl Bound {
    /// The slack (positive inside) at z.
    fn slack(&self, z: &[f64]) -> f64 {
        if self.lower {
            z[self.var] - self.value
        } else {
            self.value - z[self.var]
        }
    }

    /// d slack / d input.
    fn sign(&self) -> f64 {
        if self.lower {
            1.0
        } else {
            -1.0
        }
    }
}

/// A linear inequality a·u ≤ h on one block's inputs.
#[derive(Debug, Clone)]
struct Inequality {
    block: usize,
    /// (local input, coefficient) and the global variables.
    terms: Vec<(usize, usize, f64)>,
    rhs: f64,
}

impl Inequality {
    /// h − a·u: the slack the row leaves at z.
    fn room(&self, z: &[f64]) -> f64 {
        self.rhs - self.terms.iter().map(|(g, _, a)| a * z[*g]).sum::<f64>()
    }

    /// a·Δu.
    fn along(&self, dz: &[f64]) -> f64 {
        self.terms.iter().map(|(g, _, a)| a * dz[*g]).sum()
    }
}

/// The problem's fixed structure.
#[derive(Debug)]
struct Structure {
    placements: Vec<Placement>,
    slots: Vec<Slot>,
    /// Per block, the pairs of its variables with a second derivative.
    patterns: Vec<Vec<(usize, usize)>>,
    /// Every variable's bounds, tightened by one-input inequalities.
    lower: Vec<f64>,
    upper: Vec<f64>,
    bounds: Vec<Bound>,
    inequalities: Vec<Inequality>,
    tree: BlockTree,
}

impl Structure {
    fn new(horizon: &Horizon, dynamics: &dyn Dynamics) -> Result<Self, Unsupported> {
        let blocks = dynamics.blocks();
        if blocks.len() < 2 {
            return Err(Unsupported::SingleBlock);
        }
        let n = horizon.variable_count();
        let placements: Vec<Placement> = blocks.iter().map(|b| Placement::of(horizon, b)).collect();
        let mut slots = vec![Slot::State { block: 0, local: 0 }; n];
        for (b, p) in placements.iter().enumerate() {
            for (l, &g) in p.states.iter().enumerate() {
                slots[g] = Slot::State { block: b, local: l };
            }
            for (l, &g) in p.inputs.iter().enumerate() {
                slots[g] = Slot::Input { block: b, local: l };
            }
        }
        // The inputs' bounds, tightened by the inequalities on one input
        // (a bound in disguise, such as a rate limit against the previous
        // move); the other inequalities stay rows.
        let mut lower = horizon.lower.clone();
        let mut upper = horizon.upper.clone();
        let mut inequalities = Vec::new();
        for row in &horizon.inequalities {
            let mut block = None;
            let mut terms = Vec::new();
            for &(g, a) in &row.terms {
                match slots[g] {
                    Slot::Input { block: b, local } if block.is_none_or(|x| x == b) => {
                        block = Some(b);
                        terms.push((g, local, a));
                    }
                    _ => return Err(Unsupported::Inequality),
                }
            }
            match (block, terms.as_slice()) {
                (Some(_), [(g, _, a)]) if *a != 0.0 => {
                    let v = row.rhs / a;
                    if *a > 0.0 {
                        upper[*g] = upper[*g].min(v);
                    } else {
                        lower[*g] = lower[*g].max(v);
                    }
                }
                (Some(block), _) => inequalities.push(Inequality {
                    block,
                    terms,
                    rhs: row.rhs,
                }),
                (None, _) => {}
            }
        }
        let mut bounds = Vec::new();
        for (g, slot) in slots.iter().enumerate() {
            if let Slot::Input { block, local } = *slot {
                for (value, lower) in [(lower[g], true), (upper[g], false)] {
                    if value.is_finite() {
                        bounds.push(Bound {
                            var: g,
                            block,
                            local,
                            value,
                            lower,
                        });
                    }
                }
            }
        }
        // The tree from the equalities' blocks (the values do not matter).
        let rows: Vec<ReducedRow> = horizon
            .equalities
            .iter()
            .map(|row| {
                let mut parts: Vec<(usize, DVector<f64>)> = Vec::new();
                for &(g, _) in &row.terms {
                    let b = match slots[g] {
                        Slot::State { block, .. } | Slot::Input { block, .. } => block,
                    };
                    if !parts.iter().any(|(x, _)| *x == b) {
                        parts.push((b, DVector::zeros(0)));
                    }
                }
                ReducedRow { parts }
            })
            .collect();
        let tree = BlockTree::new(blocks.len(), &rows).map_err(|_| Unsupported::NotATree)?;
        let patterns = blocks
            .iter()
            .enumerate()
            .map(|(b, block)| second_pattern(dynamics, b, block.state_count(), block.input_count()))
            .collect();
        Ok(Structure {
            patterns,
            placements,
            slots,
            lower,
            upper,
            bounds,
            inequalities,
            tree,
        })
    }
}

/// Everything the method needs at an iterate (states rolled out).
struct Point {
    z: Vec<f64>,
    /// The inequalities' slacks (variables: a·u + s = h at a solution).
    s: Vec<f64>,
    /// Scaled cost.
    cost: f64,
    /// Residuals a·z − b of the equalities.
    c: Vec<f64>,
    /// Residuals a·u + s − h of the inequalities.
    r: Vec<f64>,
}

fn evaluate(horizon: &Horizon, st: &Structure, scale: f64, z: Vec<f64>, s: Vec<f64>) -> Point {
    let c = horizon
        .equalities
        .iter()
        .map(|row| row.terms.iter().map(|(j, a)| a * z[*j]).sum::<f64>() - row.rhs)
        .collect();
    let r = st
        .inequalities
        .iter()
        .zip(&s)
        .map(|(q, s)| s - q.room(&z))
        .collect();
    Point {
        cost: scale * horizon.cost(&z),
        c,
        r,
        z,
        s,
    }
}

impl Point {
    /// ‖c‖₁ + ‖r‖₁.
    fn infeasibility(&self) -> f64 {
        self.c.iter().chain(&self.r).map(|v| v.abs()).sum()
    }
}

/// The linearization at an iterate, reduced to the inputs.
struct Model {
    /// Per block: S and the map (for the adjoint).
    maps: Vec<BlockDynamics>,
    s: Vec<DMatrix<f64>>,
    /// Scaled cost gradient over z.
    gradient: Vec<f64>,
    /// The equalities' reduced rows.
    rows: Vec<ReducedRow>,
    lin: Linearization,
}

fn model_at(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    st: &Structure,
    scale: f64,
    z: &[f64],
) -> Option<Model> {
    let lin = linearize_with(horizon, dynamics, z, Curvature::Raw, Some(&st.patterns));
    let nx = horizon.state_count();
    let mut maps = Vec::with_capacity(st.placements.len());
    let mut s = Vec::with_capacity(st.placements.len());
    for (b, block) in lin.blocks.iter().enumerate() {
        let map = BlockDynamics::new(&lin, b);
        let nxb = block.state_count();
        let res: Vec<f64> = (0..horizon.steps)
            .flat_map(|k| (0..nxb).map(move |i| k * nx + block.states.start + i))
            .map(|r| lin.residual[r])
            .collect();
        let (sb, _) = map.solve_states(&res)?;
        maps.push(map);
        s.push(sb);
    }
    let mut gradient = vec![0.0; z.len()];
    horizon.cost_gradient(z, &mut gradient);
    gradient.iter_mut().for_each(|g| *g *= scale);
    let rows = horizon
        .equalities
        .iter()
        .map(|row| {
            let mut parts: Vec<(usize, DVector<f64>)> = Vec::new();
            for &(g, a) in &row.terms {
                let (b, coef) = match st.slots[g] {
                    Slot::State { block, local } => (block, s[block].row(local).transpose() * a),
                    Slot::Input { block, local } => {
                        let mut v = DVector::zeros(st.placements[block].inputs.len());
                        v[local] = a;
                        (block, v)
                    }
                };
                match parts.iter_mut().find(|(x, _)| *x == b) {
                    Some((_, v)) => *v += coef,
                    None => parts.push((b, coef)),
                }
            }
            ReducedRow { parts }
        })
        .collect();
    Some(Model {
        maps,
        s,
        gradient,
        rows,
        lin,
    })
}

/// The dual state of the method.
#[derive(Debug, Clone)]
struct Duals {
    /// Equalities.
    lambda: Vec<f64>,
    /// Bounds.
    bound: Vec<f64>,
    /// Inequalities.
    ineq: Vec<f64>,
}

/// Per block: the reduced cost gradient ĝ_b = g_u + Sᵀ g_x.
fn reduced_gradient(st: &Structure, m: &Model) -> Vec<DVector<f64>> {
    st.placements
        .iter()
        .enumerate()
        .map(|(b, p)| {
            let gx =
                DVector::from_iterator(p.states.len(), p.states.iter().map(|&g| m.gradient[g]));
            let gu =
                DVector::from_iterator(p.inputs.len(), p.inputs.iter().map(|&g| m.gradient[g]));
            gu + m.s[b].tr_mul(&gx)
        })
        .collect()
}

/// Ẽᵀλ per block.
fn rows_transpose(st: &Structure, rows: &[ReducedRow], lambda: &[f64]) -> Vec<DVector<f64>> {
    let mut out: Vec<DVector<f64>> = st
        .placements
        .iter()
        .map(|p| DVector::zeros(p.inputs.len()))
        .collect();
    for (row, l) in rows.iter().zip(lambda) {
        for (b, coef) in &row.parts {
            out[*b] += coef * *l;
        }
    }
    out
}

/// The dynamics multipliers from the adjoint, J_xᵀ y = −(g_x + E_xᵀ λ),
/// block by block, in residual-row order.
fn dynamics_multipliers(horizon: &Horizon, st: &Structure, m: &Model, lambda: &[f64]) -> Vec<f64> {
    let nx = horizon.state_count();
    let mut ex_lambda = m.gradient.clone();
    for (row, l) in horizon.equalities.iter().zip(lambda) {
        for &(g, a) in &row.terms {
            ex_lambda[g] += a * l;
        }
    }
    let mut y = vec![0.0; horizon.steps * nx];
    for (b, (p, block)) in st.placements.iter().zip(&m.lin.blocks).enumerate() {
        let rhs: Vec<f64> = p.states.iter().map(|&g| -ex_lambda[g]).collect();
        let yb = m.maps[b].adjoint(&rhs);
        let nxb = block.state_count();
        for k in 0..horizon.steps {
            for i in 0..nxb {
                y[k * nx + block.states.start + i] = yb[k * nxb + i];
            }
        }
    }
    y
}

/// W_b = T_bᵀ H_b T_b per block (H: scaled cost Hessian and the weighted
/// curvature), with T_b = [S_b; I] and H sparse (a diagonal and the
/// curvature's pairs): W = H_uu + Σ_states d_i s_i s_iᵀ + the pairs' terms,
/// s_i the state's row of S.
fn reduced_hessians(horizon: &Horizon, st: &Structure, m: &Model, scale: f64) -> Vec<DMatrix<f64>> {
    st.placements
        .iter()
        .enumerate()
        .map(|(b, p)| {
            let nul = p.inputs.len();
            let sb = &m.s[b];
            let mut w = DMatrix::<f64>::zeros(nul, nul);
            for (l, &g) in p.inputs.iter().enumerate() {
                w[(l, l)] = 2.0 * scale * horizon.weights[g];
            }
            // Σ d_i s_i s_iᵀ = (√D S)ᵀ (√D S).
            let mut sd = sb.clone();
            for (l, &g) in p.states.iter().enumerate() {
                let mut row = sd.row_mut(l);
                row *= (2.0 * scale * horizon.weights[g]).sqrt();
            }
            w += sd.transpose() * &sd;
            // The curvature's pairs: inputs with inputs directly; states with
            // inputs through Sᵀ H_xu (+ its transpose); states with states
            // through Sᵀ H_xx S.
            let nxl = p.states.len();
            let mut h_xu = DMatrix::<f64>::zeros(nxl, nul);
            let mut h_xx: Option<DMatrix<f64>> = None;
            for part in m.lin.parts.iter().map(|interval| &interval[b]) {
                for ((ga, gb), h) in &part.curvature {
                    if *h == 0.0 {
                        continue;
                    }
                    match (st.slots[*ga], st.slots[*gb]) {
                        (Slot::Input { local: i, .. }, Slot::Input { local: j, .. }) => {
                            w[(i, j)] += h;
                            if i != j {
                                w[(j, i)] += h;
                            }
                        }
                        (Slot::State { local: i, .. }, Slot::Input { local: j, .. })
                        | (Slot::Input { local: j, .. }, Slot::State { local: i, .. }) => {
                            h_xu[(i, j)] += h;
                        }
                        (Slot::State { local: i, .. }, Slot::State { local: j, .. }) => {
                            let hx = h_xx.get_or_insert_with(|| DMatrix::zeros(nxl, nxl));
                            hx[(i, j)] += h;
                            if i != j {
                                hx[(j, i)] += h;
                            }
                        }
                    }
                }
            }
            let cross = sb.transpose() * &h_xu;
            w += &cross + cross.transpose();
            if let Some(hx) = h_xx {
                w += sb.tr_mul(&(hx * sb));
            }
            (&w + w.transpose()) * 0.5
        })
        .collect()
}

fn inf_norm<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The largest α ≤ 1 keeping every slack ≥ (1 − τ) of its value along
/// d(slack)/dα = `rate`.
fn fraction_to_boundary(slacks: &[f64], rates: &[f64], tau: f64) -> f64 {
    slacks
        .iter()
        .zip(rates)
        .filter(|(_, r)| **r < 0.0)
        .map(|(s, r)| -tau * s / r)
        .fold(1.0, f64::min)
}

/// A row's identity across solves: its variables and coefficients.
type Signature = Vec<(usize, u64)>;

/// The multipliers of the last solve, by what they belong to, in the
/// problem's original (unscaled) units, to start the next solve of the same
/// structure one step later (SPEC §3: the horizon recedes). A row or bound
/// of the new problem takes the multiplier of the old one at the next step
/// (the last step's its own), the way the plan is shifted.
#[derive(Debug, Default)]
pub(crate) struct Memory {
    shape: Option<(usize, usize, usize)>,
    bounds: std::collections::HashMap<(usize, bool), f64>,
    equalities: std::collections::HashMap<Signature, f64>,
    inequalities: std::collections::HashMap<Signature, f64>,
}

fn signature(terms: impl Iterator<Item = (usize, f64)>) -> Signature {
    let mut s: Signature = terms.map(|(g, a)| (g, a.to_bits())).collect();
    s.sort_unstable();
    s
}

/// The variable one step later (the last step stays).
fn later(horizon: &Horizon, g: usize) -> usize {
    let (k, nx) = (horizon.steps, horizon.state_count());
    let states = k * nx;
    if g < states {
        let (step, i) = (g / nx, g % nx);
        (step + 1).min(k - 1) * nx + i
    } else {
        let nu = (horizon.variable_count() - states) / k;
        let (step, j) = ((g - states) / nu, (g - states) % nu);
        states + (step + 1).min(k - 1) * nu + j
    }
}

impl Memory {
    fn shape_of(horizon: &Horizon) -> (usize, usize, usize) {
        (
            horizon.steps,
            horizon.state_count(),
            horizon.variable_count(),
        )
    }

    fn keep(&mut self, horizon: &Horizon, st: &Structure, duals: &Duals, scale: f64) {
        self.shape = Some(Memory::shape_of(horizon));
        self.bounds = st
            .bounds
            .iter()
            .zip(&duals.bound)
            .map(|(b, z)| ((b.var, b.lower), z / scale))
            .collect();
        self.equalities = horizon
            .equalities
            .iter()
            .zip(&duals.lambda)
            .map(|(row, l)| (signature(row.terms.iter().copied()), l / scale))
            .collect();
        self.inequalities = st
            .inequalities
            .iter()
            .zip(&duals.ineq)
            .map(|(q, z)| {
                (
                    signature(q.terms.iter().map(|(g, _, a)| (*g, *a))),
                    z / scale,
                )
            })
            .collect();
    }

    /// The warm multipliers for the new problem (scaled), if the last solve
    /// had its shape.
    fn recall(&self, horizon: &Horizon, st: &Structure, scale: f64) -> Option<Duals> {
        if self.shape != Some(Memory::shape_of(horizon)) {
            return None;
        }
        let shifted = |terms: &mut dyn Iterator<Item = (usize, f64)>| {
            signature(terms.map(|(g, a)| (later(horizon, g), a)))
        };
        Some(Duals {
            lambda: horizon
                .equalities
                .iter()
                .map(|row| {
                    let sig = shifted(&mut row.terms.iter().copied());
                    self.equalities.get(&sig).map_or(0.0, |l| l * scale)
                })
                .collect(),
            bound: st
                .bounds
                .iter()
                .map(|b| {
                    self.bounds
                        .get(&(later(horizon, b.var), b.lower))
                        .map_or(0.0, |z| z * scale)
                })
                .collect(),
            ineq: st
                .inequalities
                .iter()
                .map(|q| {
                    let sig = shifted(&mut q.terms.iter().map(|(g, _, a)| (*g, *a)));
                    self.inequalities.get(&sig).map_or(0.0, |z| z * scale)
                })
                .collect(),
        })
    }
}

/// A Newton direction: the inputs' step, the multipliers', the slacks'
/// rates and the duals' steps, and the largest steps inside.
#[derive(Debug, Clone)]
struct Direction {
    dz: Vec<f64>,
    du: Vec<DVector<f64>>,
    dl: Vec<f64>,
    rate_q: Vec<f64>,
    dzb: Vec<f64>,
    dzq: Vec<f64>,
    alpha_max: f64,
    alpha_z: f64,
}

/// What a direction is computed from.
struct StepContext<'a> {
    st: &'a Structure,
    point: &'a Point,
    duals: &'a Duals,
    slacks_b: &'a [f64],
    slacks_q: &'a [f64],
    mu: f64,
    tau: f64,
    n: usize,
}

impl StepContext<'_> {
    /// The direction of a solved system (Δu per block, Δλ), the
    /// inequalities' residuals `r` it corrects (Δs = −r − a·Δu).
    fn direction(&self, (du, dl): (Vec<DVector<f64>>, Vec<f64>), r: &[f64]) -> Direction {
        let st = self.st;
        let mut dz = vec![0.0; self.n];
        for (b, p) in st.placements.iter().enumerate() {
            for (l, &g) in p.inputs.iter().enumerate() {
                dz[g] = du[b][l];
            }
        }
        let rate_b: Vec<f64> = st.bounds.iter().map(|b| b.sign() * dz[b.var]).collect();
        let rate_q: Vec<f64> = st
            .inequalities
            .iter()
            .zip(r)
            .map(|(q, r)| -r - q.along(&dz))
            .collect();
        let (mu, d) = (self.mu, self.duals);
        let dzb: Vec<f64> = (0..st.bounds.len())
            .map(|i| mu / self.slacks_b[i] - d.bound[i] - d.bound[i] / self.slacks_b[i] * rate_b[i])
            .collect();
        let dzq: Vec<f64> = (0..st.inequalities.len())
            .map(|i| mu / self.slacks_q[i] - d.ineq[i] - d.ineq[i] / self.slacks_q[i] * rate_q[i])
            .collect();
        let alpha_max = fraction_to_boundary(self.slacks_b, &rate_b, self.tau)
            .min(fraction_to_boundary(self.slacks_q, &rate_q, self.tau));
        let alpha_z = fraction_to_boundary(&d.bound, &dzb, self.tau)
            .min(fraction_to_boundary(&d.ineq, &dzq, self.tau));
        Direction {
            dz,
            du,
            dl,
            rate_q,
            dzb,
            dzq,
            alpha_max,
            alpha_z,
        }
    }

    /// The merit's directional derivative along `dir`.
    fn slope(&self, dir: &Direction, g_red: &[DVector<f64>], nu: f64) -> f64 {
        let mut slope = -nu * self.point.infeasibility();
        for (b, gb) in g_red.iter().enumerate() {
            slope += gb.dot(&dir.du[b]);
        }
        for (i, bd) in self.st.bounds.iter().enumerate() {
            slope -= self.mu / self.slacks_b[i] * bd.sign() * dir.dz[bd.var];
        }
        for (i, r) in dir.rate_q.iter().enumerate() {
            slope -= self.mu / self.slacks_q[i] * r;
        }
        slope
    }
}

/// Solves the horizon NLP of a multi-block model from `z0`; Err if the
/// problem does not fit the method.
pub(crate) fn solve(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    z0: &[f64],
    settings: &SqpSettings,
    memory: &mut Memory,
) -> Result<SqpResult, Unsupported> {
    let st = Structure::new(horizon, dynamics)?;
    let blocks = dynamics.blocks();
    let n = horizon.variable_count();
    // Start inside the bounds (pushed off them) and on the dynamics.
    let mut z: Vec<f64> = (0..n).map(|i| z0.get(i).copied().unwrap_or(0.0)).collect();
    for (g, v) in z.iter_mut().enumerate() {
        if let Slot::Input { .. } = st.slots[g] {
            // IPOPT's push: κ max(1, |bound|), at most κ of the width.
            let (lo, hi) = (st.lower[g], st.upper[g]);
            let width = BOUND_PUSH * (hi - lo);
            if lo.is_finite() {
                *v = v.max(lo + (BOUND_PUSH * lo.abs().max(1.0)).min(width));
            }
            if hi.is_finite() {
                *v = v.min(hi - (BOUND_PUSH * hi.abs().max(1.0)).min(width));
            }
        }
    }
    roll_out(horizon, dynamics, &blocks, &mut z);
    // The inequalities' slacks start at what the rows leave, at least a
    // push off zero.
    let s0: Vec<f64> = st
        .inequalities
        .iter()
        .map(|q| q.room(&z).max(BOUND_PUSH * q.rhs.abs().max(1.0)))
        .collect();
    let mut grad0 = vec![0.0; n];
    horizon.cost_gradient(&z, &mut grad0);
    let scale = (100.0 / inf_norm(&grad0).max(1e-300)).min(1.0);
    let mut point = evaluate(horizon, &st, scale, z, s0);
    let warm = memory.recall(horizon, &st, scale);
    let mut mu = match &warm {
        Some(_) => MU_WARM,
        None => MU_INIT,
    };
    let mut duals = match warm {
        Some(d) => d,
        None => Duals {
            lambda: vec![0.0; horizon.equalities.len()],
            bound: st.bounds.iter().map(|b| mu / b.slack(&point.z)).collect(),
            ineq: point.s.iter().map(|s| mu / s).collect(),
        },
    };
    // Warm duals no smaller than the barrier asks at the start's slacks.
    for (z, b) in duals.bound.iter_mut().zip(&st.bounds) {
        *z = z.max(mu / b.slack(&point.z));
    }
    for (z, s) in duals.ineq.iter_mut().zip(&point.s) {
        *z = z.max(mu / s);
    }
    let mut delta_w_last = 0.0f64;
    let mut delta_w_last_used = false;
    // A proximal term that shortens steps the merit keeps cutting (a
    // Levenberg–Marquardt trust region on flat, strongly nonlinear
    // directions), relative to the Hessian's diagonal.
    let mut prox = 0.0f64;
    let mut filter = Filter::new(point.infeasibility());
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    let mut factorizations = 0u32;
    let mut step_norm = f64::INFINITY;
    let mut y = vec![0.0; horizon.steps * horizon.state_count()];
    let tol = settings.tolerance;
    while iterations < settings.interior_max_iterations {
        iterations += 1;
        let Some(mut m) = model_at(horizon, dynamics, &st, scale, &point.z) else {
            termination = Termination::QpFailed(super::QpError::SingularDynamics);
            break;
        };
        y = dynamics_multipliers(horizon, &st, &m, &duals.lambda);
        m.lin.weight(&y, horizon.state_count());
        let w = reduced_hessians(horizon, &st, &m, scale);
        let g_red = reduced_gradient(&st, &m);
        let et_lambda = rows_transpose(&st, &m.rows, &duals.lambda);
        // Residuals of the KKT conditions (μ = 0 and μ), per block.
        let mut dual = Vec::with_capacity(blocks.len());
        for b in 0..blocks.len() {
            dual.push(&g_red[b] + &et_lambda[b]);
        }
        for (bd, zb) in st.bounds.iter().zip(&duals.bound) {
            dual[bd.block][bd.local] -= bd.sign() * zb;
        }
        for (q, zq) in st.inequalities.iter().zip(&duals.ineq) {
            for (_, l, a) in &q.terms {
                dual[q.block][*l] += a * zq;
            }
        }
        let slacks_b: Vec<f64> = st.bounds.iter().map(|b| b.slack(&point.z)).collect();
        let slacks_q: Vec<f64> = point.s.clone();
        let compl = |mu: f64| {
            slacks_b
                .iter()
                .zip(&duals.bound)
                .chain(slacks_q.iter().zip(&duals.ineq))
                .fold(0.0f64, |acc, (s, z)| acc.max((s * z - mu).abs()))
        };
        let multipliers = duals.lambda.len() + duals.bound.len() + duals.ineq.len();
        let s_d = ((inf_norm(&duals.lambda) + inf_norm(&duals.bound) + inf_norm(&duals.ineq))
            .max(0.0)
            / 3.0)
            .max(100.0)
            / 100.0;
        let dual_inf = dual.iter().map(|d| inf_norm(d.iter())).fold(0.0, f64::max);
        let primal_inf = inf_norm(&point.c).max(inf_norm(&point.r));
        let error = |mu: f64| (dual_inf / s_d).max(primal_inf).max(compl(mu) / s_d);
        let _ = multipliers;
        if error(0.0) <= tol {
            termination = Termination::Converged;
            break;
        }
        while error(mu) <= KAPPA_EPSILON * mu && mu > tol / 10.0 {
            mu = (tol / 10.0).max((KAPPA_MU * mu).min(mu.powf(THETA_MU)));
            // A new barrier problem: a new filter.
            filter.entries.clear();
        }
        // The Newton system: A_b = W_b + Σ_b + δ_w I; right-hand sides.
        let mut a0 = w;
        let mut rhs_u: Vec<DVector<f64>> = (0..blocks.len())
            .map(|b| -(&g_red[b] + &et_lambda[b]))
            .collect();
        for ((bd, zb), s) in st.bounds.iter().zip(&duals.bound).zip(&slacks_b) {
            a0[bd.block][(bd.local, bd.local)] += zb / s;
            // −∇(−μ ln s) = μ/s · ∂s/∂u.
            rhs_u[bd.block][bd.local] += mu / s * bd.sign();
        }
        for (((q, zq), s), r) in st
            .inequalities
            .iter()
            .zip(&duals.ineq)
            .zip(&slacks_q)
            .zip(&point.r)
        {
            // The slack and the row's multiplier eliminated: a (μ/s + (z/s) r).
            let push = mu / s + zq / s * r;
            for (_, la, aa) in &q.terms {
                rhs_u[q.block][*la] -= push * aa;
                for (_, lb, ab) in &q.terms {
                    a0[q.block][(*la, *lb)] += zq / s * aa * ab;
                }
            }
        }
        let rhs_l: Vec<f64> = point.c.iter().map(|c| -c).collect();
        // After a perturbed iteration, start from a third of the last
        // perturbation (IPOPT's κ⁻) instead of trying none first.
        let row_delta = vec![DELTA_C; m.rows.len()];
        let mut delta_w = if delta_w_last_used {
            (delta_w_last / 3.0).max(1e-20)
        } else {
            0.0
        };
        let factor = loop {
            let a: Vec<DMatrix<f64>> = a0
                .iter()
                .map(|ab| {
                    let k = ab.nrows();
                    let mut m = ab + DMatrix::identity(k, k) * delta_w;
                    for i in 0..k {
                        m[(i, i)] += prox * ab[(i, i)].abs().max(1e-8);
                    }
                    m
                })
                .collect();
            factorizations += 1;
            match tree::factor(&st.tree, a, &m.rows, &row_delta) {
                Ok(f) => break Some(f),
                Err(_) => {
                    delta_w = if delta_w == 0.0 {
                        if delta_w_last == 0.0 {
                            1e-4
                        } else {
                            (delta_w_last / 3.0).max(1e-20)
                        }
                    } else if delta_w_last == 0.0 {
                        delta_w * 100.0
                    } else {
                        delta_w * 8.0
                    };
                    if delta_w > 1e40 {
                        break None;
                    }
                }
            }
        };
        let Some(factor) = factor else {
            termination = Termination::QpFailed(super::QpError::Numerical);
            break;
        };
        if delta_w > 0.0 {
            delta_w_last = delta_w;
        }
        delta_w_last_used = delta_w > 0.0;
        let tau = TAU_MIN.max(1.0 - mu);
        let ctx = StepContext {
            st: &st,
            point: &point,
            duals: &duals,
            slacks_b: &slacks_b,
            slacks_q: &slacks_q,
            mu,
            tau,
            n,
        };
        let dir = ctx.direction(factor.solve(&st.tree, &rhs_u, &rhs_l), &point.r);
        // The filter line search of Wächter & Biegler (2006) on the barrier
        // objective φ and the infeasibility θ.
        let barrier = |p: &Point| {
            let lb: f64 = st.bounds.iter().map(|b| b.slack(&p.z).ln()).sum();
            let lq: f64 = p.s.iter().map(|s| s.ln()).sum();
            p.cost - mu * (lb + lq)
        };
        let phi0 = barrier(&point);
        let theta0 = point.infeasibility();
        // ∇φᵀd: the slope of the barrier objective alone.
        let grad_phi_d = ctx.slope(&dir, &g_red, 0.0);
        let trial = |d: &Direction, alpha: f64| {
            let mut z: Vec<f64> = point
                .z
                .iter()
                .zip(&d.dz)
                .map(|(v, dv)| v + alpha * dv)
                .collect();
            roll_out(horizon, dynamics, &blocks, &mut z);
            let s: Vec<f64> = point
                .s
                .iter()
                .zip(&d.rate_q)
                .map(|(s, dv)| s + alpha * dv)
                .collect();
            let p = evaluate(horizon, &st, scale, z, s);
            let inside =
                st.bounds.iter().all(|b| b.slack(&p.z) > 0.0) && p.s.iter().all(|s| *s > 0.0);
            (p, inside)
        };
        // (acceptable, f-type step) for a trial at step length α.
        let judge = |p: &Point, inside: bool, alpha: f64| -> (bool, bool) {
            if !inside {
                return (false, false);
            }
            let (theta, phi) = (p.infeasibility(), barrier(p));
            if !phi.is_finite() || theta > filter.theta_max || !filter.admits(theta, phi) {
                return (false, false);
            }
            let m = alpha * grad_phi_d;
            let switching = m < 0.0
                && (-m).powf(S_PHI) * alpha.powf(1.0 - S_PHI) > DELTA_SWITCH * theta0.powf(S_THETA);
            let forgiven = 1e-12 * phi0.abs().max(1.0);
            if theta0 <= filter.theta_min && switching {
                // f-type: Armijo on φ.
                (phi <= phi0 + ETA_PHI * m + forgiven, true)
            } else {
                (
                    theta <= (1.0 - GAMMA_THETA) * theta0
                        || phi <= phi0 - GAMMA_PHI * theta0 + forgiven,
                    false,
                )
            }
        };
        let mut chosen: Option<(Point, f64, Direction, bool)> = None;
        // The full step first; if it raises the infeasibility, second-order
        // corrections (the rows' residuals at the trial point folded into
        // the right-hand side, the same factorization), then backtracking.
        let (first, inside) = trial(&dir, dir.alpha_max);
        let (ok, f_type) = judge(&first, inside, dir.alpha_max);
        if ok {
            chosen = Some((first, dir.alpha_max, dir.clone(), f_type));
        } else if inside && first.infeasibility() >= theta0 {
            let mut c_soc: Vec<f64> = point
                .c
                .iter()
                .zip(&first.c)
                .map(|(c, t)| dir.alpha_max * c + t)
                .collect();
            let mut r_soc: Vec<f64> = point
                .r
                .iter()
                .zip(&first.r)
                .map(|(r, t)| dir.alpha_max * r + t)
                .collect();
            let mut theta_old = theta0;
            for _ in 0..4 {
                let rhs_soc: Vec<f64> = c_soc.iter().map(|c| -c).collect();
                let d = ctx.direction(factor.solve(&st.tree, &rhs_u, &rhs_soc), &r_soc);
                let (p, inside) = trial(&d, d.alpha_max);
                let (ok, f_type) = judge(&p, inside, dir.alpha_max);
                if ok {
                    chosen = Some((p, d.alpha_max, d, f_type));
                    break;
                }
                let theta = p.infeasibility();
                if !inside || theta > 0.99 * theta_old {
                    break;
                }
                theta_old = theta;
                c_soc = c_soc
                    .iter()
                    .zip(&p.c)
                    .map(|(c, t)| d.alpha_max * c + t)
                    .collect();
                r_soc = r_soc
                    .iter()
                    .zip(&p.r)
                    .map(|(r, t)| d.alpha_max * r + t)
                    .collect();
            }
        }
        if chosen.is_none() {
            let mut alpha = 0.5 * dir.alpha_max;
            while alpha > 1e-10 {
                let (p, inside) = trial(&dir, alpha);
                let (ok, f_type) = judge(&p, inside, alpha);
                if ok {
                    chosen = Some((p, alpha, dir.clone(), f_type));
                    break;
                }
                alpha *= 0.5;
            }
        }
        let Some((next, alpha, dir, f_type)) = chosen else {
            termination = Termination::LineSearchFailed;
            break;
        };
        if !f_type {
            filter.add((1.0 - GAMMA_THETA) * theta0, phi0 - GAMMA_PHI * theta0);
        }
        let alpha_z = dir.alpha_z;
        if alpha < 0.1 * dir.alpha_max {
            prox = (prox * 4.0).max(1e-3);
        } else if alpha >= 0.5 * dir.alpha_max {
            prox = if prox < 1e-6 { 0.0 } else { prox / 4.0 };
        }
        let (dz, dl, dzb, dzq) = (dir.dz, dir.dl, dir.dzb, dir.dzq);
        step_norm = alpha * inf_norm(&dz);
        point = next;
        for (l, d) in duals.lambda.iter_mut().zip(&dl) {
            *l += alpha * d;
        }
        // Duals: the step, then kept within a factor κ_Σ = 1e10 of μ/slack.
        for (i, bd) in st.bounds.iter().enumerate() {
            let s = bd.slack(&point.z);
            let zi = duals.bound[i] + alpha_z * dzb[i];
            duals.bound[i] = zi.clamp(mu / (1e10 * s), 1e10 * mu / s);
        }
        for ((zq, s), d) in duals.ineq.iter_mut().zip(&point.s).zip(&dzq) {
            let zi = *zq + alpha_z * d;
            *zq = zi.clamp(mu / (1e10 * s), 1e10 * mu / s);
        }
    }
    let violation = inf_norm(&residual(horizon, dynamics, &point.z));
    if termination.is_usable() {
        memory.keep(horizon, &st, &duals, scale);
    } else {
        *memory = Memory::default();
    }
    Ok(SqpResult {
        cost: horizon.cost(&point.z),
        z: point.z,
        termination,
        iterations,
        qp_iterations: factorizations,
        stationarity: step_norm,
        violation,
        multipliers: y.iter().map(|v| v / scale).collect(),
        equality_multipliers: duals.lambda.iter().map(|v| v / scale).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorded CMPC instance of paper-3 (its model, horizon and start).
    fn paper_instance() -> crate::CmpcInstance {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/cmpc/cmpc-10h-step-00008.json"
        );
        let text = std::fs::read_to_string(path).expect("fixture");
        serde_json::from_str(&text).expect("valid instance")
    }

    /// The reduced Lagrangian's gradient and Hessian against finite
    /// differences of the rolled-out Lagrangian scale·cost + λᵀc along
    /// directions of the inputs.
    #[test]
    fn the_reduced_derivatives_match_finite_differences() {
        let inst = paper_instance();
        let (model, horizon, start) = inst.nlp();
        let st = Structure::new(&horizon, &model).expect("fits the method");
        let blocks = model.blocks();
        let mut z = start;
        roll_out(&horizon, &model, &blocks, &mut z);
        let scale = 1e-3;
        let lambda: Vec<f64> = (0..horizon.equalities.len())
            .map(|r| ((r * 37 % 11) as f64 - 5.0) * 0.7)
            .collect();
        let mut m = model_at(&horizon, &model, &st, scale, &z).expect("regular dynamics");
        let y = dynamics_multipliers(&horizon, &st, &m, &lambda);
        m.lin.weight(&y, horizon.state_count());
        let w = reduced_hessians(&horizon, &st, &m, scale);
        let g = reduced_gradient(&st, &m);
        let et = rows_transpose(&st, &m.rows, &lambda);
        let lagrangian = |d: &[f64], eps: f64| {
            let mut v: Vec<f64> = z.iter().zip(d).map(|(a, b)| a + eps * b).collect();
            roll_out(&horizon, &model, &blocks, &mut v);
            let p = evaluate(&horizon, &st, scale, v, Vec::new());
            p.cost + p.c.iter().zip(&lambda).map(|(c, l)| c * l).sum::<f64>()
        };
        for seed in 0..4usize {
            let mut d = vec![0.0; z.len()];
            let mut du: Vec<DVector<f64>> = Vec::new();
            for p in &st.placements {
                let v = DVector::from_fn(p.inputs.len(), |i, _| {
                    (((i + 3) * (seed + 5) * 7919) % 23) as f64 / 23.0 - 0.5
                });
                for (l, &gi) in p.inputs.iter().enumerate() {
                    d[gi] = v[l];
                }
                du.push(v);
            }
            let model_g: f64 = (0..du.len()).map(|b| (&g[b] + &et[b]).dot(&du[b])).sum();
            let model_h: f64 = (0..du.len()).map(|b| du[b].dot(&(&w[b] * &du[b]))).sum();
            let eps = 1e-3;
            let (lp, lm, l0) = (
                lagrangian(&d, eps),
                lagrangian(&d, -eps),
                lagrangian(&d, 0.0),
            );
            let fd_g = (lp - lm) / (2.0 * eps);
            let fd_h = (lp + lm - 2.0 * l0) / (eps * eps);
            assert!(
                (fd_g - model_g).abs() <= 1e-5 * (1.0 + model_g.abs()),
                "gradient {fd_g} vs {model_g}"
            );
            assert!(
                (fd_h - model_h).abs() <= 1e-3 * (1.0 + model_h.abs()),
                "curvature {fd_h} vs {model_h}"
            );
        }
    }

    #[test]
    fn a_single_block_model_is_left_to_the_sqp() {
        struct One;
        impl Dynamics for One {
            fn state_count(&self) -> usize {
                1
            }
            fn input_count(&self) -> usize {
                1
            }
            fn rate(&self, _: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
                dx[0] = u[0] - x[0];
            }
        }
        let h = Horizon::new(2, 1.0, 1, 1, vec![0.0]);
        assert_eq!(
            Structure::new(&h, &One).map(|_| ()).expect_err("one block"),
            Unsupported::SingleBlock
        );
    }
}
