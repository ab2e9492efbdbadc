//! One building's DMPC subproblem (SPEC §3.3, §6.4): its role in the
//! network, its prediction model, its horizon NLP without and with the
//! coupling terms.

use models::thermal::{Inflow, Volume};
use models::{BuildingCoefficients, BuildingFlows, SegmentTemps, Topology, Water};
use serde::{Deserialize, Serialize};

use crate::network::{ControlNetwork, ControlNode, NodeKind, Substation};
use models::graph::DemandReturn;

use super::coupling::{add_quadratic, Coupling, Message, Penalties, Side};
use crate::dmpc::host::{AgentData, ProducerLimits};
use crate::dmpc::tuning::DmpcTuning;
use crate::error::{all_finite, ControllerError};
use crate::nmpc::{Dynamics, Horizon, LinearRow, Stream};
use crate::Profile;

/// The residence time of a source's return header at the producer's full
/// flow \[s\].
const SOURCE_HEADER_S: f64 = 60.0;

/// State indices (of a building; another node has T_F, T_R, a source T_R).
pub(crate) const F: usize = 0;
const S1: usize = 1;
const B_MASS: usize = 3;
const S3: usize = 4;
#[cfg(test)]
pub(crate) const R: usize = 5;
/// Input indices.
pub(crate) const M_U: usize = 0;
pub(crate) const T_IN: usize = 1;
pub(crate) const M_F: usize = 2;
pub(crate) const M_O: usize = 3;
pub(crate) const M_R: usize = 4;
pub(crate) const M_NEXT: usize = 5;
pub(crate) const T_NEXT: usize = 6;

/// A node's place in the network, derived from the topology, and its
/// kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Role {
    /// The root, next to the producer: T_in, ṁ_F are the producer's
    /// set-points.
    pub first: bool,
    /// A leaf: ṁ_next = ṁ_O = ṁ_B, T_next = T_B (its bypass's; ṁ_B = 0
    /// without one).
    pub last: bool,
    /// Its children (0 for a leaf, 1 on a line): one edge each, with its
    /// own ṁ_O, ṁ_next and T_next.
    pub children: usize,
    /// What the node is.
    pub kind: NodeKind,
    /// Whether it owns a bypass (a leaf of the paper's always does).
    pub bypass: bool,
}

impl Role {
    /// The role of building `index` in a line of `buildings`.
    pub fn of(index: usize, buildings: usize) -> Self {
        let last = index + 1 == buildings;
        Role {
            first: index == 0,
            last,
            children: usize::from(!last),
            kind: NodeKind::Building,
            bypass: last,
        }
    }

    /// The role of building `index` in a tree.
    pub fn in_tree(topology: &Topology, index: usize) -> Self {
        let last = topology.is_leaf(index);
        Role {
            first: topology.parent(index).is_none(),
            last,
            children: topology.children(index).len(),
            kind: NodeKind::Building,
            bypass: last,
        }
    }

    /// The role of `node`, node `index` of `topology`.
    pub fn of_node(topology: &Topology, index: usize, node: &ControlNode) -> Self {
        Role {
            kind: node.kind(),
            bypass: node.bypass.is_some() && topology.is_leaf(index),
            ..Role::in_tree(topology, index)
        }
    }

    /// The states of its own node (without the bypass).
    fn node_states(self) -> usize {
        self.kind.states().len()
    }

    /// State index of T_R (a source's: the return reaching the producer).
    pub(crate) fn return_state(self) -> usize {
        self.node_states() - 1
    }

    /// State index of T_B (a leaf with a bypass).
    fn bypass_state(self) -> usize {
        self.node_states()
    }

    /// The flows leaving its supply node besides its own user's: one per
    /// child, or a leaf's bypass.
    pub(crate) fn outlets(self) -> usize {
        if self.last {
            1
        } else {
            self.children
        }
    }

    /// Input index of ṁ_O towards child `j` (a leaf's: its bypass ṁ_B).
    /// Child 0's inputs sit where the line's one successor's do, the other
    /// children's after them, three each.
    pub(crate) fn out_flow(self, j: usize) -> usize {
        if j == 0 {
            M_O
        } else {
            7 + 3 * (j - 1)
        }
    }

    /// Input index of ṁ_next from child `j` (a leaf's: its bypass ṁ_B).
    pub(crate) fn next_flow(self, j: usize) -> usize {
        if self.last {
            M_O
        } else if j == 0 {
            M_NEXT
        } else {
            8 + 3 * (j - 1)
        }
    }

    /// Input index of T_next from child `j` (not for a leaf).
    pub(crate) fn next_temp(self, j: usize) -> usize {
        if j == 0 {
            T_NEXT
        } else {
            9 + 3 * (j - 1)
        }
    }

    /// Number of states.
    pub fn state_count(self) -> usize {
        self.node_states() + usize::from(self.bypass)
    }

    /// Number of inputs.
    pub fn input_count(self) -> usize {
        if self.last {
            5
        } else {
            4 + 3 * self.children
        }
    }
}

/// What a building knows at t_0: its own measurement and the known
/// signals over its horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalData {
    /// Measured T_F, T_S1, T_S2, T_b, T_S3, T_R (+ T_B for the last) \[K\]
    /// (another node's T_F, T_R; a source's nothing).
    pub measured_k: Vec<f64>,
    /// T_amb(t_0 + k T_s), k = 0..=K \[K\].
    pub ambient_k: Vec<f64>,
    /// T_set(t_0 + k T_s), k = 1..=K \[K\] (a building's; none for
    /// another node).
    pub setpoint_k: Vec<f64>,
    /// The producer's set-points applied over the previous interval
    /// (T_HP \[K\], ṁ_HP [kg/s]): the first building's rate limits.
    pub producer_applied: Option<(f64, f64)>,
    /// The pipes' surroundings T_g(t_0 + k T_s), k = 0..=K \[K\], if not
    /// the ambient (a graph's ground).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_k: Option<Vec<f64>>,
    /// What a demand or flow substation draws over interval k, k = 0..K−1,
    /// and the temperature it returns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub draw: Option<Draw>,
}

/// An uncontrolled substation's forecast over the horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    /// ṁ over interval k [kg/s].
    pub flow_kg_s: Vec<f64>,
    /// What it returns.
    pub returns: DrawReturn,
}

/// The temperature an uncontrolled substation returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DrawReturn {
    /// Its supply temperature T_F less ΔT \[K\].
    BelowSupply(f64),
    /// This temperature over interval k \[K\].
    At(Vec<f64>),
}

/// The known signals a node's [`BuildingProblem::local_data`] reads.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Known<'a> {
    pub ambient_k: &'a Profile,
    pub ground_k: Option<&'a Profile>,
    pub setpoint_k: Option<&'a Profile>,
    pub producer_applied: Option<(f64, f64)>,
}

/// The t = 0 guess (SPEC §3.3): every user 1 kg/s, no bypass flow, states
/// held, neighbour temperatures from the measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColdStart {
    /// ṁ_F [kg/s].
    pub inflow_kg_s: f64,
    /// ṁ_O towards each child [kg/s] (none for a leaf, whose bypass
    /// starts at 0).
    pub outflows_kg_s: Vec<f64>,
    /// T_in: the parent's measured T_F, or the applied T_HP \[K\].
    pub inlet_temp_k: f64,
    /// T_next: each child's measured T_R \[K\].
    pub next_temps_k: Vec<f64>,
}

/// The prediction model of one node: §1.3 for its own segments, the
/// coupling copies as inputs.
#[derive(Debug, Clone)]
pub(crate) struct LocalModel {
    role: Role,
    /// A building's segments (another node's F and R are `supply`, `ret`).
    coefficients: BuildingCoefficients,
    bypass: Volume,
    specific_heat: f64,
    ambient_k: Vec<f64>,
    /// The pipes' surroundings, if not the ambient.
    ground_k: Option<Vec<f64>>,
    /// A draw's return temperature.
    returns: Option<DrawReturn>,
}

/// The children whose returns a node's rate holds on the stack; above it,
/// the node also declares them as [`Stream`]s.
const INLINE_CHILDREN: usize = 8;

impl Dynamics for LocalModel {
    /// A split node of many children: every child's return ṁ_next T_next
    /// mixed into R. (Below `INLINE_CHILDREN` none are declared: the
    /// differences cost no more than the terms and keep their rounding.)
    fn block_streams(&self, block: usize) -> Vec<Stream> {
        debug_assert_eq!(block, 0);
        let role = self.role;
        if role.last || role.children <= INLINE_CHILDREN {
            return Vec::new();
        }
        let nx = role.state_count();
        let coefficient = self.coefficients.ret.inflow_coefficient(self.specific_heat);
        (0..role.children)
            .map(|j| Stream {
                row: role.return_state(),
                flow: nx + role.next_flow(j),
                temp: nx + role.next_temp(j),
                coefficient,
            })
            .collect()
    }

    fn state_count(&self) -> usize {
        self.role.state_count()
    }

    fn input_count(&self) -> usize {
        self.role.input_count()
    }

    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let amb = self.ambient_k[k];
        let ground = self.ground_k.as_ref().map_or(amb, |g| g[k]);
        let inflow = |m: f64, t: f64| Inflow {
            mass_flow_kg_s: m,
            temp_k: t,
        };
        let role = self.role;
        let r = role.return_state();
        let building = role.kind == NodeKind::Building;
        let source = role.kind == NodeKind::Source;
        let temps = SegmentTemps {
            supply_k: if source { 0.0 } else { x[F] },
            service_supply_k: if building { x[S1] } else { 0.0 },
            exchanger_k: if building { x[2] } else { 0.0 },
            building_k: if building { x[B_MASS] } else { 0.0 },
            service_return_k: if building { x[S3] } else { 0.0 },
            return_k: x[r],
        };
        // The streams into R: the bypass, or every child's return (held
        // on the stack for up to INLINE_CHILDREN children).
        let mut inline = [inflow(0.0, 0.0); INLINE_CHILDREN];
        let many: Vec<Inflow>;
        let returns: &[Inflow] = if role.last && role.bypass {
            inline[0] = inflow(u[M_O], x[role.bypass_state()]);
            &inline[..1]
        } else if role.last {
            &inline[..0]
        } else if role.children <= INLINE_CHILDREN {
            for (j, slot) in inline.iter_mut().take(role.children).enumerate() {
                *slot = inflow(u[role.next_flow(j)], u[role.next_temp(j)]);
            }
            &inline[..role.children]
        } else {
            many = (0..role.children)
                .map(|j| inflow(u[role.next_flow(j)], u[role.next_temp(j)]))
                .collect();
            &many
        };
        let flows = BuildingFlows {
            supply_kg_s: u[M_F],
            user_kg_s: u[M_U],
            return_kg_s: u[M_R],
            inlet: inflow(u[M_F], u[T_IN]),
            returns,
        };
        let cp = self.specific_heat;
        let c = &self.coefficients;
        if source {
            // The return header: the children's returns mixed.
            dx[r] = c.ret.rate(cp, returns, u[M_R], x[r], ground);
        } else if building {
            let rates = c.rates(cp, &temps, &flows, amb).as_array();
            dx[..6].copy_from_slice(&rates);
            if self.ground_k.is_some() {
                // The mains lose heat to the ground, the building's own
                // segments to the ambient.
                let s3_out = inflow(u[M_U], x[S3]);
                dx[F] = c.supply.rate(cp, &[flows.inlet], u[M_F], x[F], ground);
                dx[r] = c.ret.rate(
                    cp,
                    std::iter::once(&s3_out).chain(returns),
                    u[M_R],
                    x[r],
                    ground,
                );
            }
        } else {
            let own = match &self.returns {
                Some(DrawReturn::BelowSupply(dt)) => Some(inflow(u[M_U], x[F] - dt)),
                Some(DrawReturn::At(t)) => Some(inflow(u[M_U], t[k])),
                None => None,
            };
            dx[F] = c.supply.rate(cp, &[flows.inlet], u[M_F], x[F], ground);
            dx[r] = c
                .ret
                .rate(cp, own.iter().chain(returns), u[M_R], x[r], ground);
        }
        if role.bypass {
            let m_b = u[M_O];
            let b = role.bypass_state();
            dx[b] = self
                .bypass
                .rate(cp, &[inflow(m_b, x[F])], m_b, x[b], ground);
        }
    }
}

/// One node's problem data: its own segments, its role, the tuning; for
/// the first the producer's bounds, for a leaf its bypass pipe, for a
/// draw its forecast.
#[derive(Debug, Clone)]
pub(crate) struct BuildingProblem {
    pub role: Role,
    /// The node's name (errors name it).
    name: String,
    water: Water,
    coefficients: BuildingCoefficients,
    bypass: Volume,
    /// A draw's substation (its forecast).
    substation: Option<Substation>,
    max_user_flow_kg_s: f64,
    producer_temp_k: (f64, f64),
    producer_max_flow_kg_s: f64,
    /// The pump follows the network: no rate limit on the producer's flow.
    pump_follows: bool,
    sample_time_s: f64,
    tuning: DmpcTuning,
}

/// The volumes of a node that is not a building: its F and R, nothing else;
/// a source's return header (one minute of the producer's full flow,
/// without loss: it gives the source a state and changes nothing else).
fn pipe_coefficients(
    water: &Water,
    node: &ControlNode,
    producer: Option<&ProducerLimits>,
) -> BuildingCoefficients {
    let none = Volume {
        heat_capacity_j_k: 0.0,
        conductance_w_k: 0.0,
    };
    let header = Volume {
        heat_capacity_j_k: water.specific_heat_j_kg_k
            * producer.map_or(1.0, |p| p.max_flow_kg_s)
            * SOURCE_HEADER_S,
        conductance_w_k: 0.0,
    };
    let (supply, ret) = node.pipes.map_or((none, header), |p| {
        (
            Volume::of_pipe(water, &p.supply),
            Volume::of_pipe(water, &p.ret),
        )
    });
    BuildingCoefficients {
        supply,
        service_supply: none,
        exchanger: none,
        mass: models::thermal::ThermalMass {
            heat_capacity_j_k: 0.0,
            envelope_conductance_w_k: 0.0,
        },
        service_return: none,
        ret,
    }
}

impl BuildingProblem {
    /// Node `index` of `network`, placed by `topology` (the network is
    /// read once here; the problem keeps only what the node owns:
    /// [`AgentData::of`]).
    pub fn new(
        network: &ControlNetwork,
        topology: &Topology,
        index: usize,
        sample_time_s: f64,
        tuning: DmpcTuning,
    ) -> Self {
        let data = AgentData::of(network, topology, index);
        Self::from_data(&data, topology, sample_time_s, tuning)
    }

    /// The plan's first valve request, within its bounds [kg/s].
    pub fn user_move(&self, z: &[f64]) -> f64 {
        self.input_of(z, 0, M_U)
            .clamp(0.0, self.max_user_flow_kg_s())
    }

    /// The root's plan's first producer set-points (T_HP \[K\], ṁ_HP
    /// [kg/s]), within the producer's limits.
    pub fn producer_move(&self, z: &[f64]) -> (f64, f64) {
        let (lo, hi) = self.producer_temp_range_k();
        (
            self.input_of(z, 0, T_IN).clamp(lo, hi),
            self.input_of(z, 0, M_F)
                .clamp(0.0, self.producer_max_flow_kg_s()),
        )
    }

    /// Node `data.index` from its own data, placed by `topology`.
    pub fn from_data(
        data: &AgentData,
        topology: &Topology,
        sample_time_s: f64,
        tuning: DmpcTuning,
    ) -> Self {
        let node = &data.node;
        let role = Role::of_node(topology, data.index, node);
        let producer = data.producer.unwrap_or(ProducerLimits {
            min_supply_temp_k: f64::NAN,
            max_supply_temp_k: f64::NAN,
            max_flow_kg_s: f64::NAN,
            follows_network: false,
        });
        let coefficients = match node.building() {
            Some(b) => BuildingCoefficients::new(&data.water, b),
            None => pipe_coefficients(&data.water, node, data.producer.as_ref()),
        };
        let bypass = node
            .bypass
            .as_ref()
            .or(node.pipes.as_ref().map(|p| &p.supply));
        BuildingProblem {
            role,
            name: node.name.clone(),
            water: data.water,
            max_user_flow_kg_s: node.max_user_flow_kg_s(&data.water),
            // Only a leaf's model has a bypass; another's is never read.
            bypass: bypass.map_or(coefficients.supply, |p| Volume::of_pipe(&data.water, p)),
            coefficients,
            substation: match node.substation {
                Some(Substation::Building { .. }) | None => None,
                Some(ref s) => Some(s.clone()),
            },
            producer_temp_k: (producer.min_supply_temp_k, producer.max_supply_temp_k),
            producer_max_flow_kg_s: producer.max_flow_kg_s,
            pump_follows: producer.follows_network,
            sample_time_s,
            tuning,
        }
    }

    /// ṁ_U^max [kg/s] (0 but for a building).
    pub fn max_user_flow_kg_s(&self) -> f64 {
        self.max_user_flow_kg_s
    }

    /// The producer's supply temperature range \[K\].
    pub fn producer_temp_range_k(&self) -> (f64, f64) {
        self.producer_temp_k
    }

    /// The producer's flow limit [kg/s].
    pub fn producer_max_flow_kg_s(&self) -> f64 {
        self.producer_max_flow_kg_s
    }

    pub(crate) fn steps(&self) -> usize {
        self.tuning.horizon_steps
    }

    /// What the node knows at `t0_s` (SPEC §3): its measurement `measured_k`,
    /// the ambient (and the pipes' ground) over its horizon, its set-point
    /// if it is a building, its forecast if it draws, and for the root the
    /// producer's applied set-points.
    pub fn local_data(&self, t0_s: f64, measured_k: Vec<f64>, known: Known<'_>) -> LocalData {
        let k = self.steps();
        let at = |j: usize| t0_s + j as f64 * self.sample_time_s;
        let over = |p: &Profile, range: std::ops::Range<usize>| -> Vec<f64> {
            range.map(|j| p.value_at(at(j))).collect()
        };
        let cp = self.water.specific_heat_j_kg_k;
        let draw = match &self.substation {
            Some(Substation::Demand {
                heat_w,
                rule,
                max_flow_kg_s,
            }) => {
                let supply_k = measured_k.get(F).copied().unwrap_or(f64::NAN);
                let (dt, returns) = match *rule {
                    DemandReturn::DeltaT(dt) => (dt, DrawReturn::BelowSupply(dt)),
                    DemandReturn::Fixed(t) => (supply_k - t, DrawReturn::At(vec![t; k])),
                };
                let flow = |q: f64| {
                    let m = if dt < models::MIN_DEMAND_DELTA_T_K {
                        *max_flow_kg_s
                    } else {
                        q / (cp * dt)
                    };
                    m.clamp(0.0, *max_flow_kg_s)
                };
                Some(Draw {
                    flow_kg_s: over(heat_w, 0..k).into_iter().map(flow).collect(),
                    returns,
                })
            }
            Some(Substation::Flow {
                flow_kg_s,
                return_k,
            }) => Some(Draw {
                flow_kg_s: over(flow_kg_s, 0..k)
                    .into_iter()
                    .map(|m| m.max(0.0))
                    .collect(),
                returns: DrawReturn::At(over(return_k, 0..k)),
            }),
            _ => None,
        };
        LocalData {
            measured_k,
            ambient_k: over(known.ambient_k, 0..k + 1),
            setpoint_k: if self.role.kind == NodeKind::Building {
                known
                    .setpoint_k
                    .map_or_else(Vec::new, |p| over(p, 1..k + 1))
            } else {
                Vec::new()
            },
            producer_applied: known.producer_applied,
            ground_k: known.ground_k.map(|g| over(g, 0..k + 1)),
            draw,
        }
    }

    /// Checks that `local` fits this node.
    pub fn check(&self, local: &LocalData) -> Result<(), ControllerError> {
        let k = self.steps();
        let within = |e: ControllerError| e.within(&self.name);
        let building = self.role.kind == NodeKind::Building;
        let draws = self.role.kind == NodeKind::Draw;
        let sizes = [
            (
                "measured temperatures",
                local.measured_k.len(),
                self.role.state_count(),
            ),
            ("ambient values", local.ambient_k.len(), k + 1),
            (
                "set-point values",
                local.setpoint_k.len(),
                if building { k } else { 0 },
            ),
            (
                "ground values",
                local.ground_k.as_ref().map_or(k + 1, Vec::len),
                k + 1,
            ),
            (
                "draw forecasts",
                local.draw.as_ref().map_or(0, |d| d.flow_kg_s.len()),
                if draws { k } else { 0 },
            ),
        ];
        for (what, found, expected) in sizes {
            if found != expected {
                return Err(within(ControllerError::size(what, found, expected)));
            }
        }
        if self.role.first && local.producer_applied.is_none() {
            return Err(within(ControllerError::invalid(
                "producer_applied",
                "none",
                "the applied producer set-points (the first building plans the producer)",
            )));
        }
        let applied = local
            .producer_applied
            .map(|(a, b)| [a, b])
            .unwrap_or([0.0; 2]);
        let no_values = Vec::new();
        let (draw_flows, draw_returns) = match &local.draw {
            Some(d) => (
                &d.flow_kg_s,
                match &d.returns {
                    DrawReturn::At(t) => t.clone(),
                    DrawReturn::BelowSupply(dt) => vec![*dt],
                },
            ),
            None => (&no_values, Vec::new()),
        };
        all_finite("measured_k", &local.measured_k)
            .and_then(|()| all_finite("ambient_k", &local.ambient_k))
            .and_then(|()| all_finite("setpoint_k", &local.setpoint_k))
            .and_then(|()| all_finite("producer_applied", &applied))
            .and_then(|()| all_finite("ground_k", local.ground_k.as_ref().unwrap_or(&no_values)))
            .and_then(|()| all_finite("draw.flow_kg_s", draw_flows))
            .and_then(|()| all_finite("draw.returns", &draw_returns))
            .map_err(within)
    }

    /// The model and the horizon NLP without ADMM terms (what CMPC sums).
    pub fn base(&self, local: &LocalData) -> (LocalModel, Horizon) {
        let role = self.role;
        let (nx, nu, k) = (role.state_count(), role.input_count(), self.steps());
        let model = LocalModel {
            role,
            coefficients: self.coefficients,
            bypass: self.bypass,
            specific_heat: self.water.specific_heat_j_kg_k,
            ambient_k: local.ambient_k[..k].to_vec(),
            ground_k: local.ground_k.as_ref().map(|g| g[..k].to_vec()),
            returns: local.draw.as_ref().map(|d| d.returns.clone()),
        };
        let mut h = Horizon::new(k, self.sample_time_s, nx, nu, local.measured_k.clone());
        h.discretization = self.tuning.discretization;
        let w = &self.tuning.weights;
        let c = &model.coefficients;
        let state = |step: usize, i: usize| (step - 1) * nx + i;
        let input = |step: usize, j: usize| k * nx + step * nu + j;
        let mut losses = Vec::with_capacity(4);
        match role.kind {
            NodeKind::Building => losses.extend([
                (F, w.loss_supply * c.supply.conductance_w_k, false),
                (
                    S1,
                    w.loss_service_supply * c.service_supply.conductance_w_k,
                    true,
                ),
                (
                    S3,
                    w.loss_service_return * c.service_return.conductance_w_k,
                    true,
                ),
                (
                    role.return_state(),
                    w.loss_return * c.ret.conductance_w_k,
                    false,
                ),
            ]),
            NodeKind::Junction | NodeKind::Draw => losses.extend([
                (F, w.loss_supply * c.supply.conductance_w_k, false),
                (
                    role.return_state(),
                    w.loss_return * c.ret.conductance_w_k,
                    false,
                ),
            ]),
            NodeKind::Source => {}
        }
        // The pipes' surroundings (a building's own segments': the ambient).
        let env = |step: usize, own: bool| match (&local.ground_k, own) {
            (Some(g), false) => g[step],
            _ => local.ambient_k[step],
        };
        for step in 1..=k {
            for i in 0..nx {
                h.lower[state(step, i)] = 0.0;
            }
            if role.kind == NodeKind::Building {
                let b = state(step, B_MASS);
                h.weights[b] = w.comfort;
                h.references[b] = local.setpoint_k[step - 1];
            }
            for &(i, weight, own) in &losses {
                let s = state(step, i);
                h.weights[s] = weight;
                h.references[s] = env(step, own);
            }
        }
        for step in 0..k {
            for j in 0..nu {
                h.lower[input(step, j)] = 0.0;
            }
            let u = input(step, M_U);
            // ṁ_U: a building's valve decides it; another node's is what
            // it draws (nothing, or its forecast), held by an equality.
            if role.kind == NodeKind::Building {
                h.weights[u] = w.user_flow;
                h.upper[u] = self.max_user_flow_kg_s;
            } else {
                h.lower[u] = f64::NEG_INFINITY;
                h.equalities.push(LinearRow {
                    terms: vec![(u, 1.0)],
                    rhs: local.draw.as_ref().map_or(0.0, |d| d.flow_kg_s[step]),
                });
                if role.kind == NodeKind::Draw && role.last {
                    // A leaf's inflow and outflow are its draw, ≥ 0: bounds
                    // on them would only repeat that, and at a zero draw
                    // leave the interior point no interior (a demand that
                    // falls to 0 W failed its QPs).
                    h.lower[input(step, M_F)] = f64::NEG_INFINITY;
                    h.lower[input(step, M_R)] = f64::NEG_INFINITY;
                }
            }
            if role.last && role.bypass {
                h.weights[input(step, M_O)] = w.bypass_flow;
            } else if role.last {
                // No bypass: nothing leaves the leaf's supply node but its
                // own draw.
                h.lower[input(step, M_O)] = f64::NEG_INFINITY;
                h.equalities.push(LinearRow {
                    terms: vec![(input(step, M_O), 1.0)],
                    rhs: 0.0,
                });
            }
            if role.first {
                let (lo, hi) = self.producer_temp_k;
                h.lower[input(step, T_IN)] = lo;
                h.upper[input(step, T_IN)] = hi;
                h.upper[input(step, M_F)] = self.producer_max_flow_kg_s;
            }
            // ṁ_F = ṁ_U + Σ ṁ_O and ṁ_R = ṁ_U + Σ ṁ_next (over the
            // children, or a leaf's bypass).
            let at = |j| input(step, j);
            let mut supply = vec![(at(M_F), 1.0), (at(M_U), -1.0)];
            supply.extend((0..role.outlets()).map(|j| (at(role.out_flow(j)), -1.0)));
            h.equalities.push(LinearRow {
                terms: supply,
                rhs: 0.0,
            });
            let mut ret = vec![(at(M_R), 1.0), (at(M_U), -1.0)];
            ret.extend((0..role.outlets()).map(|j| (at(role.next_flow(j)), -1.0)));
            h.equalities.push(LinearRow {
                terms: ret,
                rhs: 0.0,
            });
        }
        let limits = self.tuning.rate_limits;
        if let (true, true, Some((t_prev, m_prev))) =
            (role.first, limits.enabled, local.producer_applied)
        {
            let mut limited = vec![(T_IN, t_prev, limits.supply_temp_k)];
            if !self.pump_follows {
                limited.push((M_F, m_prev, limits.flow_kg_s));
            }
            for (j, prev, limit) in limited {
                for step in 0..k {
                    let now = input(step, j);
                    for sign in [1.0, -1.0] {
                        let row = if step == 0 {
                            LinearRow {
                                terms: vec![(now, sign)],
                                rhs: limit + sign * prev,
                            }
                        } else {
                            LinearRow {
                                terms: vec![(now, sign), (input(step - 1, j), -sign)],
                                rhs: limit,
                            }
                        };
                        h.inequalities.push(row);
                    }
                }
            }
        }
        (model, h)
    }

    /// The t = 0 plan: states held at their measurements, inputs from
    /// `start`.
    pub fn cold_start(&self, local: &LocalData, start: &ColdStart) -> Vec<f64> {
        let (nu, k) = (self.role.input_count(), self.steps());
        let mut z = Vec::with_capacity(k * (local.measured_k.len() + nu));
        for _ in 0..k {
            z.extend_from_slice(&local.measured_k);
        }
        let role = self.role;
        let outflow: f64 = start.outflows_kg_s.iter().sum();
        let user = start.inflow_kg_s - outflow;
        for step in 0..k {
            let user = match (role.kind, &local.draw) {
                (NodeKind::Building, _) => user,
                (_, Some(d)) => d.flow_kg_s[step],
                (_, None) => 0.0,
            };
            let mut u = vec![0.0; nu];
            u[M_U] = user;
            u[T_IN] = start.inlet_temp_k;
            u[M_F] = start.inflow_kg_s;
            u[M_R] = user + outflow;
            if !role.last {
                for (j, (&m, &t)) in start
                    .outflows_kg_s
                    .iter()
                    .zip(&start.next_temps_k)
                    .enumerate()
                {
                    u[role.out_flow(j)] = m;
                    u[role.next_flow(j)] = m;
                    u[role.next_temp(j)] = t;
                }
            }
            z.extend(u);
        }
        z
    }

    /// The plan shifted by one step (last entry repeated).
    pub fn shifted(&self, plan: &[f64]) -> Vec<f64> {
        let (nx, nu, k) = (
            self.role.state_count(),
            self.role.input_count(),
            self.steps(),
        );
        let (states, inputs) = plan.split_at(nx * k);
        let mut z = Vec::with_capacity(plan.len());
        z.extend_from_slice(&states[nx..]);
        z.extend_from_slice(&states[nx * (k - 1)..]);
        z.extend_from_slice(&inputs[nu..]);
        z.extend_from_slice(&inputs[nu * (k - 1)..]);
        z
    }

    /// Indices in z of the building's copies on `side`, per quantity of
    /// [`Coupling`], k = 0..K−1.
    pub fn coupling_indices(&self, side: Side) -> [Vec<usize>; 4] {
        let (nx, nu, k) = (
            self.role.state_count(),
            self.role.input_count(),
            self.steps(),
        );
        let state = |step: usize, i: usize| (step - 1) * nx + i;
        let input = |step: usize, j: usize| k * nx + step * nu + j;
        let per_step = |f: &dyn Fn(usize) -> usize| (0..k).map(f).collect::<Vec<_>>();
        let role = self.role;
        match side {
            Side::Downstream(j) => {
                debug_assert!(j < role.children);
                [
                    per_step(&|s| input(s, role.out_flow(j))),
                    // A source has no volume: what it sends is T_HP.
                    if role.kind == NodeKind::Source {
                        per_step(&|s| input(s, T_IN))
                    } else {
                        per_step(&|s| state(s + 1, F))
                    },
                    per_step(&|s| input(s, role.next_flow(j))),
                    per_step(&|s| input(s, role.next_temp(j))),
                ]
            }
            Side::Upstream => {
                debug_assert!(!self.role.first);
                [
                    per_step(&|s| input(s, M_F)),
                    per_step(&|s| input(s, T_IN)),
                    per_step(&|s| input(s, M_R)),
                    per_step(&|s| state(s + 1, role.return_state())),
                ]
            }
        }
    }

    /// The building's copies on `side` in plan `z`.
    pub fn shared(&self, z: &[f64], side: Side) -> Coupling {
        Coupling::from_array(
            self.coupling_indices(side)
                .map(|idx| idx.iter().map(|&i| z[i]).collect()),
        )
    }

    /// Adds the augmented Lagrangian λᵀ r + δ/2 ‖r‖² of the edge on `side`,
    /// r = x_u − x_d, with the neighbour's copies of `message` held: +λ on
    /// an upstream copy (an edge to a child), −λ on a downstream
    /// one, and δ/2 (z − neighbour's copy)² merged into the variable's
    /// quadratic term.
    pub fn add_coupling_terms(
        &self,
        h: &mut Horizon,
        side: Side,
        message: &Message,
        penalties: Penalties,
    ) {
        let sign = match side {
            Side::Upstream => -1.0,
            Side::Downstream(_) => 1.0,
        };
        let shared = message.shared.as_array();
        let duals = message.duals.as_array();
        for (q, idx) in self.coupling_indices(side).iter().enumerate() {
            let delta = penalties.of(Coupling::CLASSES[q]);
            for (step, &i) in idx.iter().enumerate() {
                add_quadratic(h, i, 0.5 * delta, shared[q][step]);
                h.linear[i] += sign * duals[q][step];
            }
        }
    }

    /// Adds the multipliers' linear terms of the edge on `side`, +λ on an
    /// upstream copy (an edge to a child), −λ on a downstream one
    /// (r = x_u − x_d), without ADMM's quadratic penalty.
    pub fn add_multiplier_terms(&self, h: &mut Horizon, side: Side, duals: &Coupling) {
        let sign = match side {
            Side::Upstream => -1.0,
            Side::Downstream(_) => 1.0,
        };
        let duals = duals.as_array();
        for (q, idx) in self.coupling_indices(side).iter().enumerate() {
            for (step, &i) in idx.iter().enumerate() {
                h.linear[i] += sign * duals[q][step];
            }
        }
    }

    /// Input `j` of step `step` in plan `z`.
    pub fn input_of(&self, z: &[f64], step: usize, j: usize) -> f64 {
        let (nx, nu, k) = (
            self.role.state_count(),
            self.role.input_count(),
            self.steps(),
        );
        z[k * nx + step * nu + j]
    }
}
