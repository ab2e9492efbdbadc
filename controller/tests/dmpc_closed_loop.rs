//! DMPC in closed loop with the plant model (no FMU): the paper's
//! scarcity scenario (SPEC §5.3) at the physics level, and the CMPC oracle
//! on its recorded steps (SPEC §3.4), under both coordination methods (the
//! paper's ADMM and ALADIN, SPEC §6.3).

mod common;
use common::{measure, paper_network};

use std::sync::OnceLock;

use controller::dmpc::{
    AdmmSettings, AladinSettings, Coordination, CoordinationTermination, Snapshot,
};
use controller::{CentralizedProblem, Controller, Dmpc, DmpcTuning, Profile};
use models::{Inputs, Plant, Segment, Stepper};

const TS: f64 = 900.0;
const C: f64 = 273.15;

/// What a closed-loop run records.
struct Run {
    /// Building temperatures after every step [K], per building.
    building_k: Vec<Vec<f64>>,
    /// Initial building temperatures [K].
    initial_k: Vec<f64>,
    /// Actual user flows over the first interval [kg/s].
    first_flows: Vec<f64>,
    /// Coordination rounds and whether the rule was met, per step.
    iterations: Vec<usize>,
    stopped: Vec<bool>,
    fallbacks: usize,
    /// SQP iterations summed over all subproblem solves.
    sqp_iterations: usize,
    /// Every step's snapshot (local data and converged plans).
    snapshots: Vec<Snapshot>,
    /// Heat to every building over each interval's start [W].
    heat_w: Vec<Vec<f64>>,
}

fn closed_loop(
    coordination: Coordination,
    ambient: Profile,
    setpoints: Vec<Profile>,
    building_k: [f64; 3],
    steps: usize,
) -> Run {
    let network = paper_network();
    let plant = Plant::new(network.clone()).expect("plant");
    let l = plant.layout();
    let mut x = plant.uniform_state(C + 50.0, C + 16.0);
    for (i, t) in building_k.iter().enumerate() {
        x[l.at(i, Segment::Building)] = *t;
        x[l.at(i, Segment::R)] = C + 30.0;
    }
    x[l.bypass(0)] = C + 30.0;
    let mut ctrl = Dmpc::new(
        network,
        TS,
        ambient.clone(),
        setpoints,
        DmpcTuning {
            coordination,
            ..DmpcTuning::default()
        },
        (C + 50.0, 15.0),
    )
    .expect("controller");
    let method = coordination.method();
    let names = ctrl.diagnostic_names();
    let col = |n: &str| names.iter().position(|x| x == n).expect("diagnostic");
    let mut stepper = Stepper::new();
    let mut applied = Inputs {
        ambient_temp_k: ambient.value_at(0.0),
        supply_temp_set_k: C + 50.0,
        producer_flow_set_kg_s: 15.0,
        ground_temp_k: 268.15,
        consumer_sets: vec![0.0; 3],
        return_temps_k: vec![0.0; 3],
        bypass_flow_sets_kg_s: vec![0.0],
    };
    let mut run = Run {
        building_k: vec![Vec::new(); 3],
        initial_k: building_k.to_vec(),
        first_flows: Vec::new(),
        iterations: Vec::new(),
        stopped: Vec::new(),
        fallbacks: 0,
        sqp_iterations: 0,
        snapshots: Vec::new(),
        heat_w: Vec::new(),
    };
    for k in 0..steps {
        let t = k as f64 * TS;
        applied.ambient_temp_k = ambient.value_at(t);
        let m = measure(&plant, &x, &applied, t);
        let d = ctrl.decide(&m).expect("decision");
        assert!(d.diagnostics.iter().all(|v| v.is_finite()), "{d:?}");
        run.iterations
            .push(d.diagnostics[col(&format!("{method}.{}", rounds_name(method)))] as usize);
        run.stopped
            .push(d.diagnostics[col(&format!("{method}.converged"))] == 1.0);
        run.fallbacks += d.diagnostics[col("fallback")] as usize;
        run.sqp_iterations += ["A", "B", "C"]
            .iter()
            .map(|b| d.diagnostics[col(&format!("{b}.sqp_iterations"))] as usize)
            .sum::<usize>();
        let report = ctrl.last_report().expect("report");
        assert_eq!(
            report.termination == CoordinationTermination::Converged,
            run.stopped[k]
        );
        run.snapshots
            .push(ctrl.last_snapshot().expect("snapshot").clone());
        applied = Inputs {
            ambient_temp_k: applied.ambient_temp_k,
            supply_temp_set_k: d.supply_temp_set_k,
            producer_flow_set_kg_s: d.producer_flow_set_kg_s,
            consumer_sets: d.flow_requests_kg_s.clone(),
            bypass_flow_sets_kg_s: vec![0.0],
            ..applied
        };
        let q = plant.quantities(&x, &applied);
        if k == 0 {
            run.first_flows = q.flows.user_kg_s[..3].to_vec();
        }
        run.heat_w.push(q.consumer_heat_w[..3].to_vec());
        stepper.step(&plant, &mut x, &applied, TS).expect("step");
        for i in 0..3 {
            run.building_k[i].push(x[l.at(i, Segment::Building)]);
        }
    }
    run
}

/// The diagnostic counting a method's rounds.
fn rounds_name(method: &str) -> &'static str {
    if method == "admm" {
        "iterations"
    } else {
        "rounds"
    }
}

/// The two methods.
fn admm() -> Coordination {
    Coordination::Admm(AdmmSettings::default())
}
fn aladin() -> Coordination {
    Coordination::Aladin(AladinSettings::default())
}

/// The 10 h scarcity run of SPEC §5.3 under `coordination`, shared by the
/// tests below (one run per method).
fn scarcity(coordination: Coordination) -> &'static Run {
    static ADMM: OnceLock<Run> = OnceLock::new();
    static ALADIN: OnceLock<Run> = OnceLock::new();
    let cell = if coordination.method() == "admm" {
        &ADMM
    } else {
        &ALADIN
    };
    cell.get_or_init(|| {
        let started = std::time::Instant::now();
        let run = closed_loop(
            coordination,
            Profile::constant(C - 5.0),
            vec![Profile::constant(C + 18.0); 3],
            [C + 15.0, C + 16.0, C + 17.0],
            40,
        );
        eprintln!("10 h closed loop: {:.2} s", started.elapsed().as_secs_f64());
        run
    })
}

#[test]
fn dmpc_shares_the_flow_and_no_building_starves_under_admm() {
    shares_the_flow_and_no_building_starves(admm());
}

#[test]
fn dmpc_shares_the_flow_and_no_building_starves_under_aladin() {
    shares_the_flow_and_no_building_starves(aladin());
}

fn shares_the_flow_and_no_building_starves(coordination: Coordination) {
    let run = scarcity(coordination);
    eprintln!("first flows {:?}", run.first_flows);
    eprintln!("iterations {:?}", run.iterations);
    let solves = 3 * run.iterations.iter().sum::<usize>();
    eprintln!(
        "{solves} subproblem solves, {:.2} SQP iterations each",
        run.sqp_iterations as f64 / solves as f64
    );
    let falls: Vec<f64> = (0..3)
        .map(|i| {
            run.building_k[i]
                .iter()
                .map(|t| run.initial_k[i] - t)
                .fold(0.0, f64::max)
        })
        .collect();
    let after_first_hour = &run.stopped[4..];
    let stopped =
        after_first_hour.iter().filter(|s| **s).count() as f64 / after_first_hour.len() as f64;
    let mean = run.iterations.iter().sum::<usize>() as f64 / run.iterations.len() as f64;
    eprintln!(
        "falls below initial {falls:?} K; stopped before i_max {:.0} % after the first hour; \
         mean iterations {mean:.2}; first step {}; fallbacks {}",
        100.0 * stopped,
        run.iterations[0],
        run.fallbacks
    );
    for i in 0..3 {
        let end = run.building_k[i].last().copied().unwrap_or(f64::NAN) - C;
        eprintln!("building {i} ends at {end:.3} °C");
    }
    assert!(
        run.first_flows[2] >= 1.0,
        "C starves: {:?}",
        run.first_flows
    );
    let worst = falls.iter().copied().fold(0.0, f64::max);
    assert!(
        worst <= 0.6,
        "largest fall below an initial temperature {worst} K"
    );
    assert!(
        stopped >= 0.9,
        "the rule held before the limit on {stopped}"
    );
    assert!(mean <= 15.0, "mean iterations {mean}");
    assert_eq!(run.fallbacks, 0);
}

#[test]
fn cmpc_from_the_admm_plan_finds_at_most_one_percent_cheaper() {
    cmpc_finds_at_most_one_percent_cheaper(admm());
}

#[test]
fn cmpc_from_the_aladin_plan_finds_at_most_one_percent_cheaper() {
    cmpc_finds_at_most_one_percent_cheaper(aladin());
}

fn cmpc_finds_at_most_one_percent_cheaper(coordination: Coordination) {
    let run = scarcity(coordination);
    let oracle = CentralizedProblem::new(&paper_network().into(), TS, DmpcTuning::default())
        .expect("problem");
    let settings = controller::nmpc::SqpSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut gaps = Vec::new();
    // Every fourth recorded step (a CMPC solve takes about a second).
    for (k, snapshot) in run.snapshots.iter().enumerate().step_by(4) {
        let gap = oracle.oracle(snapshot, &settings).expect("oracle");
        eprintln!(
            "step {k:2}: dmpc {:.6e} cmpc {:.6e} gap {:+.4} % ({:?}, coupling violation dmpc {:.3e}, cmpc {:.1e})",
            gap.dmpc_cost,
            gap.cmpc_cost,
            100.0 * gap.relative_gap,
            gap.termination,
            gap.coupling_violation,
            gap.cmpc_coupling_violation
        );
        gaps.push(gap.relative_gap);
    }
    let within = gaps.iter().filter(|g| **g <= 0.01).count() as f64 / gaps.len() as f64;
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    let worst = gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "CMPC at most 1 % cheaper on {:.0} % of steps; mean gap {:.4} %, worst {:.4} %",
        100.0 * within,
        100.0 * mean,
        100.0 * worst
    );
    assert!(within >= 0.9, "only {within} of the steps within 1 %");
}
