//! The horizon NLP of a prediction model (SPEC §3.1): variables, the
//! discretized dynamics as equality constraints, a separable quadratic
//! cost, bounds and linear constraints.
//!
//! Variables z = [x_1, …, x_K, u_0, …, u_{K−1}] (states first, by step).
//! Dynamics residual of interval k (x_0 is the measurement):
//!
//! ```text
//! implicit Euler:  r_k = x_{k+1} − x_k − T_s f_k(x_{k+1}, u_k)
//! trapezoidal:     r_k = x_{k+1} − x_k − T_s/2 (f_k(x_k, u_k) + f_k(x_{k+1}, u_k))
//! ```
//!
//! Cost: Σ_i w_i (z_i − ref_i)² + Σ_i c_i z_i.

use serde::{Deserialize, Serialize};

use crate::error::{all_finite, at_least, positive, ControllerError};

/// Continuous-time dynamics dx/dt = f_k(x, u) of a prediction model over
/// interval k, with the interval's known disturbances built in.
///
/// The model must be *multi-affine*: every variable enters affinely when the
/// others are held (the heat balances' ṁ·T products are). Then the exact
/// Jacobian column of a variable is the difference f(v + e_j) − f(v) and no
/// derivative is ever written by hand.
///
/// A model may consist of decoupled [`Block`]s (a network's buildings, each
/// with its own states and its own copies of the coupled quantities as
/// inputs): the rates of a block's states depend on that block's states and
/// inputs only. Derivatives are then taken block by block, at a cost that
/// grows linearly with the number of blocks, and the sparse QP layout keeps
/// the blocks apart.
pub trait Dynamics {
    /// Number of states.
    fn state_count(&self) -> usize;
    /// Number of inputs.
    fn input_count(&self) -> usize;
    /// f_k(x, u) into `dx`.
    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]);
    /// The decoupled blocks, in state order, covering every state and every
    /// input exactly once. By default the whole model is one block.
    fn blocks(&self) -> Vec<Block> {
        vec![Block {
            states: 0..self.state_count(),
            inputs: 0..self.input_count(),
        }]
    }
    /// f_k of block `block` alone: `x`, `u` and `dx` are that block's
    /// slices. By default (one block) the whole model's [`Dynamics::rate`].
    fn block_rate(&self, k: usize, block: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        debug_assert_eq!(block, 0);
        self.rate(k, x, u, dx);
    }
    /// The [`Stream`]s of block `block`'s rate. By default none: every
    /// derivative is then a difference of the whole block's rate.
    fn block_streams(&self, block: usize) -> Vec<Stream> {
        let _ = block;
        Vec::new()
    }
}

/// A term c · v_a · v_b of one row of a block's rate in which v_a and v_b
/// enter nothing else of the block's rates: a stream of flow v_a at
/// temperature v_b mixed into a volume. A model that declares its streams
/// has their derivatives taken as the terms they are (∂/∂v_a = c v_b,
/// ∂²/∂v_a∂v_b = c), so a block of many streams (a split node's children's
/// returns) costs in proportion to them, not to their square.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stream {
    /// The row of the block's rate (a block-local state index).
    pub row: usize,
    /// The flow's block-local variable index (states, then inputs).
    pub flow: usize,
    /// The temperature's block-local variable index.
    pub temp: usize,
    /// c.
    pub coefficient: f64,
}

/// A decoupled part of a model: the rates of `states` depend only on
/// `states` and `inputs` (index ranges into a step's x and u).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// The block's states.
    pub states: std::ops::Range<usize>,
    /// The block's inputs.
    pub inputs: std::ops::Range<usize>,
}

impl Block {
    /// Number of states.
    pub fn state_count(&self) -> usize {
        self.states.len()
    }

    /// Number of inputs.
    pub fn input_count(&self) -> usize {
        self.inputs.len()
    }
}

/// How the dynamics are discretized over an interval with inputs held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretization {
    /// x_{k+1} = x_k + T_s f(x_{k+1}, u_k): L-stable (the default).
    #[default]
    ImplicitEuler,
    /// The paper's rule; rings on the stiff pipe segments (SPEC §3.1).
    Trapezoidal,
}

/// One sparse row of a linear constraint a·z (≤ or =) rhs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearRow {
    /// (variable index, coefficient) pairs.
    pub terms: Vec<(usize, f64)>,
    /// Right-hand side.
    pub rhs: f64,
}

/// The horizon NLP, everything but the dynamics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Horizon {
    /// Number of steps K.
    pub steps: usize,
    /// Sampling time T_s \[s\].
    pub sample_time_s: f64,
    /// Discretization rule.
    pub discretization: Discretization,
    /// Measured initial state x_0.
    pub initial_state: Vec<f64>,
    /// Quadratic weight of every variable (≥ 0).
    pub weights: Vec<f64>,
    /// Reference of every variable.
    pub references: Vec<f64>,
    /// Linear cost coefficient of every variable.
    pub linear: Vec<f64>,
    /// Lower bound of every variable (may be −∞).
    pub lower: Vec<f64>,
    /// Upper bound of every variable (may be +∞).
    pub upper: Vec<f64>,
    /// Linear equalities a·z = rhs.
    pub equalities: Vec<LinearRow>,
    /// Linear inequalities a·z ≤ rhs.
    pub inequalities: Vec<LinearRow>,
}

impl Horizon {
    /// A horizon of `steps` steps for `nx` states and `nu` inputs with zero
    /// cost, no bounds and no linear constraints.
    pub fn new(steps: usize, sample_time_s: f64, nx: usize, nu: usize, x0: Vec<f64>) -> Self {
        let n = steps * (nx + nu);
        Horizon {
            steps,
            sample_time_s,
            discretization: Discretization::default(),
            initial_state: x0,
            weights: vec![0.0; n],
            references: vec![0.0; n],
            linear: vec![0.0; n],
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
            equalities: Vec::new(),
            inequalities: Vec::new(),
        }
    }

    /// Number of states per step.
    pub fn state_count(&self) -> usize {
        self.initial_state.len()
    }

    /// Number of inputs per step.
    pub fn input_count(&self) -> usize {
        self.weights.len() / self.steps - self.state_count()
    }

    /// Number of variables.
    pub fn variable_count(&self) -> usize {
        self.weights.len()
    }

    /// Index of state `i` of x_k, k = 1..=K.
    pub fn state(&self, k: usize, i: usize) -> usize {
        debug_assert!((1..=self.steps).contains(&k));
        (k - 1) * self.state_count() + i
    }

    /// Index of input `j` of u_k, k = 0..K.
    pub fn input(&self, k: usize, j: usize) -> usize {
        self.steps * self.state_count() + k * self.input_count() + j
    }

    /// The cost Σ w (z − ref)² + c·z.
    pub fn cost(&self, z: &[f64]) -> f64 {
        z.iter()
            .enumerate()
            .map(|(i, v)| {
                let d = v - self.references[i];
                self.weights[i] * d * d + self.linear[i] * v
            })
            .sum()
    }

    /// The cost's gradient.
    pub fn cost_gradient(&self, z: &[f64], grad: &mut [f64]) {
        for (i, g) in grad.iter_mut().enumerate() {
            *g = 2.0 * self.weights[i] * (z[i] - self.references[i]) + self.linear[i];
        }
    }

    /// Checks dimensions, finiteness and bound order; names the offender.
    pub fn validate(&self, dynamics: &dyn Dynamics) -> Result<(), ControllerError> {
        let nx = dynamics.state_count();
        let nu = dynamics.input_count();
        let n = self.steps * (nx + nu);
        if self.steps == 0 {
            return Err(ControllerError::invalid(
                "horizon.steps",
                0,
                "at least one step",
            ));
        }
        positive("horizon.sample_time_s", self.sample_time_s)?;
        if self.initial_state.len() != nx {
            return Err(ControllerError::size(
                "horizon: initial state values",
                self.initial_state.len(),
                nx,
            ));
        }
        for (name, v) in [
            ("weights", &self.weights),
            ("references", &self.references),
            ("linear", &self.linear),
            ("lower", &self.lower),
            ("upper", &self.upper),
        ] {
            if v.len() != n {
                return Err(ControllerError::size(
                    format!("horizon: {name} values"),
                    v.len(),
                    n,
                ));
            }
        }
        all_finite("horizon.initial_state", &self.initial_state)?;
        all_finite("horizon.references", &self.references)?;
        all_finite("horizon.linear", &self.linear)?;
        for i in 0..n {
            at_least(&format!("horizon.weights[{i}]"), self.weights[i], 0.0)?;
            if self.lower[i] > self.upper[i] || self.lower[i].is_nan() || self.upper[i].is_nan() {
                return Err(ControllerError::invalid(
                    format!("horizon.bounds[{i}]"),
                    format!("[{}, {}]", self.lower[i], self.upper[i]),
                    "lower <= upper",
                ));
            }
        }
        for (r, row) in self.equalities.iter().chain(&self.inequalities).enumerate() {
            if !row.rhs.is_finite() || row.terms.iter().any(|(j, a)| *j >= n || !a.is_finite()) {
                return Err(ControllerError::invalid(
                    format!("horizon.linear_rows[{r}]"),
                    format!("{row:?}"),
                    format!("finite coefficients on variables below {n}"),
                ));
            }
        }
        Ok(())
    }
}
