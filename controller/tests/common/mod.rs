//! Helpers shared by the controller's closed-loop tests and benchmarks.

use controller::Measurement;
use models::{Inputs, Network, Plant, ProducerMode};

/// What a controller measures of `plant` at state `x` under `inputs` at
/// `time_s`: every temperature and the derived flows (full state feedback,
/// SPEC §3), as the master reads them from the FMU.
#[allow(dead_code)]
pub fn measure(plant: &Plant, x: &[f64], inputs: &Inputs, time_s: f64) -> Measurement {
    let q = plant.quantities(x, inputs);
    Measurement {
        time_s,
        temps_k: x.to_vec(),
        supply_temp_k: q.supply_temp_k,
        producer_flow_kg_s: q.flows.producer_kg_s,
        user_flows_kg_s: q.flows.user_kg_s,
        bypass_flows_kg_s: q.flows.bypass_kg_s,
    }
}

/// The paper's network (paper-3) with its producer in setpoint mode (what
/// DMPC and CMPC plan).
#[allow(dead_code)]
pub fn paper_network() -> Network {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/networks/paper-3.json"
    );
    let mut network = Network::from_file(path.as_ref()).expect("paper network");
    network.producer.mode = ProducerMode::Setpoint;
    network
}
