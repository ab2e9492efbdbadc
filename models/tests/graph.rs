//! Graph networks (SPEC §7.1–7.3): the file form and its errors, the paper's
//! networks as graphs, and the physics of junctions and substations over
//! random graphs: mass balance at every node, the energy balance, the
//! demand-driven producer, pressure drops.

mod common;

use approx::assert_relative_eq;
use common::{max_diff, paper_network, scenario_path};
use models::graph::{
    BuildingSubstation, Consumer, DemandReturn, DemandSubstation, Fluid, Friction, HeatLoss, Node,
    NodePipe, PipeSide, Wall,
};
use models::{AnyNetwork, Graph, Inputs, Network, Pipe, Plant, ProducerMode, Stepper};
use proptest::prelude::*;

const WATER: Fluid = Fluid {
    density_kg_m3: 995.6,
    specific_heat_j_kg_k: 4184.0,
    kinematic_viscosity_m2_s: 0.45e-6,
};

fn pipe(length_m: f64, diameter_m: f64) -> NodePipe {
    let side = PipeSide {
        length_m,
        diameter_m,
        heat_loss: HeatLoss::Insulation {
            thickness_m: 0.045,
            conductivity_w_m_k: 0.035,
        },
    };
    NodePipe {
        supply: side,
        ret: side,
        wall: None,
        friction: None,
        model: None,
    }
}

fn node(name: &str, parent: Option<&str>, pipe: Option<NodePipe>) -> Node {
    Node {
        name: name.to_owned(),
        parent: parent.map(str::to_owned),
        position_m: None,
        pipe,
        consumer: None,
        bypass: None,
    }
}

fn demand(rule: DemandReturn) -> Consumer {
    Consumer::Demand(DemandSubstation {
        rule,
        max_flow_kg_s: 0.5,
    })
}

fn paper_building() -> BuildingSubstation {
    let b = &paper_network().buildings[0];
    BuildingSubstation {
        service_supply: b.pipes.service_supply,
        exchanger: b.pipes.exchanger,
        service_return: b.pipes.service_return,
        heat_capacity_j_k: b.heat_capacity_j_k,
        envelope_area_m2: b.envelope_area_m2,
        envelope_coefficient_w_m2_k: b.envelope_coefficient_w_m2_k,
        max_differential_pressure_pa: b.max_differential_pressure_pa,
        friction_factor: 0.025,
    }
}

/// A source `S` feeding a junction `J` with two demand substations `D1`
/// (fixed ΔT) and `D2`, in the demand mode.
fn small_graph() -> Graph {
    let mut d1 = node("D1", Some("J"), Some(pipe(12.0, 0.02)));
    d1.consumer = Some(demand(DemandReturn::DeltaT(30.0)));
    let mut d2 = node("D2", Some("J"), Some(pipe(12.0, 0.02)));
    d2.consumer = Some(demand(DemandReturn::DeltaT(30.0)));
    Graph {
        water: WATER,
        friction: Friction::Roughness(5e-5),
        pipe_model: Default::default(),
        producer: models::Producer {
            mode: ProducerMode::Demand,
            max_flow_kg_s: 10.0,
            min_supply_temp_k: 303.15,
            max_supply_temp_k: 363.15,
            reactive: models::graph::default_reactive(10.0),
        },
        pump_efficiency: 0.7,
        source: "S".to_owned(),
        nodes: vec![
            node("S", None, None),
            node("J", Some("S"), Some(pipe(36.0, 0.05))),
            d1,
            d2,
        ],
    }
}

fn inputs_for(plant: &Plant, sets: &[f64]) -> Inputs {
    Inputs {
        ambient_temp_k: 268.15,
        ground_temp_k: 285.15,
        supply_temp_set_k: 343.15,
        producer_flow_set_kg_s: 5.0,
        consumer_sets: sets.to_vec(),
        return_temps_k: vec![303.15; plant.consumers().len()],
        bypass_flow_sets_kg_s: vec![0.0; plant.layout().bypass_count()],
    }
}

#[test]
fn a_graph_file_round_trips_and_its_errors_name_the_node_and_field() {
    let graph = small_graph();
    graph.validate().expect("valid");
    let json = graph.to_json();
    let back = Graph::from_json(&json).expect("reads back");
    assert_eq!(back, graph);
    assert!(matches!(
        AnyNetwork::from_json(&json).expect("reads"),
        AnyNetwork::Graph(_)
    ));
    let err = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&json).expect("json");
        edit(&mut v);
        Graph::from_json(&v.to_string())
            .expect_err("refused")
            .to_string()
    };
    let e = err(&|v| v["nodes"][1]["pipe"]["length_m"] = (-3.0).into());
    assert!(e.contains("nodes[1] (J).pipe.length_m = -3"), "{e}");
    let e = err(&|v| v["nodes"][1]["parent"] = "D2".into());
    assert!(e.contains("loop"), "{e}");
    let e = err(&|v| v["nodes"][2]["parent"] = "X".into());
    assert!(e.contains("nodes[2] (D1).parent = \"X\""), "{e}");
    let e = err(&|v| {
        v["nodes"][1]
            .as_object_mut()
            .expect("object")
            .remove("parent");
    });
    assert!(e.contains("second root"), "{e}");
    let e = err(&|v| v["nodes"][2]["pipe"]["heat_loss"]["u_w_m_k"] = 0.2.into());
    assert!(e.contains("exactly one of"), "{e}");
    let e = err(&|v| v["nodes"][2]["substations"][0]["return_temp_k"] = 313.15.into());
    assert!(e.contains("nodes[2] (D1).substations[0]"), "{e}");
    let e = err(&|v| v["producer"]["mode"] = "setpoint".into());
    assert!(
        e.contains("producer.mode") && e.contains("no bypass"),
        "{e}"
    );
    let e = err(&|v| v["nodes"][3]["substations"] = serde_json::json!([]));
    assert!(
        e.contains("nodes[3] (D2).substations") && e.contains("ends the network"),
        "{e}"
    );
    // A second node of a name is named with the first one's place.
    let e = err(&|v| v["nodes"][3]["name"] = "D1".into());
    assert!(
        e.contains("nodes[3].name = \"D1\"") && e.contains("(nodes[2] has it)"),
        "{e}"
    );
}

#[test]
fn a_line_written_as_a_graph_loads_as_the_line() {
    let line = Network::from_file(&scenario_path("networks/line-10.json")).expect("line-10");
    let graph = Graph::from(&line);
    let json = graph.to_json();
    assert!(json.contains("\"nodes\""));
    match AnyNetwork::from_json(&json).expect("reads") {
        AnyNetwork::Paper(back) => assert_eq!(back, line),
        AnyNetwork::Graph(_) => panic!("a line of buildings has the paper's form"),
    }
    // Its plant is the paper's, bit for bit.
    let (a, b) = (
        Plant::new(line.clone()).expect("plant"),
        Plant::of_graph(graph, false).expect("plant"),
    );
    let u = Inputs {
        ambient_temp_k: 268.15,
        ground_temp_k: 280.0,
        supply_temp_set_k: 343.15,
        producer_flow_set_kg_s: 40.0,
        consumer_sets: (0..10).map(|i| f64::from(i) * 0.9).collect(),
        return_temps_k: vec![0.0; 10],
        bypass_flow_sets_kg_s: vec![0.0],
    };
    let mut xa = a.uniform_state(323.15, 289.15);
    let mut xb = xa.clone();
    let (mut sa, mut sb) = (Stepper::new(), Stepper::new());
    for _ in 0..3 {
        sa.step(&a, &mut xa, &u, 900.0).expect("step");
        sb.step(&b, &mut xb, &u, 900.0).expect("step");
    }
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&xa), bits(&xb));
}

#[test]
fn demand_substations_draw_their_heat_at_their_delta_t_or_return() {
    let mut graph = small_graph();
    graph.nodes[3].consumer = Some(demand(DemandReturn::Fixed(313.15)));
    let plant = Plant::of_graph(graph, true).expect("plant");
    let cp = WATER.specific_heat_j_kg_k;
    let mut x = plant.uniform_state(343.15, 293.15);
    let u = inputs_for(&plant, &[19_347.0, 10_000.0]);
    let f = plant.flows(&x, &u);
    assert_relative_eq!(f.user_kg_s[2], 19_347.0 / (cp * 30.0), max_relative = 1e-14);
    assert_relative_eq!(f.user_kg_s[3], 10_000.0 / (cp * 30.0), max_relative = 1e-14);
    // Demand mode: the producer pumps what the substations draw.
    assert_relative_eq!(
        f.producer_kg_s,
        f.user_kg_s[2] + f.user_kg_s[3],
        max_relative = 1e-14
    );
    let q = plant.quantities(&x, &u);
    assert_relative_eq!(q.consumer_heat_w[2], 19_347.0, max_relative = 1e-12);
    assert_relative_eq!(q.consumer_heat_w[3], 10_000.0, max_relative = 1e-12);
    assert_eq!(q.unmet_heat_w[2], 0.0);
    // Below 5 K of spread the fixed-return substation opens fully.
    let d2 = plant.layout().node(3).supply.expect("a pipe");
    x[d2.outlet()] = 316.0;
    assert_eq!(plant.flows(&x, &u).user_kg_s[3], 0.5);
    // A demand beyond the flow limit is partly unmet.
    let u = inputs_for(&plant, &[200_000.0, 0.0]);
    let q = plant.quantities(&x, &u);
    assert_eq!(q.flows.user_kg_s[2], 0.5);
    assert_relative_eq!(
        q.unmet_heat_w[2],
        200_000.0 - 0.5 * cp * 30.0,
        max_relative = 1e-12
    );
}

#[test]
fn a_capped_demand_producer_starves_the_far_end_in_preorder() {
    let mut graph = small_graph();
    graph.producer.max_flow_kg_s = 0.2;
    let plant = Plant::of_graph(graph, true).expect("plant");
    let x = plant.uniform_state(343.15, 293.15);
    let u = inputs_for(&plant, &[19_347.0, 19_347.0]);
    let f = plant.flows(&x, &u);
    let full = 19_347.0 / (WATER.specific_heat_j_kg_k * 30.0);
    assert_eq!(f.producer_kg_s, 0.2);
    assert_relative_eq!(f.user_kg_s[2], full, max_relative = 1e-14);
    assert_relative_eq!(f.user_kg_s[3], 0.2 - full, max_relative = 1e-12);
}

#[test]
fn pressure_drops_add_along_the_path_and_drive_the_pump() {
    let plant = Plant::of_graph(small_graph(), true).expect("plant");
    let x = plant.uniform_state(343.15, 293.15);
    let u = inputs_for(&plant, &[19_347.0, 5_000.0]);
    let q = plant.quantities(&x, &u);
    let g = plant.graph();
    let dp = |i: usize, m: f64| {
        models::graph::pressure_drop_pa(
            &WATER,
            g.friction,
            &g.nodes[i].pipe.expect("pipe").supply,
            m,
        )
    };
    let main = dp(1, q.flows.producer_kg_s);
    let first = dp(2, q.flows.user_kg_s[2]);
    assert_relative_eq!(q.pipe_dp_pa[1][0], main, max_relative = 1e-14);
    assert_relative_eq!(q.critical_dp_pa, 2.0 * (main + first), max_relative = 1e-12);
    assert_relative_eq!(
        q.pump_power_w,
        q.flows.producer_kg_s * q.critical_dp_pa / (995.6 * 0.7),
        max_relative = 1e-12
    );
    assert!(q.critical_temp_k < 343.15 + 1e-9);
}

#[test]
fn temperature_dependent_flows_take_sub_steps_that_halving_barely_changes() {
    let mut graph = small_graph();
    graph.nodes[2].consumer = Some(demand(DemandReturn::Fixed(313.15)));
    graph.nodes[3].consumer = Some(demand(DemandReturn::Fixed(313.15)));
    let plant = Plant::of_graph(graph, true).expect("plant");
    assert!(plant.flows_depend_on_temperature());
    let x0 = plant.uniform_state(320.0, 293.15);
    let u = inputs_for(&plant, &[15_000.0, 8_000.0]);
    let mut coarse = x0.clone();
    Stepper::new()
        .step(&plant, &mut coarse, &u, 900.0)
        .expect("step");
    // The same step as 1800 steps of 0.5 s: sub-steps of 0.5 s.
    let mut fine = x0;
    let mut stepper = Stepper::new();
    for _ in 0..1800 {
        stepper.step(&plant, &mut fine, &u, 0.5).expect("step");
    }
    let diff = max_diff(&coarse, &fine);
    assert!(diff < 0.01, "sub-steps of 60 s vs 0.5 s differ by {diff} K");
}

/// A random graph: a source, then nodes each fed by an earlier one; every
/// leaf gets a substation (building, demand, flow or bypass), some inner
/// nodes too; pipes of random sizes, loss forms, walls and friction.
fn random_graph(picks: &[(f64, f64, f64)], with_bypass: bool) -> Graph {
    let n = picks.len();
    let names: Vec<String> = (0..n).map(|i| format!("N{i}")).collect();
    let mut nodes = vec![node("S", None, None)];
    for (i, &(a, b, c)) in picks.iter().enumerate() {
        let parent = if i == 0 {
            "S".to_owned()
        } else {
            names[(a * i as f64) as usize].clone()
        };
        let mut p = pipe(5.0 + 100.0 * b, 0.02 + 0.3 * c);
        p.ret.heat_loss = match i % 4 {
            0 => HeatLoss::PerLength(0.1 + b),
            1 => HeatLoss::Resistance(2.0 + 10.0 * c),
            2 => HeatLoss::Surface(1.5),
            _ => p.supply.heat_loss,
        };
        if i % 3 == 0 {
            p.wall = Some(Wall {
                thickness_m: 0.004,
                density_kg_m3: 7850.0,
                specific_heat_j_kg_k: 480.0,
            });
        }
        if i % 5 == 1 {
            p.friction = Some(Friction::Factor(0.03));
        }
        nodes.push(node(&names[i], Some(&parent), Some(p)));
    }
    let is_parent = |i: usize| {
        nodes
            .iter()
            .any(|m| m.parent.as_deref() == Some(names[i].as_str()))
    };
    let leaf: Vec<bool> = (0..n).map(|i| !is_parent(i)).collect();
    for i in 0..n {
        let kind = (picks[i].2 * 4.0) as usize;
        let node = &mut nodes[i + 1];
        if leaf[i] || kind == 0 {
            node.consumer = Some(match kind {
                0 | 4 => Consumer::Building(paper_building()),
                1 => demand(DemandReturn::DeltaT(10.0 + 20.0 * picks[i].1)),
                2 => demand(DemandReturn::Fixed(313.15)),
                _ => Consumer::Flow,
            });
        }
        if (leaf[i] && i % 2 == 0) || (with_bypass && i == n - 1) {
            node.bypass = Some(Pipe {
                length_m: 3.0,
                diameter_m: 0.05,
                heat_transfer_w_m2_k: 1.0,
            });
        }
    }
    let has_bypass = nodes.iter().any(|n| n.bypass.is_some());
    Graph {
        water: WATER,
        friction: Friction::Roughness(5e-5),
        pipe_model: Default::default(),
        producer: models::Producer {
            mode: if has_bypass {
                ProducerMode::Setpoint
            } else {
                ProducerMode::Demand
            },
            max_flow_kg_s: 20.0,
            min_supply_temp_k: 303.15,
            max_supply_temp_k: 363.15,
            reactive: models::graph::default_reactive(20.0),
        },
        pump_efficiency: 0.7,
        source: "S".to_owned(),
        nodes,
    }
}

/// Inputs for a random graph: a demand substation asks 20 kW times its
/// `sets`, the others draw `flow_kg_s` times theirs.
fn random_inputs(plant: &Plant, sets: &[f64], flow_kg_s: f64, producer_kg_s: f64) -> Inputs {
    let g = plant.graph();
    let consumers = plant.consumers();
    Inputs {
        ambient_temp_k: 268.15,
        ground_temp_k: 283.15,
        supply_temp_set_k: 343.15,
        producer_flow_set_kg_s: producer_kg_s,
        consumer_sets: consumers
            .iter()
            .enumerate()
            .map(|(k, &i)| match g.nodes[i].consumer {
                Some(Consumer::Demand(_)) => 20_000.0 * sets[k],
                _ => flow_kg_s * sets[k],
            })
            .collect(),
        return_temps_k: vec![308.15; consumers.len()],
        bypass_flow_sets_kg_s: vec![0.3; plant.layout().bypass_count()],
    }
}

/// The random graphs' seed: the same graphs on every run, so that a CI
/// run does not fail by the draw (as the sparse stepper's property test
/// once did): 96 graphs drawn once.
const SEED: u64 = 20_261_224;

proptest! {
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(SEED),
        ..ProptestConfig::with_cases(64)
    })]

    /// At every node what enters leaves (ṁ of the pipe = the consumer's +
    /// the bypass's + the children's, on supply and return), no flow is
    /// negative, and the stored heat changes at source heat − delivered −
    /// losses, over random graphs with every substation kind.
    #[test]
    fn mass_and_energy_balance_on_random_graphs(
        picks in proptest::collection::vec((0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64), 2..14),
        sets in proptest::collection::vec(0.0..1.0f64, 14),
        temps in proptest::collection::vec(300.0..360.0f64, 200),
        with_bypass in any::<bool>(),
        producer in 0.0..25.0f64,
    ) {
        let graph = random_graph(&picks, with_bypass);
        graph.validate().expect("a valid random graph");
        let plant = Plant::of_graph(graph, true).expect("plant");
        let g = plant.graph();
        let u = random_inputs(&plant, &sets, 3.0, producer);
        let x: Vec<f64> = temps[..plant.layout().len()].to_vec();
        let f = plant.flows(&x, &u);
        let t = plant.topology();
        let bypass_nodes = plant.bypass_nodes();
        for i in 0..g.nodes.len() {
            if i == g.source_index() {
                continue;
            }
            let by = bypass_nodes.iter().position(|&b| b == i).map_or(0.0, |j| f.bypass_kg_s[j]);
            let children_s: f64 = t.children(i).iter().map(|&c| f.supply_kg_s[c]).sum();
            let children_r: f64 = t.children(i).iter().map(|&c| f.return_kg_s[c]).sum();
            prop_assert!((f.supply_kg_s[i] - (f.user_kg_s[i] + by + children_s)).abs() < 1e-9, "node {i}: {f:?}");
            prop_assert!((f.return_kg_s[i] - (f.user_kg_s[i] + by + children_r)).abs() < 1e-9);
            prop_assert!(f.supply_kg_s[i] >= 0.0 && f.user_kg_s[i] >= 0.0);
        }
        let root_sum: f64 = t.children(g.source_index()).iter().map(|&c| f.supply_kg_s[c]).sum();
        prop_assert!((root_sum - f.producer_kg_s).abs() < 1e-9);

        // Energy: Σ C dT/dt over the pipes = Q_HP − Σ Q − Q_loss.
        let mut dx = vec![0.0; x.len()];
        plant.derivatives(&x, &u, &f, &mut dx);
        let dx_stored: Vec<f64> = dx.iter().zip(&x).map(|(d, xi)| xi + d).collect();
        let rate = plant.stored_heat_j(&dx_stored) - plant.stored_heat_j(&x);
        let q = plant.quantities(&x, &u);
        let delivered: f64 = q.consumer_heat_w.iter().sum();
        let balance = q.producer_heat_w - delivered - q.loss_w;
        prop_assert!(
            (rate - balance).abs() <= 1e-7 * q.producer_heat_w.abs().max(1e4),
            "stored rate {rate} vs balance {balance}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(SEED),
        ..ProptestConfig::with_cases(32)
    })]

    /// Random graphs whose pipes mix the models (one volume, three cells,
    /// plug flow): over a step of random length the heat stored in the
    /// pipes (parcels and walls) changes by source − delivered − losses to
    /// round-off, and a rerun gives the same state bit for bit.
    #[test]
    fn plug_flow_keeps_the_energy_balance_on_random_graphs(
        picks in proptest::collection::vec((0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64), 2..10),
        sets in proptest::collection::vec(0.0..1.0f64, 10),
        step_s in 1.0..3600.0f64,
    ) {
        let mut graph = random_graph(&picks, false);
        for (i, node) in graph.nodes.iter_mut().enumerate() {
            if let Some(pipe) = &mut node.pipe {
                pipe.model = Some(match i % 3 {
                    0 => models::graph::PipeModel::default(),
                    1 => models::graph::PipeModel::Volumes { cells: models::graph::Cells::Count(3) },
                    _ => models::graph::PipeModel::PlugFlow,
                });
            }
        }
        let plant = Plant::of_graph(graph, true).expect("plant");
        let u = random_inputs(&plant, &sets, 0.5, 4.0);
        let mut x = vec![320.0; plant.layout().len()];
        x[plant.layout().ode_len()..].fill(0.0);
        let mut again = x.clone();
        for _ in 0..3 {
            let before = plant.stored_heat_j(&x);
            let e = plant.sweep(&mut x, &u, step_s).expect("a step");
            let change = plant.stored_heat_j(&x) - before;
            let balance = e.source_j - e.delivered_j - e.loss_j;
            prop_assert!(
                (change - balance).abs() <= 1e-9 * (e.source_j.abs() + e.delivered_j.abs() + e.loss_j.abs()).max(1e6),
                "stored {} J vs balance {} J", change, balance
            );
        }
        let mut stepper = Stepper::new();
        for _ in 0..3 {
            stepper.step(&plant, &mut again, &u, step_s).expect("a step");
        }
        prop_assert!(x.iter().zip(&again).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
