//! Hydraulics (SPEC §1.2, §6.4 and the producer flow of §1.4): algebraic,
//! instantaneous mass balances with pre-order (upstream-first) allocation.

use crate::network::{Building, Network, Pipe, ReactiveProducer, Water};
use crate::topology::Topology;

/// Pressure drop of a pipe at mass flow ṁ (Darcy–Weisbach):
/// Δp = f · 8 L / (ρ π² D⁵) · ṁ² \[Pa\].
pub fn pressure_drop_pa(water: &Water, pipe: &Pipe, mass_flow_kg_s: f64) -> f64 {
    let pi2 = std::f64::consts::PI * std::f64::consts::PI;
    water.friction_factor * 8.0 * pipe.length_m
        / (water.density_kg_m3 * pi2 * pipe.diameter_m.powi(5))
        * mass_flow_kg_s
        * mass_flow_kg_s
}

/// Largest user flow the building's valve can pass: the flow at which the
/// heat exchanger S2 (the limiting segment) drops Δp_max,
/// ṁ_U^max = sqrt(ρ π² D⁵ Δp_max / (8 f L)) (paper Eq. 10, SPEC §1.2).
pub fn max_user_flow_kg_s(water: &Water, building: &Building) -> f64 {
    let s2 = &building.pipes.exchanger;
    let pi2 = std::f64::consts::PI * std::f64::consts::PI;
    (water.density_kg_m3 * pi2 * s2.diameter_m.powi(5) * building.max_differential_pressure_pa
        / (8.0 * water.friction_factor * s2.length_m))
        .sqrt()
}

/// Every mass flow of the network after allocation [kg/s].
#[derive(Debug, Clone, PartialEq)]
pub struct Flows {
    /// Producer flow ṁ_HP.
    pub producer_kg_s: f64,
    /// Supply main flow ṁ_F,i into each building's node.
    pub supply_kg_s: Vec<f64>,
    /// User (valve) flow ṁ_U,i through each building.
    pub user_kg_s: Vec<f64>,
    /// Return main flow ṁ_R,i out of each building's return node.
    pub return_kg_s: Vec<f64>,
    /// Bypass flow ṁ_B of every leaf, in [`Topology::leaves`] order (one
    /// for a line: after the last building).
    pub bypass_kg_s: Vec<f64>,
}

impl Flows {
    /// The flow through all bypasses together, Σ ṁ_B [kg/s].
    pub fn total_bypass_kg_s(&self) -> f64 {
        self.bypass_kg_s.iter().sum()
    }
}

/// Pre-order allocation of the producer flow among the valve requests and
/// the leaves' bypass set-points (SPEC §1.2, §6.4). In pre-order, each
/// user takes its request clamped to `[0, min(ṁ_U^max, what is left)]`, and
/// each leaf's bypass then its set-point clamped to what is left; what
/// remains at the end goes to the last leaf's bypass. NaN requests and
/// set-points count as zero. `bypass_sets_kg_s` has one entry per leaf.
///
/// On a line this is the upstream-first allocation: the one bypass takes
/// the remainder. ṁ_F of a building is what its subtree took; ṁ_R the sum
/// of its own user flow, its bypass (a leaf) and its children's returns.
pub fn allocate(
    topology: &Topology,
    producer_kg_s: f64,
    requests_kg_s: &[f64],
    max_user_kg_s: &[f64],
    bypass_sets_kg_s: &[f64],
) -> Flows {
    let n = requests_kg_s.len();
    let mut supply = vec![0.0; n];
    let mut user = vec![0.0; n];
    let mut bypass = vec![0.0; topology.leaves().len()];
    // `left[k]`: what is left of the producer flow before the k-th
    // building of the pre-order (`left[n]`: after the last).
    let mut left = Vec::with_capacity(n + 1);
    let mut avail = producer_kg_s.max(0.0);
    for &i in topology.preorder() {
        left.push(avail);
        let taken = clamp_flow(requests_kg_s[i], max_user_kg_s[i].min(avail));
        user[i] = taken;
        avail = (avail - taken).max(0.0);
        if let Some(j) = topology.leaf_index(i) {
            let set = clamp_flow(bypass_sets_kg_s[j], avail);
            bypass[j] = set;
            avail = (avail - set).max(0.0);
        }
    }
    left.push(avail);
    if let Some(last) = bypass.last_mut() {
        *last += avail;
    }
    for &i in topology.preorder() {
        let entry = left[topology.position(i)];
        // A subtree that runs to the end of the pre-order also takes the
        // remainder: all that was left when it began.
        supply[i] = if topology.holds_last_leaf(i) {
            entry
        } else {
            (entry - left[topology.position(i) + topology.subtree(i).len()]).max(0.0)
        };
    }
    let mut ret = vec![0.0; n];
    for &i in topology.preorder().iter().rev() {
        let mut downstream = topology.leaf_index(i).map_or(0.0, |j| bypass[j]);
        for &c in topology.children(i) {
            downstream += ret[c];
        }
        ret[i] = downstream + user[i];
    }
    Flows {
        producer_kg_s: producer_kg_s.max(0.0),
        supply_kg_s: supply,
        user_kg_s: user,
        return_kg_s: ret,
        bypass_kg_s: bypass,
    }
}

/// Clamps a flow to `[0, max]`, mapping NaN to 0.
fn clamp_flow(flow: f64, max: f64) -> f64 {
    if flow.is_nan() {
        0.0
    } else {
        flow.clamp(0.0, max.max(0.0))
    }
}

/// The reactive producer's flow, with its algebraic loop through the
/// bypass solved exactly (SPEC §1.4):
/// ṁ_HP = clamp(ṁ_nom + K_m (ṁ_B^nom − ṁ_B), 0, ṁ_HP^max), ṁ_B = ṁ_HP − Σ ṁ_U.
///
/// With D = Σ clamp(ṁ_U,i^req, 0, ṁ_U,i^max) the users take min(ṁ_HP, D), so
/// ṁ_B = max(0, ṁ_HP − D) and the right-hand side is non-increasing in ṁ_HP:
/// the fixed point is unique. Either the users take everything (ṁ_B = 0 and
/// ṁ_HP = clamp(ṁ_nom + K_m ṁ_B^nom)), or
/// ṁ_HP = (ṁ_nom + K_m (ṁ_B^nom + D)) / (1 + K_m), clamped.
pub fn reactive_producer_flow_kg_s(
    gains: &ReactiveProducer,
    max_flow_kg_s: f64,
    requests_kg_s: &[f64],
    max_user_kg_s: &[f64],
) -> f64 {
    let demand: f64 = requests_kg_s
        .iter()
        .zip(max_user_kg_s)
        .map(|(r, m)| clamp_flow(*r, *m))
        .sum();
    let starved = (gains.nominal_flow_kg_s + gains.flow_gain * gains.nominal_bypass_flow_kg_s)
        .clamp(0.0, max_flow_kg_s);
    if starved <= demand {
        starved
    } else {
        ((gains.nominal_flow_kg_s + gains.flow_gain * (gains.nominal_bypass_flow_kg_s + demand))
            / (1.0 + gains.flow_gain))
            .clamp(0.0, max_flow_kg_s)
    }
}

/// ṁ_U^max of every building of the network.
pub fn max_user_flows_kg_s(network: &Network) -> Vec<f64> {
    network
        .buildings
        .iter()
        .map(|b| max_user_flow_kg_s(&network.water, b))
        .collect()
}
