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

/// Continuous-time dynamics dx/dt = f_k(x, u) of a prediction model over
/// interval k, with the interval's known disturbances built in.
///
/// The model must be *multi-affine*: every variable enters affinely when the
/// others are held (the heat balances' ṁ·T products are). Then the exact
/// Jacobian column of a variable is the difference f(v + e_j) − f(v) and no
/// derivative is ever written by hand.
pub trait Dynamics {
    /// Number of states.
    fn state_count(&self) -> usize;
    /// Number of inputs.
    fn input_count(&self) -> usize;
    /// f_k(x, u) into `dx`.
    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]);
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
    /// Sampling time T_s [s].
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
    pub fn validate(&self, dynamics: &dyn Dynamics) -> Result<(), String> {
        let nx = dynamics.state_count();
        let nu = dynamics.input_count();
        let n = self.steps * (nx + nu);
        if self.steps == 0 {
            return Err("horizon: at least one step expected".to_owned());
        }
        if !(self.sample_time_s.is_finite() && self.sample_time_s > 0.0) {
            return Err(format!(
                "horizon: sample time {} s, expected > 0",
                self.sample_time_s
            ));
        }
        if self.initial_state.len() != nx {
            return Err(format!(
                "horizon: initial state of {} values, the model has {nx} states",
                self.initial_state.len()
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
                return Err(format!(
                    "horizon: {name} has {} values, expected {n}",
                    v.len()
                ));
            }
        }
        if let Some(i) = self.initial_state.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "horizon: initial state {i} = {}, expected a finite number",
                self.initial_state[i]
            ));
        }
        for i in 0..n {
            let finite = self.weights[i].is_finite()
                && self.weights[i] >= 0.0
                && self.references[i].is_finite()
                && self.linear[i].is_finite();
            if !finite || self.lower[i] > self.upper[i] || self.lower[i].is_nan() {
                return Err(format!(
                    "horizon: variable {i}: weight {}, reference {}, linear {}, bounds [{}, {}]",
                    self.weights[i],
                    self.references[i],
                    self.linear[i],
                    self.lower[i],
                    self.upper[i]
                ));
            }
        }
        for row in self.equalities.iter().chain(&self.inequalities) {
            if !row.rhs.is_finite() || row.terms.iter().any(|(j, a)| *j >= n || !a.is_finite()) {
                return Err(format!("horizon: linear row {row:?} out of range"));
            }
        }
        Ok(())
    }
}
