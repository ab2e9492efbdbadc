//! What crosses an edge between two buildings (SPEC §3.3): the coupled
//! quantities, their classes, the messages, and the penalties of ADMM's
//! augmented Lagrangian.

use serde::{Deserialize, Serialize};

use crate::nmpc::Horizon;

/// The coupled quantities of one edge (upstream u → downstream d) over the
/// horizon, k = 0..K−1, in the order of SPEC §3.3's table. On the upstream
/// side they are ṁ_O(k), T_F(k+1), ṁ_next(k), T_next(k); on the downstream
/// side ṁ_F(k), T_in(k), ṁ_R(k), T_R(k+1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coupling {
    /// Supply flow across the edge [kg/s].
    pub supply_flow_kg_s: Vec<f64>,
    /// Supply temperature across the edge \[K\].
    pub supply_temp_k: Vec<f64>,
    /// Return flow across the edge [kg/s].
    pub return_flow_kg_s: Vec<f64>,
    /// Return temperature across the edge \[K\].
    pub return_temp_k: Vec<f64>,
}

/// Class of a coupled quantity: one penalty and one stopping test each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// Temperatures \[K\].
    Temperature,
    /// Mass flows [kg/s].
    Flow,
}

impl Coupling {
    /// The classes of the four quantities, in field order.
    pub const CLASSES: [Class; 4] = [
        Class::Flow,
        Class::Temperature,
        Class::Flow,
        Class::Temperature,
    ];

    /// All four quantities zero over `steps` steps.
    pub fn zeros(steps: usize) -> Self {
        Coupling::from_array(std::array::from_fn(|_| vec![0.0; steps]))
    }

    /// The quantities in field order.
    pub fn as_array(&self) -> [&Vec<f64>; 4] {
        [
            &self.supply_flow_kg_s,
            &self.supply_temp_k,
            &self.return_flow_kg_s,
            &self.return_temp_k,
        ]
    }

    fn as_array_mut(&mut self) -> [&mut Vec<f64>; 4] {
        [
            &mut self.supply_flow_kg_s,
            &mut self.supply_temp_k,
            &mut self.return_flow_kg_s,
            &mut self.return_temp_k,
        ]
    }

    /// From the quantities in field order.
    pub fn from_array([a, b, c, d]: [Vec<f64>; 4]) -> Self {
        Coupling {
            supply_flow_kg_s: a,
            supply_temp_k: b,
            return_flow_kg_s: c,
            return_temp_k: d,
        }
    }

    /// Element-wise `self − other` (the residual r = x_u − x_d).
    pub fn minus(&self, other: &Coupling) -> Coupling {
        let (a, b) = (self.as_array(), other.as_array());
        Coupling::from_array(std::array::from_fn(|q| {
            a[q].iter().zip(b[q]).map(|(x, y)| x - y).collect()
        }))
    }

    /// `self += step(class) · r`, element-wise.
    pub fn add_scaled(&mut self, r: &Coupling, step: impl Fn(Class) -> f64) {
        let r = r.as_array();
        for (q, v) in self.as_array_mut().into_iter().enumerate() {
            let a = step(Coupling::CLASSES[q]);
            v.iter_mut().zip(r[q]).for_each(|(x, d)| *x += a * d);
        }
    }

    /// Σ of squares of the entries of `class`.
    pub fn squared_norm(&self, class: Class) -> f64 {
        self.as_array()
            .iter()
            .zip(Coupling::CLASSES)
            .filter(|(_, c)| *c == class)
            .flat_map(|(v, _)| v.iter())
            .map(|x| x * x)
            .sum()
    }

    /// Drops the first step and repeats the last (warm start).
    pub fn shift(&mut self) {
        for v in self.as_array_mut() {
            if let Some(&last) = v.last() {
                v.remove(0);
                v.push(last);
            }
        }
    }
}

/// What one building receives from a neighbour in an ADMM iteration: the
/// neighbour's copies of the edge's coupled quantities and the edge's
/// multipliers. Nothing else crosses between buildings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Message {
    /// The neighbour's latest copies.
    pub shared: Coupling,
    /// The edge's multipliers λ (one per pair, residual x_u − x_d).
    pub duals: Coupling,
}

/// Which edge of a building: the one to its parent (the building is the
/// downstream side there) or the one to its child `j` (in file order; the
/// building is the upstream side). On a line child 0 is the successor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The edge to the parent.
    Upstream,
    /// The edge to child `j`.
    Downstream(usize),
}

/// The ADMM penalties δ of both classes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Penalties {
    /// δ_T.
    pub temp: f64,
    /// δ_ṁ.
    pub flow: f64,
}

impl Penalties {
    /// δ of `class`.
    pub fn of(&self, class: Class) -> f64 {
        match class {
            Class::Temperature => self.temp,
            Class::Flow => self.flow,
        }
    }
}

/// Adds w (z_i − b)² to variable i's quadratic term w_0 (z_i − a)²: one
/// term (w_0 + w)(z_i − (w_0 a + w b)/(w_0 + w))², up to a constant.
pub(crate) fn add_quadratic(h: &mut Horizon, i: usize, weight: f64, reference: f64) {
    let w0 = h.weights[i];
    let total = w0 + weight;
    if total > 0.0 {
        h.references[i] = (w0 * h.references[i] + weight * reference) / total;
        h.weights[i] = total;
    }
}
