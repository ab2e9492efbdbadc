//! The network as the controllers model it (SPEC §3, §7): the one type
//! DecMPC, DMPC and CMPC read, built from a network in the paper's form
//! (every node a building, exactly as before) or from a graph (junctions,
//! pipes of many sizes, demand and flow substations with their forecasts).
//!
//! Every node but the source has a pipe from its parent (F, supply, and R,
//! return). A node's part of the prediction model follows its kind:
//!
//! | kind | states | its ṁ_U |
//! |---|---|---|
//! | building | T_F, T_S1, T_S2, T_b, T_S3, T_R | the valve's request (decided) |
//! | junction | T_F, T_R | 0 |
//! | draw (`demand`, `flow`) | T_F, T_R | its forecast, returned at T_F − ΔT or at its return temperature |
//! | source (a graph's) | T_R, the return reaching the producer; its supply temperature is T_HP | 0 |
//!
//! plus T_B for a leaf with a bypass. A graph's source is a node of its own
//! (it may feed several pipes); a paper network's root building plans the
//! producer, as in SPEC §3.3.

use std::sync::Arc;

use models::graph::{Consumer, DemandReturn, Graph};
use models::{Building, BuildingPipes, Network, Pipe, Producer, ProducerMode, Topology, Water};
use serde::{Deserialize, Serialize};

use crate::{ControllerError, Profile};

/// The network the controllers predict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlNetwork {
    /// The water (its friction factor unused, 0 for a graph of
    /// roughnesses: each building carries its exchanger's).
    pub water: Water,
    /// The producer.
    pub producer: Producer,
    /// The nodes; parents by index.
    pub nodes: Vec<ControlNode>,
    /// The temperature the pipes lose heat to \[K\], if not the ambient's
    /// (a graph's ground).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_k: Option<Profile>,
}

/// One node of the prediction model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlNode {
    /// Its name (the plant's).
    pub name: String,
    /// Its parent's index (none for the root).
    pub parent: Option<usize>,
    /// Its pipe F (supply) and R (return) from the parent; none for a
    /// graph's source.
    pub pipes: Option<NodePipes>,
    /// What it serves, if anything (a junction serves nothing).
    pub substation: Option<Substation>,
    /// Its bypass from supply to return (leaves only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bypass: Option<Pipe>,
}

/// A node's supply and return pipes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodePipes {
    /// F.
    pub supply: Pipe,
    /// R.
    pub ret: Pipe,
}

/// A node's substation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Substation {
    /// The paper's building (its `pipes.supply` and `pipes.ret` are the
    /// node's F and R), controlled through its valve.
    Building {
        /// The building.
        building: Box<Building>,
        /// The Darcy factor of its exchanger S2 (its flow limit).
        friction_factor: f64,
    },
    /// A heat demand, forecast perfectly: the scenario's profile.
    Demand {
        /// Its heat demand \[W\].
        heat_w: Arc<Profile>,
        /// How it returns its water.
        rule: DemandReturn,
        /// The most it draws [kg/s].
        max_flow_kg_s: f64,
    },
    /// A drawn flow returned at a given temperature.
    Flow {
        /// Its flow [kg/s].
        flow_kg_s: Arc<Profile>,
        /// Its return temperature \[K\].
        return_k: Arc<Profile>,
    },
}

/// What a node is in the prediction model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    /// A controlled building.
    Building,
    /// A pipe and its end, nothing drawn.
    Junction,
    /// A pipe and an uncontrolled substation drawing its forecast.
    Draw,
    /// A graph's source: no pipe; its supply temperature is the producer's.
    Source,
}

impl NodeKind {
    /// The states of a node of this kind in the prediction model, in
    /// order (without a leaf's bypass): the one list the subproblem, the
    /// measurement and the cold start read.
    pub fn states(self) -> &'static [MeasuredState] {
        match self {
            NodeKind::Building => &MeasuredState::BUILDING,
            NodeKind::Junction | NodeKind::Draw => &[MeasuredState::F, MeasuredState::R],
            NodeKind::Source => &[MeasuredState::R],
        }
    }
}

impl ControlNode {
    /// Its kind.
    pub fn kind(&self) -> NodeKind {
        match (&self.pipes, &self.substation) {
            (None, _) => NodeKind::Source,
            (Some(_), Some(Substation::Building { .. })) => NodeKind::Building,
            (Some(_), Some(_)) => NodeKind::Draw,
            (Some(_), None) => NodeKind::Junction,
        }
    }

    /// Its building, if it is one.
    pub fn building(&self) -> Option<&Building> {
        match &self.substation {
            Some(Substation::Building { building, .. }) => Some(building),
            _ => None,
        }
    }

    /// Its valve's ṁ_U^max (a building's), else 0 [kg/s].
    pub fn max_user_flow_kg_s(&self, water: &Water) -> f64 {
        match &self.substation {
            Some(Substation::Building {
                building,
                friction_factor,
            }) => models::hydraulics::max_flow_through_kg_s(
                water.density_kg_m3,
                *friction_factor,
                &building.pipes.exchanger,
                building.max_differential_pressure_pa,
            ),
            _ => 0.0,
        }
    }
}

impl From<Network> for ControlNetwork {
    /// A paper network: every node a building, the bypass at every leaf.
    fn from(network: Network) -> Self {
        let topology = network.topology().ok();
        let nodes = network
            .buildings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let leaf = topology.as_ref().is_some_and(|t| t.is_leaf(i));
                ControlNode {
                    name: b.name.clone(),
                    parent: topology.as_ref().and_then(|t| t.parent(i)),
                    pipes: Some(NodePipes {
                        supply: b.pipes.supply,
                        ret: b.pipes.ret,
                    }),
                    substation: Some(Substation::Building {
                        building: Box::new(b.clone()),
                        friction_factor: network.water.friction_factor,
                    }),
                    bypass: leaf.then(|| *network.bypass_of(i)),
                }
            })
            .collect();
        ControlNetwork {
            water: network.water,
            producer: network.producer,
            nodes,
            ground_k: None,
        }
    }
}

/// What a scenario says a demand or flow substation draws.
#[derive(Debug, Clone, PartialEq)]
pub enum DrawForecast {
    /// A demand's heat \[W\], and its return rule if the scenario sets one
    /// (else the network's).
    Demand(Arc<Profile>, Option<DemandReturn>),
    /// A flow [kg/s] and its return temperature \[K\].
    Flow(Arc<Profile>, Arc<Profile>),
}

/// A pipe side of a graph as the paper's pipe: its loss coefficient per
/// length U' as the surface coefficient h = U' / (π D). The wall's heat
/// capacity is not part of the prediction model.
fn paper_pipe(side: &models::graph::PipeSide) -> Pipe {
    let d = side.diameter_m;
    Pipe {
        length_m: side.length_m,
        diameter_m: d,
        heat_transfer_w_m2_k: side.heat_loss.per_length_w_m_k(d) / (std::f64::consts::PI * d),
    }
}

impl ControlNetwork {
    /// A graph with what its demand and flow substations draw (`draws`, by
    /// node name) and the pipes' ground temperature \[K\] (`None`: the
    /// ambient). Errors name the node: a bypass anywhere but at a leaf, a
    /// substation at the source, a draw without a forecast.
    pub fn from_graph(
        graph: &Graph,
        draws: &[(String, DrawForecast)],
        ground_k: Option<Profile>,
    ) -> Result<Self, ControllerError> {
        graph.validate()?;
        let topology = graph.topology()?;
        let f = match graph.friction {
            models::graph::Friction::Factor(f) => f,
            // Unused (each building carries its exchanger's factor).
            models::graph::Friction::Roughness(_) => 0.0,
        };
        // A source that feeds one pipe is left out: that pipe's node is the
        // root and plans T_HP itself, as a paper network's first building
        // does (a source of its own, without cost or curvature, makes the
        // coupled step's pivot singular where the elimination starts from
        // it: on a street fed from one end the rounds diverged).
        let source = graph.source_index();
        let kept: Vec<usize> = (0..graph.nodes.len())
            .filter(|&i| i != source || topology.children(source).len() != 1)
            .collect();
        let index_of = |i: usize| kept.iter().position(|&k| k == i);
        let mut nodes = Vec::with_capacity(kept.len());
        for &i in &kept {
            let node = &graph.nodes[i];
            let invalid = |what: &str, expected: &str| {
                ControllerError::invalid(format!("nodes.{}.{what}", node.name), "set", expected)
            };
            if node.bypass.is_some() && !topology.is_leaf(i) {
                return Err(invalid(
                    "bypass",
                    "a bypass at a leaf only (the controllers' model has none elsewhere)",
                ));
            }
            let pipes = node.pipe.map(|p| NodePipes {
                supply: paper_pipe(&p.supply),
                ret: paper_pipe(&p.ret),
            });
            let substation = match (&node.consumer, pipes) {
                (None, _) => None,
                (Some(_), None) => return Err(invalid(
                    "substations",
                    "no substation at the source (the controllers feed substations through pipes)",
                )),
                (Some(Consumer::Building(b)), Some(pipes)) => Some(Substation::Building {
                    building: Box::new(Building {
                        name: node.name.clone(),
                        pipes: BuildingPipes {
                            supply: pipes.supply,
                            service_supply: b.service_supply,
                            exchanger: b.exchanger,
                            service_return: b.service_return,
                            ret: pipes.ret,
                        },
                        heat_capacity_j_k: b.heat_capacity_j_k,
                        envelope_area_m2: b.envelope_area_m2,
                        envelope_coefficient_w_m2_k: b.envelope_coefficient_w_m2_k,
                        max_differential_pressure_pa: b.max_differential_pressure_pa,
                        parent: None,
                        bypass: None,
                        position_m: node.position_m,
                    }),
                    friction_factor: b.friction_factor,
                }),
                (Some(consumer), Some(_)) => {
                    let forecast = draws
                        .iter()
                        .find(|(name, _)| *name == node.name)
                        .map(|(_, d)| d)
                        .ok_or_else(|| {
                            invalid(
                                "substations",
                                "a forecast of what it draws (the scenario's consumers)",
                            )
                        })?;
                    Some(match (consumer, forecast) {
                        (Consumer::Demand(d), DrawForecast::Demand(heat, rule)) => {
                            Substation::Demand {
                                heat_w: Arc::clone(heat),
                                rule: rule.unwrap_or(d.rule),
                                max_flow_kg_s: d.max_flow_kg_s,
                            }
                        }
                        (Consumer::Flow, DrawForecast::Flow(flow, ret)) => Substation::Flow {
                            flow_kg_s: Arc::clone(flow),
                            return_k: Arc::clone(ret),
                        },
                        _ => {
                            return Err(invalid(
                                "substations",
                                "a forecast of the substation's own kind",
                            ))
                        }
                    })
                }
            };
            nodes.push(ControlNode {
                name: node.name.clone(),
                parent: topology.parent(i).and_then(index_of),
                pipes,
                substation,
                bypass: node.bypass,
            });
        }
        Ok(ControlNetwork {
            water: Water {
                density_kg_m3: graph.water.density_kg_m3,
                specific_heat_j_kg_k: graph.water.specific_heat_j_kg_k,
                friction_factor: f,
            },
            producer: graph.producer,
            nodes,
            ground_k,
        })
    }

    /// Number of nodes (the agents of DMPC).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The controlled buildings' nodes, in node order (the order of the
    /// set-points and of the decision's valve requests).
    pub fn building_nodes(&self) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&i| self.nodes[i].kind() == NodeKind::Building)
            .collect()
    }

    /// Who feeds whom.
    pub fn topology(&self) -> Result<Topology, ControllerError> {
        let parents: Vec<Option<usize>> = self.nodes.iter().map(|n| n.parent).collect();
        Ok(Topology::from_parents(&parents)?)
    }

    /// Whether the pump follows the network (`demand` mode): the
    /// producer's flow is then what the substations draw, not a set-point
    /// with a rate limit.
    pub fn pump_follows(&self) -> bool {
        self.producer.mode == ProducerMode::Demand
    }

    /// Checks the network: a tree whose root alone has no pipe, at least
    /// one building, every value in its plausible range (errors name the
    /// field, as `nodes.<name>.…`).
    pub fn validate(&self) -> Result<(), ControllerError> {
        use models::{check_param, ParamKind};
        check_param(
            "water.density_kg_m3",
            self.water.density_kg_m3,
            ParamKind::Density,
        )?;
        check_param(
            "water.specific_heat_j_kg_k",
            self.water.specific_heat_j_kg_k,
            ParamKind::SpecificHeat,
        )?;
        let p = &self.producer;
        check_param(
            "producer.max_flow_kg_s",
            p.max_flow_kg_s,
            ParamKind::ProducerMaxFlow,
        )?;
        for (field, t) in [
            ("producer.min_supply_temp_k", p.min_supply_temp_k),
            ("producer.max_supply_temp_k", p.max_supply_temp_k),
        ] {
            check_param(field, t, ParamKind::Temperature)?;
        }
        if p.min_supply_temp_k > p.max_supply_temp_k {
            return Err(ControllerError::invalid(
                "producer.max_supply_temp_k",
                p.max_supply_temp_k,
                "a value not below producer.min_supply_temp_k",
            ));
        }
        for node in &self.nodes {
            let at = format!("nodes.{}", node.name);
            if let Some(pipes) = &node.pipes {
                pipes.supply.validate(&format!("{at}.pipe.supply"))?;
                pipes.ret.validate(&format!("{at}.pipe.return"))?;
            }
            if let Some(pipe) = &node.bypass {
                pipe.validate(&format!("{at}.bypass"))?;
            }
            match &node.substation {
                Some(Substation::Building {
                    building,
                    friction_factor,
                }) => {
                    building.validate(&at)?;
                    check_param(
                        &format!("{at}.friction_factor"),
                        *friction_factor,
                        ParamKind::FrictionFactor,
                    )?;
                }
                Some(Substation::Demand { max_flow_kg_s, .. }) => {
                    crate::error::positive(&format!("{at}.max_flow_kg_s"), *max_flow_kg_s)?;
                }
                Some(Substation::Flow { .. }) | None => {}
            }
        }
        let topology = self.topology()?;
        for (i, node) in self.nodes.iter().enumerate() {
            let root = topology.parent(i).is_none();
            if node.pipes.is_none() && !root {
                return Err(ControllerError::invalid(
                    format!("nodes.{}.pipes", node.name),
                    "none",
                    "a pipe at every node but a graph's source",
                ));
            }
            if node.bypass.is_some() && !topology.is_leaf(i) {
                return Err(ControllerError::invalid(
                    format!("nodes.{}.bypass", node.name),
                    "set",
                    "a bypass at a leaf only",
                ));
            }
        }
        if self.building_nodes().is_empty() {
            return Err(ControllerError::invalid(
                "nodes",
                "no building",
                "at least one building substation for the controllers to control",
            ));
        }
        Ok(())
    }

    /// The plant temperatures a measurement holds, in order: every node's
    /// states (F, S1, S2, b, S3, R of a building; F, R of another node;
    /// R for a source: the producer's return), then the bypasses of the leaves in leaf order,
    /// then the producer's supply temperature. As (node, state) pairs.
    pub fn measured(&self) -> Result<Vec<(usize, MeasuredState)>, ControllerError> {
        let topology = self.topology()?;
        let mut out = Vec::new();
        for (i, node) in self.nodes.iter().enumerate() {
            out.extend(node.kind().states().iter().map(|s| (i, *s)));
        }
        for &leaf in topology.leaves() {
            if self.nodes[leaf].bypass.is_some() {
                out.push((leaf, MeasuredState::Bypass));
            }
        }
        out.push((topology.root(), MeasuredState::Producer));
        Ok(out)
    }
}

/// A measured plant temperature of a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasuredState {
    /// Its supply pipe F.
    F,
    /// Its hot service pipe S1.
    S1,
    /// Its exchanger S2.
    S2,
    /// Its thermal mass.
    Building,
    /// Its cold service pipe S3.
    S3,
    /// Its return pipe R.
    R,
    /// Its bypass.
    Bypass,
    /// The producer's supply temperature.
    Producer,
}

impl MeasuredState {
    /// A building's, in order.
    pub const BUILDING: [MeasuredState; 6] = [
        MeasuredState::F,
        MeasuredState::S1,
        MeasuredState::S2,
        MeasuredState::Building,
        MeasuredState::S3,
        MeasuredState::R,
    ];
}
