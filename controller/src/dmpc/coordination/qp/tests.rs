//! The coupled QP against exact solutions.

use super::interior::{far, refused_for, BLOWUP, FAR_OPS};
use super::*;
use crate::dmpc::carrier::{combine, InProcess};
use crate::dmpc::subproblem::Inequality;

/// One building, two inputs: W = [2 1; 1 −150], g = (0, −400),
/// −5 ≤ u₂ ≤ 1 (at distances 5 and 1 from the local solution). The
/// QP's solution is u₂ = 1 on its upper bound (z = 550.5 > 0) and
/// u₁ = −0.5: there the bound's barrier gives the pivot the right
/// inertia. At the start it does not (z/t = 100 + 4 < 150) and the
/// pivot is corrected; had that correction been kept, the corrected W
/// (W₁₂ about −0.09) would have put u₁ at about +0.04.
#[test]
fn the_step_is_the_exact_qps_once_its_barriers_make_the_pivot_convex() {
    let row = |v: [f64; 2]| DVector::from_column_slice(&v);
    let sens = Sensitivity {
        w: DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, -150.0]),
        g: row([0.0, -400.0]),
        s: DMatrix::zeros(0, 2),
        equalities: DMatrix::zeros(0, 2),
        inequalities: vec![
            Inequality {
                row: row([0.0, 1.0]),
                slack: 1.0,
            },
            Inequality {
                row: row([0.0, -1.0]),
                slack: 5.0,
            },
        ],
        to_parent: None,
        to_children: Vec::new(),
        structure: None,
    };
    let topology = Topology::line(1);
    let qp = CoupledQp {
        topology: &topology,
        elimination: &Elimination::new(&topology),
        sens: std::slice::from_ref(&sens),
        mismatch: &[],
        duals: &[],
        slack_penalty: 1e5,
        sigma: 0.0,
        steps: 1,
        threads: 1,
        carrier: &InProcess::new(),
        eliminate_balances: false,
    };
    let step = qp.solve().expect("a convex pivot");
    assert!((step.du[0][1] - 1.0).abs() < 1e-6, "{}", step.du[0]);
    assert!((step.du[0][0] + 0.5).abs() < 1e-6, "{}", step.du[0]);
    assert_eq!(step.regularized, 0);
    assert!(step.sweeps < MAX_SWEEPS);
}

/// A line of `n` buildings, no inequalities: the QP is the
/// unconstrained quadratic in Δu with every edge's slack
/// s_e = r_e + A_u Δu_u − A_d Δu_d substituted, and λ_QP = λ + μ s. The
/// sweep runs from both ends to the middle building, so the buildings
/// before it hold their edge's rows as the edge's parent and those after
/// it as its child; on one thread and on two, to the bit.
fn sweep_solves_the_coupled_qp_of_a_line(n: usize) {
    let k = 2;
    let rows = |seed: f64| DMatrix::from_fn(4, k, |i, j| ((i * k + j) as f64 * 0.37 + seed).sin());
    let sens: Vec<Sensitivity> = (0..n)
        .map(|b| {
            let x = b as f64;
            let mut w = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.5]);
            w += DMatrix::identity(2, 2) * (0.1 * x);
            Sensitivity {
                w,
                g: DVector::from_column_slice(&[1.0 - x, 0.5 * x]),
                s: DMatrix::zeros(0, k),
                equalities: DMatrix::zeros(0, k),
                inequalities: Vec::new(),
                to_parent: (b > 0).then(|| rows(1.0 + x)),
                to_children: if b + 1 < n {
                    vec![rows(2.0 + x)]
                } else {
                    Vec::new()
                },
                structure: None,
            }
        })
        .collect();
    let coupling =
        |seed: f64| Coupling::from_array(std::array::from_fn(|q| vec![(q as f64 + seed).cos()]));
    let mismatch: Vec<Coupling> = (1..n).map(|e| coupling(e as f64 - 0.5)).collect();
    let duals: Vec<Coupling> = (1..n).map(|e| coupling(e as f64 + 1.5)).collect();
    let mu = 10.0;
    // The reference: (W + μ Σ Bᵀ B) Δu = −g − Σ Bᵀ (λ + μ r).
    let edge_rows = |e: usize| {
        let mut b = DMatrix::zeros(4, n * k);
        b.columns_mut(e * k, k).copy_from(&sens[e].to_children[0]);
        b.columns_mut((e + 1) * k, k)
            .copy_from(&(-sens[e + 1].to_parent.as_ref().expect("a child")));
        b
    };
    let mut h = DMatrix::zeros(n * k, n * k);
    let mut rhs = DVector::zeros(n * k);
    for (b, s) in sens.iter().enumerate() {
        h.view_mut((b * k, b * k), (k, k)).copy_from(&s.w);
        rhs.rows_mut(b * k, k).copy_from(&(-&s.g));
    }
    for e in 0..n - 1 {
        let b = edge_rows(e);
        h += b.transpose() * &b * mu;
        rhs -= b.transpose() * (flat(&duals[e]) + flat(&mismatch[e]) * mu);
    }
    let du = h.cholesky().expect("convex").solve(&rhs);
    let topology = Topology::line(n);
    let elimination = Elimination::new(&topology);
    let solve = |threads: usize| {
        let qp = CoupledQp {
            topology: &topology,
            elimination: &elimination,
            sens: &sens,
            mismatch: &mismatch,
            duals: &duals,
            slack_penalty: mu,
            sigma: 0.0,
            steps: 1,
            threads,
            carrier: &InProcess::new(),
            eliminate_balances: false,
        };
        qp.solve().expect("a convex pivot")
    };
    let (one, two) = (solve(1), solve(2));
    for b in 0..n {
        let want = du.rows(b * k, k);
        assert!(
            (&one.du[b] - want).amax() < 1e-8,
            "{b}: {} {want}",
            one.du[b]
        );
        assert_eq!(one.du[b], two.du[b]);
    }
    for e in 0..n - 1 {
        let s = flat(&mismatch[e]) + edge_rows(e) * &du;
        let want = flat(&duals[e]) + s * mu;
        let got = flat(&one.lambda[e]);
        assert!((&got - &want).amax() < 1e-7, "{e}: {got} {want}");
        assert_eq!(one.lambda[e], two.lambda[e]);
    }
}

/// A star: a center of `3 c + 4` inputs (wide: its W by its structure
/// D + V Q Vᵀ) and `c` leaves of 2 inputs, each edge's 4 coupled
/// quantities the center's 3 copies of the leaf's and one on the center's
/// own 4 inputs (every leaf's). The sweep with the center's pivot taken by
/// its structure gives the dense pivot's step.
#[test]
fn a_wide_center_s_structured_pivot_gives_the_dense_one_s_step() {
    let c = 60;
    let (n, own, k) = (3 * c + 4, 4, 2);
    let value = |i: usize, j: usize, s: f64| ((i * 31 + j * 17 + 5) as f64 * s).sin();
    let mut d = Vec::new();
    for i in 0..n {
        d.push(((i, i), 5.0 + value(i, i, 0.3).abs()));
    }
    for j in 0..c {
        d.push(((3 * j + 1, 3 * j + 2), 0.5 * value(j, 1, 0.7)));
    }
    let v = DMatrix::from_fn(n, 4, |i, j| 0.2 * value(i, j, 0.11));
    let h_xx = DMatrix::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.2 });
    let structure = crate::nmpc::qp_structure::LowRank::new(d, v, &h_xx);
    let center_rows = |j: usize| {
        let mut f = DMatrix::zeros(4, n);
        for q in 0..3 {
            f[(q, 3 * j + q)] = 1.0;
        }
        for h in 0..own {
            f[(3, 3 * c + h)] = value(h, 2, 0.5);
        }
        f
    };
    let leaf = |j: usize| Sensitivity {
        w: DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.5]),
        g: DVector::from_column_slice(&[1.0, -0.5 * j as f64]),
        s: DMatrix::zeros(0, k),
        equalities: DMatrix::zeros(0, k),
        inequalities: Vec::new(),
        to_parent: Some(DMatrix::from_fn(4, k, |i, m| value(i + j, m, 0.37))),
        to_children: Vec::new(),
        structure: None,
    };
    let center = |wide: bool| Sensitivity {
        w: structure.to_dense(),
        g: DVector::from_fn(n, |i, _| value(i, 3, 0.29)),
        s: DMatrix::zeros(0, n),
        equalities: DMatrix::from_fn(1, n, |_, j| if j < 3 * c { value(j, 4, 0.1) } else { 0.0 }),
        inequalities: Vec::new(),
        to_parent: None,
        to_children: (0..c).map(center_rows).collect(),
        structure: wide.then(|| structure.clone()),
    };
    let parents: Vec<Option<usize>> = (0..=c).map(|b| (b > 0).then_some(0)).collect();
    let topology = Topology::from_parents(&parents).expect("a star");
    let elimination = Elimination::new(&topology);
    let coupling =
        |seed: f64| Coupling::from_array(std::array::from_fn(|q| vec![(q as f64 + seed).cos()]));
    let mismatch: Vec<Coupling> = (0..c).map(|e| coupling(e as f64 - 0.5)).collect();
    let duals: Vec<Coupling> = (0..c).map(|e| coupling(e as f64 + 1.5)).collect();
    let solve = |wide: bool| {
        let mut sens = vec![center(wide)];
        sens.extend((0..c).map(leaf));
        let qp = CoupledQp {
            topology: &topology,
            elimination: &elimination,
            sens: &sens,
            mismatch: &mismatch,
            duals: &duals,
            slack_penalty: 10.0,
            sigma: 0.0,
            steps: 1,
            threads: 1,
            carrier: &InProcess::new(),
            eliminate_balances: false,
        };
        qp.solve().expect("a convex pivot")
    };
    let (dense, structured) = (solve(false), solve(true));
    // Not the same computation (else the structure was not used)…
    assert_ne!(dense.du[0], structured.du[0]);
    // … but the same step.
    for b in 0..=c {
        let gap = (&dense.du[b] - &structured.du[b]).amax();
        assert!(gap < 1e-8 * (1.0 + dense.du[b].amax()), "{b}: {gap}");
    }
}

#[test]
fn the_sweep_solves_the_coupled_qp_of_a_line() {
    sweep_solves_the_coupled_qp_of_a_line(3);
    // Above PARALLEL_SWEEP_BUILDINGS: the two halves on two threads.
    sweep_solves_the_coupled_qp_of_a_line(PARALLEL_SWEEP_BUILDINGS + 6);
}

/// A direction is refused for the building that moves farthest, and only
/// beyond BLOWUP.
#[test]
fn a_direction_beyond_the_bound_names_the_building_that_moves_farthest() {
    let at = |v: [f64; 2]| DVector::from_column_slice(&v);
    let du = vec![at([1.0, 0.0]), at([0.0, -2.0]), at([0.0, 0.0])];
    let swept = |far: f64| Swept {
        du: vec![at([1.0, 0.5 * far]), at([0.0, -2.0 - far]), at([3.0, 0.0])],
        edges: Vec::new(),
    };
    let refused = |swept: &Swept| {
        let parts = (0..3).map(|b| (b, far(swept, &du, b))).collect();
        refused_for(&combine(&FAR_OPS, parts))
    };
    assert_eq!(refused(&swept(10.0 * BLOWUP)), Some(1));
    assert_eq!(refused(&swept(0.5 * BLOWUP)), None);
}
