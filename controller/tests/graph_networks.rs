//! The controllers' model of a graph network (SPEC §7, issue 28): a graph's
//! source is a node of its own, and a paper network given as a graph is
//! planned as the paper network is; what the model refuses is named.

use std::sync::Arc;

use controller::{
    Cmpc, ControlNetwork, Controller, Decision, DmpcTuning, DrawForecast, Measurement, NodeKind,
    Profile,
};
use models::graph::{Consumer, DemandReturn, DemandSubstation};
use models::{celsius_to_kelvin as k, Graph};

mod common;
use common::paper_network;

/// Supply pipes and service pipes at 50 °C, buildings at 16 °C, returns
/// and the bypass at 30 °C, in `network`'s measurement order.
fn measurement(network: &ControlNetwork) -> Measurement {
    let temps_k = network
        .measured()
        .expect("a tree")
        .iter()
        .map(|(_, state)| {
            use controller::MeasuredState as M;
            k(match state {
                M::F | M::S1 | M::S2 | M::S3 | M::Producer => 50.0,
                M::Building => 16.0,
                M::R | M::Bypass => 30.0,
            })
        })
        .collect();
    Measurement {
        time_s: 0.0,
        temps_k,
        supply_temp_k: k(50.0),
        producer_flow_kg_s: 15.0,
        user_flows_kg_s: vec![0.0; network.building_nodes().len()],
        bypass_flows_kg_s: vec![0.0],
    }
}

fn cmpc_decision(network: ControlNetwork) -> Decision {
    let m = measurement(&network);
    let n = network.building_nodes().len();
    let mut cmpc = Cmpc::new(
        network,
        900.0,
        Profile::constant(k(-5.0)),
        vec![Profile::constant(k(18.0)); n],
        DmpcTuning::default(),
        (k(50.0), 15.0),
    )
    .expect("a controller");
    cmpc.decide(&m).expect("a decision")
}

#[test]
fn a_paper_network_as_a_graph_is_planned_as_the_paper_network() {
    let network = paper_network();
    // HP feeds one pipe: it is left out, and A plans T_HP as the paper's
    // first building does.
    let as_graph =
        ControlNetwork::from_graph(&Graph::from(&network), &[], None).expect("a graph network");
    assert_eq!(as_graph.nodes.len(), 3);
    assert_eq!(as_graph.building_nodes(), vec![0, 1, 2]);
    let paper = cmpc_decision(network.into());
    let graph = cmpc_decision(as_graph);
    assert!(
        (paper.supply_temp_set_k - graph.supply_temp_set_k).abs() < 1e-6,
        "T_HP {} against {}",
        paper.supply_temp_set_k,
        graph.supply_temp_set_k
    );
    for (p, g) in paper
        .flow_requests_kg_s
        .iter()
        .zip(&graph.flow_requests_kg_s)
    {
        assert!((p - g).abs() < 1e-6, "a valve request {p} against {g}");
    }
}

#[test]
fn a_source_feeding_two_pipes_is_a_node_of_its_own() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/networks/destest-16-buildings.json"
    );
    let graph = match models::AnyNetwork::from_file(path.as_ref()).expect("DESTEST") {
        models::AnyNetwork::Graph(g) => g,
        models::AnyNetwork::Paper(_) => panic!("DESTEST is a graph"),
    };
    let network = ControlNetwork::from_graph(&graph, &[], None).expect("a network");
    let kinds: Vec<NodeKind> = network.nodes.iter().map(|n| n.kind()).collect();
    let count = |k: NodeKind| kinds.iter().filter(|&&x| x == k).count();
    assert_eq!(
        (
            count(NodeKind::Source),
            count(NodeKind::Junction),
            count(NodeKind::Building)
        ),
        (1, 8, 16)
    );
    let source = kinds
        .iter()
        .position(|&k| k == NodeKind::Source)
        .expect("i");
    assert_eq!(network.nodes[source].name, "i");
    assert_eq!(network.nodes[source].parent, None);
    // Its one state, the return reaching the producer, is measured.
    let measured = network.measured().expect("a tree");
    assert!(measured.contains(&(source, controller::MeasuredState::R)));
    let decision = cmpc_decision(network);
    assert_eq!(decision.flow_requests_kg_s.len(), 16);
    assert!(decision.flow_requests_kg_s.iter().all(|m| *m > 0.0));
}

#[test]
fn what_the_model_cannot_hold_is_refused_naming_the_node() {
    let mut graph = Graph::from(&paper_network());
    // A bypass at a node with a child.
    graph.nodes[0].bypass = graph.nodes[2].bypass;
    let err = ControlNetwork::from_graph(&graph, &[], None).expect_err("refused");
    assert!(err.to_string().contains("nodes.A.bypass"), "{err}");

    // A demand substation the scenario gives no forecast.
    let mut graph = Graph::from(&paper_network());
    graph.nodes[1].consumer = Some(Consumer::Demand(DemandSubstation {
        rule: DemandReturn::DeltaT(20.0),
        max_flow_kg_s: 1.0,
    }));
    let err = ControlNetwork::from_graph(&graph, &[], None).expect_err("refused");
    assert!(
        err.to_string().contains("nodes.B.substations") && err.to_string().contains("forecast"),
        "{err}"
    );
    // With one, B draws it: a draw node, and two buildings left.
    let heat = Arc::new(Profile::constant(20e3));
    let network = ControlNetwork::from_graph(
        &graph,
        &[("B".to_owned(), DrawForecast::Demand(heat, None))],
        None,
    )
    .expect("a network");
    assert_eq!(network.nodes[1].kind(), NodeKind::Draw);
    assert_eq!(network.building_nodes(), vec![0, 2]);
}
