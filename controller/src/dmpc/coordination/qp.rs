//! ALADIN's coupled QP (SPEC §6.3, §6.4), solved along the tree of buildings
//! with neighbour-only messages:
//!
//! ```text
//! min Σ_b ½ Δu_bᵀ (W_b + σ I) Δu_b + g_bᵀ Δu_b + λᵀ s + (μ/2) ‖s‖²
//! s.t. E_b Δu_b = 0                      (the mass balances)
//!      G_b Δu_b ≤ h_b                    (bounds and inequalities, h_b ≥ 0
//!                                          the distances at the local solution)
//!      r_e + A_u Δu_u − A_d Δu_d = s_e   (every edge's coupling)
//! ```
//!
//! by a primal–dual interior-point method whose every Newton system is one
//! elimination sweep from the leaves to the root and one
//! substitution sweep back ([`Pivot`]): a building eliminates its inputs,
//! its mass balances and the rows of the edge to its parent and sends the
//! parent the edge's block of its inverse and a vector (4K × 4K, 4K); the
//! parent sends back the change of its coupled quantities. Its
//! inequalities stay inside the building: their slacks t and multipliers z
//! enter its pivot as Gᵀ (z/t) G. The step length (fraction to the
//! boundary) and the barrier parameter are minima and sums over the
//! buildings, a scalar each way along the tree.
//!
//! SPEC §6.3 holds the local solutions' active constraints as equalities;
//! a step across a constraint that was not active is then unbounded, and a
//! constraint held although the coupled step would leave it makes the QP
//! infeasible (its slack s and so λ_QP explode). Both were measured; the
//! inequalities are kept as inequalities here.

use nalgebra::{DMatrix, DVector};

use crate::dmpc::subproblem::{Coupling, Sensitivity};
use crate::nmpc::Pivot;
use models::Topology;

/// The most interior-point iterations (sweeps) of one QP.
pub(super) const MAX_SWEEPS: usize = 100;

/// Fraction to the boundary.
const TAU_BOUNDARY: f64 = 0.99;

/// Centering: the barrier parameter is this fraction of the mean
/// complementarity.
const CENTERING: f64 = 0.1;

/// The initial slack of an inequality active at the local solution.
const T_START: f64 = 0.1;

/// The initial complementarity z t of every inequality.
const ZT_START: f64 = 1e2;

/// The QP's data: the buildings' sensitivities, every edge's mismatch and
/// multipliers, the coupling slack's penalty μ and the Levenberg term σ.
pub(super) struct CoupledQp<'a> {
    pub topology: &'a Topology,
    pub sens: &'a [Sensitivity],
    pub mismatch: &'a [Coupling],
    pub duals: &'a [Coupling],
    pub slack_penalty: f64,
    pub sigma: f64,
    pub steps: usize,
}

/// The QP's solution.
#[derive(Debug, Clone)]
pub(super) struct QpSolution {
    /// Every building's input step.
    pub du: Vec<DVector<f64>>,
    /// Every edge's λ_QP.
    pub lambda: Vec<Coupling>,
    /// Sweeps done.
    pub sweeps: usize,
    /// Buildings whose pivot needed an inertia correction.
    pub regularized: usize,
}

/// What a building sends its parent in the elimination sweep: the
/// edge's block of its pivot's inverse and the forward solution's edge part.
#[derive(Debug, Clone)]
struct Elimination {
    block: DMatrix<f64>,
    rhs: DVector<f64>,
}

/// A building's pivot and its forward solution, kept for the substitution.
struct NodeSolve {
    pivot: Pivot,
    forward: (DVector<f64>, DVector<f64>),
    /// Where its edge rows sit among its rows.
    edge: std::ops::Range<usize>,
}

/// One sweep's solution: every building's inputs and every edge's
/// multipliers (flat, in [`Coupling`] order).
struct Swept {
    du: Vec<DVector<f64>>,
    edges: Vec<DVector<f64>>,
}

/// A coupling as one vector (quantities in [`Coupling`] order, then steps).
pub(super) fn flat(c: &Coupling) -> DVector<f64> {
    DVector::from_iterator(
        c.as_array().iter().map(|v| v.len()).sum(),
        c.as_array().into_iter().flatten().copied(),
    )
}

/// A vector in [`Coupling`] order as a coupling of `steps` steps.
fn unflat(v: &DVector<f64>, steps: usize) -> Coupling {
    Coupling::from_array(std::array::from_fn(|q| {
        v.rows(q * steps, steps).iter().copied().collect()
    }))
}

/// One building's inequalities as a matrix G (rows × inputs) and h.
fn inequalities(s: &Sensitivity) -> (DMatrix<f64>, DVector<f64>) {
    let k = s.w.nrows();
    let m = s.inequalities.len();
    let mut g = DMatrix::zeros(m, k);
    let mut h = DVector::zeros(m);
    for (j, q) in s.inequalities.iter().enumerate() {
        g.row_mut(j).copy_from(&q.row.transpose());
        h[j] = q.slack;
    }
    (g, h)
}

/// How the buildings' pivots were made convex, kept over the sweeps of
/// one QP: first the negative curvature of a building's W mirrored
/// (W + C has W's eigenvectors and the eigenvalues' absolute values, so
/// the directions of positive curvature keep their Newton step), then, if
/// that is not enough, a shift δ I.
struct Convexity {
    mirrored: Vec<Option<DMatrix<f64>>>,
    shifts: Vec<f64>,
}

impl Convexity {
    /// Buildings whose pivot was changed.
    fn regularized(&self) -> usize {
        self.mirrored
            .iter()
            .zip(&self.shifts)
            .filter(|(c, s)| c.as_ref().is_some_and(|c| c.amax() > 0.0) || **s > 0.0)
            .count()
    }
}

/// C with W + C = V |Λ| Vᵀ for W = V Λ Vᵀ (zero if W has no negative
/// eigenvalue).
fn mirror_correction(w: &DMatrix<f64>) -> DMatrix<f64> {
    let k = w.nrows();
    let eigen = nalgebra::SymmetricEigen::new((w + w.transpose()) * 0.5);
    let mut c = DMatrix::zeros(k, k);
    for (i, value) in eigen.eigenvalues.iter().enumerate() {
        if *value < 0.0 {
            let v = eigen.eigenvectors.column(i);
            c += (v * v.transpose()) * (-2.0 * value);
        }
    }
    c
}

/// The largest α ≤ 1 with v + α dv ≥ (1 − TAU_BOUNDARY) v.
fn boundary(v: &DVector<f64>, dv: &DVector<f64>) -> f64 {
    v.iter()
        .zip(dv.iter())
        .filter(|(_, d)| **d < 0.0)
        .map(|(x, d)| -TAU_BOUNDARY * x / d)
        .fold(1.0, f64::min)
}

impl CoupledQp<'_> {
    /// Solves the QP; None if a building's pivot cannot be made convex.
    pub fn solve(&self) -> Option<QpSolution> {
        let n = self.sens.len();
        let data: Vec<(DMatrix<f64>, DVector<f64>)> = self.sens.iter().map(inequalities).collect();
        let mut du: Vec<DVector<f64>> = self
            .sens
            .iter()
            .map(|s| DVector::zeros(s.w.nrows()))
            .collect();
        let mut t: Vec<DVector<f64>> = data
            .iter()
            .map(|(_, h)| h.map(|v| v.max(T_START)))
            .collect();
        let mut z: Vec<DVector<f64>> = t.iter().map(|t| t.map(|v| ZT_START / v)).collect();
        let mut lambda: Vec<DVector<f64>> = self.duals.iter().map(flat).collect();
        let total: usize = data.iter().map(|(_, h)| h.len()).sum();
        let mut convexity = Convexity {
            mirrored: vec![None; n],
            shifts: vec![0.0; n],
        };
        let mean_zt = |z: &[DVector<f64>], t: &[DVector<f64>]| {
            let sum: f64 = z.iter().zip(t).map(|(z, t)| z.dot(t)).sum();
            sum / total.max(1) as f64
        };
        let start = mean_zt(&z, &t);
        let mut sweeps = 0;
        loop {
            let tau = CENTERING * mean_zt(&z, &t);
            // Every building's pivot block and right-hand side with its
            // inequalities eliminated.
            let systems: Vec<(DMatrix<f64>, DVector<f64>)> = (0..n)
                .map(|b| {
                    let s = &self.sens[b];
                    let (g, h) = &data[b];
                    let sigma_b = z[b].component_div(&t[b]);
                    let mut a = &s.w + g.transpose() * DMatrix::from_diagonal(&sigma_b) * g;
                    for i in 0..a.nrows() {
                        a[(i, i)] += self.sigma;
                    }
                    let inner = t[b].map(|v| tau / v) + sigma_b.component_mul(&(&t[b] - h));
                    let r_u = -&s.g - g.transpose() * inner;
                    (a, r_u)
                })
                .collect();
            let swept = self.sweep(&systems, &mut convexity)?;
            sweeps += 1;
            // The inequalities' steps and the common step length.
            let mut steps = Vec::with_capacity(n);
            let mut alpha: f64 = 1.0;
            for b in 0..n {
                let (g, h) = &data[b];
                let dt = h - &t[b] - g * &swept.du[b];
                let dz =
                    t[b].map(|v| tau / v) - &z[b] - z[b].component_div(&t[b]).component_mul(&dt);
                alpha = alpha.min(boundary(&t[b], &dt)).min(boundary(&z[b], &dz));
                steps.push((dt, dz));
            }
            for (b, (dt, dz)) in steps.into_iter().enumerate() {
                let change = &swept.du[b] - &du[b];
                du[b] += change * alpha;
                t[b] += dt * alpha;
                z[b] += dz * alpha;
            }
            for (l, new) in lambda.iter_mut().zip(&swept.edges) {
                let change = new - &*l;
                *l += change * alpha;
            }
            let settled = mean_zt(&z, &t) <= 1e-9 * start.max(f64::MIN_POSITIVE) && alpha > 0.5;
            if settled || sweeps == MAX_SWEEPS || total == 0 {
                break;
            }
        }
        Some(QpSolution {
            du,
            lambda: lambda.iter().map(|l| unflat(l, self.steps)).collect(),
            sweeps,
            regularized: convexity.regularized(),
        })
    }

    /// One Newton system: the elimination sweep from the leaves to the
    /// root and the substitution back, every building's block
    /// `systems[b]` = (A_b, r_u) with its mass balances and the rows of the
    /// edge to its parent. A building whose pivot does not have the
    /// inertia of a convex problem mirrors its W's negative curvature, then
    /// adds δ I (raised until it does; both kept: [`Convexity`]). None if
    /// that fails.
    fn sweep(
        &self,
        systems: &[(DMatrix<f64>, DVector<f64>)],
        convexity: &mut Convexity,
    ) -> Option<Swept> {
        let n = self.sens.len();
        let delta_edge = 1.0 / self.slack_penalty;
        let delta_local = 1e-9 * delta_edge;
        let topology = self.topology;
        let mut up: Vec<Option<Elimination>> = vec![None; n];
        let mut nodes: Vec<Option<NodeSolve>> = (0..n).map(|_| None).collect();
        // Children before parents: building b's edge to its parent is
        // edge `edge_of(b)`; on a line b's parent is b − 1 over edge b − 1.
        for &b in topology.preorder().iter().rev() {
            let s = &self.sens[b];
            let (a0, r0) = &systems[b];
            let k = a0.nrows();
            let mut a = a0.clone();
            let mut r_u = r0.clone();
            for (&c, f) in topology.children(b).iter().zip(&s.to_children) {
                if let Some(child) = up[c].as_ref() {
                    a -= f.transpose() * &child.block * f;
                    r_u -= f.transpose() * &child.rhs;
                }
            }
            let a = (&a + a.transpose()) * 0.5;
            let local = s.equalities.nrows();
            let edge_rows = s.to_parent.as_ref().map_or(0, |r| r.nrows());
            let rows = local + edge_rows;
            let mut e = DMatrix::zeros(rows, k);
            let mut d = DVector::from_element(rows, delta_local);
            let mut r_l = DVector::zeros(rows);
            e.rows_mut(0, local).copy_from(&s.equalities);
            if let (Some(to_parent), Some(edge)) = (&s.to_parent, topology.edge_of(b)) {
                e.rows_mut(local, edge_rows).copy_from(&(-to_parent));
                d.rows_mut(local, edge_rows).fill(delta_edge);
                let target = flat(&self.mismatch[edge]) + flat(&self.duals[edge]) * delta_edge;
                r_l.rows_mut(local, edge_rows).copy_from(&(-target));
            }
            // The building's own inertia correction.
            let scale = (0..k).map(|i| a[(i, i)].abs()).fold(1.0, f64::max);
            let mut pivot = None;
            for _ in 0..17 {
                let mut trial = a.clone();
                if let Some(c) = &convexity.mirrored[b] {
                    trial += c;
                }
                if convexity.shifts[b] > 0.0 {
                    trial += DMatrix::identity(k, k) * convexity.shifts[b];
                }
                if let Ok(p) = Pivot::new(&trial, e.clone(), d.clone()) {
                    pivot = Some(p);
                    break;
                }
                if convexity.mirrored[b].is_none() {
                    convexity.mirrored[b] = Some(mirror_correction(&s.w));
                    continue;
                }
                let shift = &mut convexity.shifts[b];
                *shift = if *shift == 0.0 {
                    1e-6 * scale
                } else {
                    *shift * 10.0
                };
            }
            let pivot = pivot?;
            let forward = pivot.solve_vector(&r_u, &r_l);
            let edge = local..rows;
            if topology.parent(b).is_some() {
                up[b] = Some(Elimination {
                    block: pivot.rows_block(edge.clone()),
                    rhs: forward.1.rows(edge.start, edge.len()).into_owned(),
                });
            }
            nodes[b] = Some(NodeSolve {
                pivot,
                forward,
                edge,
            });
        }
        let mut swept = Swept {
            du: vec![DVector::zeros(0); n],
            edges: vec![DVector::zeros(0); topology.edges().len()],
        };
        // Parents before children.
        for &b in topology.preorder() {
            let node = nodes[b].take()?;
            let toward = topology.parent(b).zip(topology.slot(b));
            let (u, l) = match toward.and_then(|(p, j)| Some((p, self.sens[p].to_children.get(j)?)))
            {
                Some((p, f)) => {
                    // The parent's change of its coupled quantities.
                    let q = f * &swept.du[p];
                    node.pivot.substitute(node.forward, node.edge.clone(), &q)
                }
                None => node.forward,
            };
            if let Some(edge) = topology.edge_of(b) {
                swept.edges[edge] = l.rows(node.edge.start, node.edge.len()).into_owned();
            }
            swept.du[b] = u;
        }
        Some(swept)
    }
}
