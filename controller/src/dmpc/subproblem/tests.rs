//! Tests of the DMPC subproblem.
use super::problem::{F, M_NEXT, M_O, M_R, R, T_NEXT};
use super::*;
use crate::dmpc::DmpcTuning;
use crate::nmpc::SqpSettings;
use models::Network;

fn network() -> Network {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/networks/paper-3.json"
    );
    Network::from_file(path.as_ref()).expect("paper network")
}

#[test]
fn roles_follow_the_position() {
    assert_eq!(
        Role::of(0, 3),
        Role {
            first: true,
            last: false,
            children: 1,
            kind: crate::NodeKind::Building,
            bypass: false,
        }
    );
    assert_eq!(
        Role::of(1, 3),
        Role {
            first: false,
            last: false,
            children: 1,
            kind: crate::NodeKind::Building,
            bypass: false,
        }
    );
    assert_eq!(
        Role::of(2, 3),
        Role {
            first: false,
            last: true,
            children: 0,
            kind: crate::NodeKind::Building,
            bypass: true,
        }
    );
    assert_eq!(
        Role::of(0, 1),
        Role {
            first: true,
            last: true,
            children: 0,
            kind: crate::NodeKind::Building,
            bypass: true,
        }
    );
    assert_eq!(
        (Role::of(2, 3).state_count(), Role::of(2, 3).input_count()),
        (7, 5)
    );
    assert_eq!(
        (Role::of(1, 3).state_count(), Role::of(1, 3).input_count()),
        (6, 7)
    );
}

#[test]
fn the_copies_sit_where_the_coupling_table_says() {
    let net = network();
    let tuning = DmpcTuning::default();
    let k = tuning.horizon_steps;
    let topology = net.topology().expect("a line");
    let middle = BuildingProblem::new(&net.into(), &topology, 1, 900.0, tuning);
    // z of a middle building: 4 × 6 states then 4 × 7 inputs.
    let z: Vec<f64> = (0..k * 13).map(|i| i as f64).collect();
    let down = middle.shared(&z, Side::Downstream(0));
    let up = middle.shared(&z, Side::Upstream);
    let input = |s: usize, j: usize| (k * 6 + s * 7 + j) as f64;
    for s in 0..k {
        assert_eq!(down.supply_flow_kg_s[s], input(s, M_O));
        assert_eq!(down.supply_temp_k[s], (s * 6 + F) as f64, "T_F(k+1)");
        assert_eq!(down.return_flow_kg_s[s], input(s, M_NEXT));
        assert_eq!(down.return_temp_k[s], input(s, T_NEXT));
        assert_eq!(up.supply_flow_kg_s[s], input(s, M_F));
        assert_eq!(up.supply_temp_k[s], input(s, T_IN));
        assert_eq!(up.return_flow_kg_s[s], input(s, M_R));
        assert_eq!(up.return_temp_k[s], (s * 6 + R) as f64, "T_R(k+1)");
    }
}

fn middle_start() -> (BuildingProblem, LocalData) {
    let net = network();
    let topology = net.topology().expect("a line");
    let problem = BuildingProblem::new(&net.into(), &topology, 1, 900.0, DmpcTuning::default());
    let local = LocalData {
        measured_k: vec![323.15, 323.15, 323.15, 289.15, 323.15, 303.15],
        ambient_k: vec![268.15; 5],
        setpoint_k: vec![291.15; 4],
        producer_applied: None,
        ground_k: None,
        draw: None,
    };
    (problem, local)
}

fn message(steps: usize, value: f64, dual: f64) -> Message {
    let full = |v: f64| Coupling::from_array(std::array::from_fn(|_| vec![v; steps]));
    Message {
        shared: full(value),
        duals: full(dual),
    }
}

#[test]
fn the_multiplier_enters_plus_upstream_and_minus_downstream() {
    let (problem, local) = middle_start();
    let penalties = Penalties {
        temp: 1500.0,
        flow: 6000.0,
    };
    let (_, base) = problem.base(&local);
    let k = base.steps;
    // As the upstream side of the edge to its successor: +λ on ṁ_O.
    let mut h = base.clone();
    problem.add_coupling_terms(
        &mut h,
        Side::Downstream(0),
        &message(k, 2.0, 3.0),
        penalties,
    );
    let m_o = base.input(0, M_O);
    assert_eq!(h.linear[m_o], 3.0);
    assert_eq!(h.weights[m_o], 3000.0);
    assert_eq!(h.references[m_o], 2.0);
    // As the downstream side of the edge to its predecessor: −λ on ṁ_F.
    let mut h = base.clone();
    problem.add_coupling_terms(&mut h, Side::Upstream, &message(k, 2.0, 3.0), penalties);
    let m_f = base.input(0, M_F);
    assert_eq!(h.linear[m_f], -3.0);
    // T_R(k+1) already has a loss term w0 (T − T_amb)²: one merged term
    // with the same minimizer as the sum.
    let t_r = base.state(1, R);
    let (w0, a) = (base.weights[t_r], base.references[t_r]);
    assert!(w0 > 0.0);
    let w = 750.0;
    approx::assert_relative_eq!(h.weights[t_r], w0 + w);
    approx::assert_relative_eq!(h.references[t_r], (w0 * a + w * 2.0) / (w0 + w));
    // The residual's sign: r = x_u − x_d, and λ grows with α r.
    let up = Coupling::from_array(std::array::from_fn(|_| vec![5.0; k]));
    let down = Coupling::from_array(std::array::from_fn(|_| vec![3.0; k]));
    let r = up.minus(&down);
    assert!(r.as_array().iter().all(|v| v.iter().all(|x| *x == 2.0)));
    let mut dual = Coupling::zeros(k);
    dual.add_scaled(&r, |c| if c == Class::Flow { 10.0 } else { 1.0 });
    assert_eq!(dual.supply_flow_kg_s[0], 20.0);
    assert_eq!(dual.supply_temp_k[0], 2.0);
}

#[test]
fn a_positive_multiplier_lowers_the_upstream_copy_and_raises_the_downstream_one() {
    let (problem, local) = middle_start();
    let penalties = Penalties {
        temp: 1500.0,
        flow: 6000.0,
    };
    let k = problem.steps();
    let start = ColdStart {
        inflow_kg_s: 2.0,
        outflows_kg_s: vec![1.0],
        inlet_temp_k: 323.15,
        next_temps_k: vec![303.15],
    };
    let solve = |side: Side, dual: f64| {
        let mut agent = Agent::new(0, problem.clone());
        agent.plan = problem.cold_start(&local, &start);
        let m = Message {
            shared: problem.shared(&agent.plan, side),
            duals: Coupling::from_array(std::array::from_fn(|_| vec![dual; k])),
        };
        // The other edge pins the remaining copies where they are.
        let other = match side {
            Side::Upstream => Side::Downstream(0),
            Side::Downstream(_) => Side::Upstream,
        };
        let pin = Message {
            shared: problem.shared(&agent.plan, other),
            duals: Coupling::zeros(k),
        };
        let (up, down) = match side {
            Side::Upstream => (m, pin),
            Side::Downstream(_) => (pin, m),
        };
        let solved = agent.solve(
            &local,
            Some(&up),
            std::slice::from_ref(&down),
            penalties,
            &SqpSettings::default(),
        );
        assert!(solved.termination.is_converged(), "{solved:?}");
        agent.shared(side).supply_flow_kg_s[0]
    };
    let down_free = solve(Side::Upstream, 0.0);
    let down_pushed = solve(Side::Upstream, 500.0);
    assert!(
        down_pushed > down_free + 1e-3,
        "{down_free} → {down_pushed}"
    );
    let up_free = solve(Side::Downstream(0), 0.0);
    let up_pushed = solve(Side::Downstream(0), 500.0);
    assert!(up_pushed < up_free - 1e-3, "{up_free} → {up_pushed}");
}

#[test]
fn a_message_carries_the_four_coupled_trajectories_and_their_multipliers_only() {
    let m = message(4, 1.0, 0.5);
    let json = serde_json::to_value(&m).expect("serializes");
    let keys = |v: &serde_json::Value| {
        let mut k: Vec<String> = v.as_object().expect("object").keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(keys(&json), ["duals", "shared"]);
    for part in ["shared", "duals"] {
        assert_eq!(
            keys(&json[part]),
            [
                "return_flow_kg_s",
                "return_temp_k",
                "supply_flow_kg_s",
                "supply_temp_k"
            ]
        );
        for (_, v) in json[part].as_object().expect("object") {
            assert_eq!(v.as_array().expect("array").len(), 4);
        }
    }
}

/// A model with its streams hidden: every derivative a difference.
struct Undeclared<'a>(&'a LocalModel);

impl crate::nmpc::Dynamics for Undeclared<'_> {
    fn state_count(&self) -> usize {
        self.0.state_count()
    }
    fn input_count(&self) -> usize {
        self.0.input_count()
    }
    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.0.rate(k, x, u, dx);
    }
}

#[test]
fn a_split_nodes_streams_give_the_derivatives_of_its_differences() {
    use crate::nmpc::{linearize, Dynamics};
    let star = models::generate::tree(&network(), 2, 12).expect("a star of 12 leaves");
    let topology = star.topology().expect("a tree");
    let problem = BuildingProblem::new(&star.into(), &topology, 0, 900.0, DmpcTuning::default());
    let local = LocalData {
        measured_k: vec![333.15, 330.15, 325.15, 290.15, 310.15, 305.15],
        ambient_k: vec![268.15; 5],
        setpoint_k: vec![291.15; 4],
        producer_applied: Some((343.15, 30.0)),
        ground_k: None,
        draw: None,
    };
    let (model, horizon) = problem.base(&local);
    let streams = model.block_streams(0);
    assert_eq!(streams.len(), 12, "one per child");
    // A generic point: temperatures about 320 K, flows about 1 kg/s.
    let z: Vec<f64> = (0..horizon.variable_count())
        .map(|i| 1.0 + (i as f64 * 0.37).sin() * if i % 3 == 0 { 300.0 } else { 1.0 })
        .collect();
    let y: Vec<f64> = (0..horizon.steps * horizon.state_count())
        .map(|i| (i as f64 * 0.61).cos())
        .collect();
    let declared = linearize(&horizon, &model, &z, Some(&y));
    let differences = linearize(&horizon, &Undeclared(&model), &z, Some(&y));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
    assert_eq!(
        declared.residual, differences.residual,
        "f itself is evaluated"
    );
    let (jd, jf) = (
        declared.jacobian_entries(&horizon),
        differences.jacobian_entries(&horizon),
    );
    assert_eq!(jd.len(), jf.len());
    for ((at, a), (at_f, b)) in jd.iter().zip(&jf) {
        assert_eq!(at, at_f);
        assert!(close(*a, *b), "∂r at {at:?}: {a:e} against {b:e}");
    }
    // The curvature: the differences' pairs a stream's variable makes with
    // anything but its partner are zero, and the declared leave them out.
    let cd: std::collections::BTreeMap<_, _> = declared.curvature_entries().into_iter().collect();
    let cf: std::collections::BTreeMap<_, _> =
        differences.curvature_entries().into_iter().collect();
    assert!(cd.keys().all(|k| cf.contains_key(k)));
    let streamed = cd.iter().filter(|(_, v)| **v != 0.0).count();
    assert!(streamed >= 12 * horizon.steps, "{streamed}");
    for (pair, b) in &cf {
        let a = cd.get(pair).copied().unwrap_or(0.0);
        assert!(close(a, *b), "∇² at {pair:?}: {a:e} against {b:e}");
    }
}
