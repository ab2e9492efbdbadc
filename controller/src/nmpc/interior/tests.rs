//! The reduced derivatives against finite differences, and the problems
//! the method leaves to the SQP.

use nalgebra::DVector;

use super::iterate::evaluate;
use super::reduced::{
    dynamics_multipliers, model_at, reduced_gradient, reduced_hessians, rows_transpose,
};
use super::structure::Structure;
use super::Unsupported;
use crate::nmpc::linearization::roll_out;
use crate::nmpc::problem::{Dynamics, Horizon};
use crate::nmpc::FirstOrder;

/// A recorded CMPC instance of paper-3 (its model, horizon and start).
fn paper_instance() -> crate::CmpcInstance {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/cmpc/cmpc-10h-step-00008.json"
    );
    let text = std::fs::read_to_string(path).expect("fixture");
    serde_json::from_str(&text).expect("valid instance")
}

/// The reduced Lagrangian's gradient and Hessian against finite
/// differences of the rolled-out Lagrangian scale·cost + λᵀc along
/// directions of the inputs.
#[test]
fn the_reduced_derivatives_match_finite_differences() {
    let inst = paper_instance();
    let (model, horizon, start) = inst.nlp();
    let st = Structure::new(&horizon, &model).expect("fits the method");
    let blocks = model.blocks();
    let mut z = start;
    roll_out(&horizon, &model, &blocks, &mut z);
    let scale = 1e-3;
    let lambda: Vec<f64> = (0..horizon.equalities.len())
        .map(|r| ((r * 37 % 11) as f64 - 5.0) * 0.7)
        .collect();
    let mut m = model_at(&horizon, &model, &st, scale, &z).expect("regular dynamics");
    let y = dynamics_multipliers(&horizon, &st, &m, &lambda);
    m.lin.weight(&y, horizon.state_count());
    let w = reduced_hessians(&horizon, &st, &m, scale);
    let g = reduced_gradient(&st, &m);
    let et = rows_transpose(&st, &m.rows, &lambda);
    let lagrangian = |d: &[f64], eps: f64| {
        let mut v: Vec<f64> = z.iter().zip(d).map(|(a, b)| a + eps * b).collect();
        roll_out(&horizon, &model, &blocks, &mut v);
        let p = evaluate(&horizon, &st, scale, v, Vec::new());
        p.cost + p.c.iter().zip(&lambda).map(|(c, l)| c * l).sum::<f64>()
    };
    for seed in 0..4usize {
        let mut d = vec![0.0; z.len()];
        let mut du: Vec<DVector<f64>> = Vec::new();
        for p in &st.placements {
            let v = DVector::from_fn(p.inputs.len(), |i, _| {
                (((i + 3) * (seed + 5) * 7919) % 23) as f64 / 23.0 - 0.5
            });
            for (l, &gi) in p.inputs.iter().enumerate() {
                d[gi] = v[l];
            }
            du.push(v);
        }
        let model_g: f64 = (0..du.len()).map(|b| (&g[b] + &et[b]).dot(&du[b])).sum();
        let model_h: f64 = (0..du.len())
            .map(|b| du[b].dot(&(w[b].to_dense() * &du[b])))
            .sum();
        let eps = 1e-3;
        let (lp, lm, l0) = (
            lagrangian(&d, eps),
            lagrangian(&d, -eps),
            lagrangian(&d, 0.0),
        );
        let fd_g = (lp - lm) / (2.0 * eps);
        let fd_h = (lp + lm - 2.0 * l0) / (eps * eps);
        assert!(
            (fd_g - model_g).abs() <= 1e-5 * (1.0 + model_g.abs()),
            "gradient {fd_g} vs {model_g}"
        );
        assert!(
            (fd_h - model_h).abs() <= 1e-3 * (1.0 + model_h.abs()),
            "curvature {fd_h} vs {model_h}"
        );
    }
}

#[test]
fn a_single_block_model_is_left_to_the_sqp() {
    let h = Horizon::new(2, 1.0, 1, 1, vec![0.0]);
    assert_eq!(
        Structure::new(&h, &FirstOrder { inputs: 1 })
            .map(|_| ())
            .expect_err("one block"),
        Unsupported::SingleBlock
    );
}
