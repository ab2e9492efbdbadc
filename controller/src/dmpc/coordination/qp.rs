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

/// The most interior-point iterations (Newton systems) of one QP.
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

/// A negative eigenvalue λ of a building's W whose pivot must be made
/// convex becomes this × |λ| ([`Convexity`]): positive, so the pivot is
/// convex, and small, so the step still goes far along the direction of
/// negative curvature (mirroring it, 1, gave a step a tenth as long).
/// Measured on the paper's `dmpc-24h` under ALADIN: 1 → 91.7 % of the steps
/// within 1 % of CMPC, 0.1 → 94.8 %, 0.01 → 96.9 % (but `line-30`'s worst
/// discomfort 7 % above CMPC's).
const CURVATURE_KEPT: f64 = 0.1;

/// The Newton systems of one QP whose convexity correction is chosen
/// afresh ([`Convexity`]).
const FRESH_SYSTEMS: usize = 10;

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
    /// Interior-point iterations: Newton systems factorized and solved.
    pub sweeps: usize,
    /// Buildings whose pivot needed an inertia correction in the last
    /// Newton system.
    pub regularized: usize,
}

/// A building's factorized pivot, kept for the solve of its Newton system.
struct NodeFactor {
    pivot: Pivot,
    /// The right-hand side of its rows: 0 on its mass balances, the
    /// edge's target on the rows of the edge to its parent.
    r_l: DVector<f64>,
    /// Where its edge rows sit among its rows.
    edge: std::ops::Range<usize>,
}

/// One solve's solution: every building's inputs and every edge's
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

/// How the buildings' pivots were made convex: first the negative
/// curvature of a building's W made small and positive (W + C has W's
/// eigenvectors, and its positive eigenvalues: the directions of positive
/// curvature keep their Newton step), then, if that is not enough, a shift
/// δ I. For the first [`FRESH_SYSTEMS`] Newton systems of a QP the
/// correction is chosen afresh: a building's barrier terms G^T (z/t) G
/// grow on the inequalities the QP makes active, and often give its pivot
/// the right inertia by themselves, so that the QP's solution is the
/// exact one. Then it is kept (and only raised), so that the interior
/// point solves one QP to the end.
struct Convexity {
    /// Every building's C, computed once per QP when first needed.
    corrections: Vec<Option<DMatrix<f64>>>,
    corrected: Vec<bool>,
    shifts: Vec<f64>,
}

impl Convexity {
    fn new(buildings: usize) -> Self {
        Convexity {
            corrections: vec![None; buildings],
            corrected: vec![false; buildings],
            shifts: vec![0.0; buildings],
        }
    }

    /// No correction (the C stay computed).
    fn reset(&mut self) {
        self.corrected.fill(false);
        self.shifts.fill(0.0);
    }

    /// Buildings whose pivot is changed.
    fn regularized(&self) -> usize {
        (0..self.shifts.len())
            .filter(|&b| {
                self.shifts[b] > 0.0
                    || (self.corrected[b]
                        && self.corrections[b].as_ref().is_some_and(|c| c.amax() > 0.0))
            })
            .count()
    }
}

/// C with W + C = V Λ' Vᵀ for W = V Λ Vᵀ, every negative eigenvalue λ
/// replaced by [`CURVATURE_KEPT`] |λ| (zero if W has no negative
/// eigenvalue).
fn curvature_correction(w: &DMatrix<f64>) -> DMatrix<f64> {
    let k = w.nrows();
    let eigen = nalgebra::SymmetricEigen::new((w + w.transpose()) * 0.5);
    let mut c = DMatrix::zeros(k, k);
    for (i, value) in eigen.eigenvalues.iter().enumerate() {
        if *value < 0.0 {
            let v = eigen.eigenvectors.column(i);
            c += (v * v.transpose()) * (-(1.0 + CURVATURE_KEPT) * value);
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
    /// Every interior-point iteration factorizes its Newton system (one
    /// elimination sweep of the pivots) and solves it (one elimination
    /// sweep of vectors and one substitution sweep).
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
        let mut convexity = Convexity::new(n);
        let mean_zt = |z: &[DVector<f64>], t: &[DVector<f64>]| {
            let sum: f64 = z.iter().zip(t).map(|(z, t)| z.dot(t)).sum();
            sum / total.max(1) as f64
        };
        let start = mean_zt(&z, &t);
        let mut sweeps = 0;
        loop {
            let tau = CENTERING * mean_zt(&z, &t);
            let ratios: Vec<DVector<f64>> =
                z.iter().zip(&t).map(|(z, t)| z.component_div(t)).collect();
            // Every building's pivot block with its inequalities eliminated.
            let blocks: Vec<DMatrix<f64>> = (0..n)
                .map(|b| {
                    let g = &data[b].0;
                    let mut a =
                        &self.sens[b].w + g.transpose() * DMatrix::from_diagonal(&ratios[b]) * g;
                    for i in 0..a.nrows() {
                        a[(i, i)] += self.sigma;
                    }
                    a
                })
                .collect();
            if sweeps < FRESH_SYSTEMS {
                convexity.reset();
            }
            let nodes = self.factor(blocks, &mut convexity)?;
            sweeps += 1;
            let r_u: Vec<DVector<f64>> = (0..n)
                .map(|b| {
                    let (g, h) = &data[b];
                    let inner = t[b].map(|v| tau / v) + ratios[b].component_mul(&(&t[b] - h));
                    -&self.sens[b].g - g.transpose() * inner
                })
                .collect();
            let swept = self.solve_with(&nodes, r_u);
            // The inequalities' steps and the common step length.
            let mut steps = Vec::with_capacity(n);
            let mut alpha: f64 = 1.0;
            for b in 0..n {
                let (g, h) = &data[b];
                let dt = h - &t[b] - g * &swept.du[b];
                let dz = t[b].map(|v| tau / v) - &z[b] - ratios[b].component_mul(&dt);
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

    /// Factorizes one Newton system by the elimination sweep from the
    /// leaves to the root, every building's block `blocks[b]` with its mass
    /// balances and the rows of the edge to its parent: a building takes
    /// its children's edge blocks −Fᵀ B F into its own and sends its
    /// parent its edge's block B of its pivot's inverse. A building whose
    /// pivot does not have the inertia of a convex problem makes its W's
    /// negative curvature small and positive, then adds δ I (raised until it does:
    /// [`Convexity`]). None if that fails.
    fn factor(
        &self,
        mut blocks: Vec<DMatrix<f64>>,
        convexity: &mut Convexity,
    ) -> Option<Vec<NodeFactor>> {
        let n = self.sens.len();
        let delta_edge = 1.0 / self.slack_penalty;
        let delta_local = 1e-9 * delta_edge;
        let topology = self.topology;
        let mut up: Vec<Option<DMatrix<f64>>> = vec![None; n];
        let mut nodes: Vec<Option<NodeFactor>> = (0..n).map(|_| None).collect();
        // Children before parents: building b's edge to its parent is
        // edge `edge_of(b)`; on a line b's parent is b − 1 over edge b − 1.
        for &b in topology.preorder().iter().rev() {
            let s = &self.sens[b];
            let mut a = std::mem::replace(&mut blocks[b], DMatrix::zeros(0, 0));
            let k = a.nrows();
            for (&c, f) in topology.children(b).iter().zip(&s.to_children) {
                if let Some(block) = up[c].as_ref() {
                    a -= f.transpose() * block * f;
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
                if convexity.corrected[b] {
                    if let Some(c) = &convexity.corrections[b] {
                        trial += c;
                    }
                }
                if convexity.shifts[b] > 0.0 {
                    trial += DMatrix::identity(k, k) * convexity.shifts[b];
                }
                if let Ok(p) = Pivot::new(&trial, e.clone(), d.clone()) {
                    pivot = Some(p);
                    break;
                }
                if !convexity.corrected[b] {
                    convexity.corrected[b] = true;
                    if convexity.corrections[b].is_none() {
                        convexity.corrections[b] = Some(curvature_correction(&s.w));
                    }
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
            let edge = local..rows;
            if topology.parent(b).is_some() {
                up[b] = Some(pivot.rows_block(edge.clone()));
            }
            nodes[b] = Some(NodeFactor { pivot, r_l, edge });
        }
        nodes.into_iter().collect()
    }

    /// Solves a factorized Newton system for the buildings' input
    /// right-hand sides `r_u`: the elimination sweep of vectors from the
    /// leaves to the root (a building sends its parent its edge's part of
    /// its forward solution), and the substitution back (a parent sends its
    /// children the change of its coupled quantities).
    fn solve_with(&self, nodes: &[NodeFactor], mut r_u: Vec<DVector<f64>>) -> Swept {
        let n = nodes.len();
        let topology = self.topology;
        let mut forward: Vec<(DVector<f64>, DVector<f64>)> =
            vec![(DVector::zeros(0), DVector::zeros(0)); n];
        for &b in topology.preorder().iter().rev() {
            let node = &nodes[b];
            let mut r = std::mem::replace(&mut r_u[b], DVector::zeros(0));
            for (&c, f) in topology.children(b).iter().zip(&self.sens[b].to_children) {
                let child = &nodes[c];
                r -= f.transpose() * forward[c].1.rows(child.edge.start, child.edge.len());
            }
            forward[b] = node.pivot.solve_vector(&r, &node.r_l);
        }
        let mut swept = Swept {
            du: vec![DVector::zeros(0); n],
            edges: vec![DVector::zeros(0); topology.edges().len()],
        };
        // Parents before children.
        for &b in topology.preorder() {
            let node = &nodes[b];
            let own = std::mem::replace(&mut forward[b], (DVector::zeros(0), DVector::zeros(0)));
            let toward = topology.parent(b).zip(topology.slot(b));
            let (u, l) = match toward.and_then(|(p, j)| Some((p, self.sens[p].to_children.get(j)?)))
            {
                Some((p, f)) => {
                    // The parent's change of its coupled quantities.
                    let q = f * &swept.du[p];
                    node.pivot.substitute(own, node.edge.clone(), &q)
                }
                None => own,
            };
            if let Some(edge) = topology.edge_of(b) {
                swept.edges[edge] = l.rows(node.edge.start, node.edge.len()).into_owned();
            }
            swept.du[b] = u;
        }
        swept
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
        };
        let topology = Topology::line(1);
        let qp = CoupledQp {
            topology: &topology,
            sens: std::slice::from_ref(&sens),
            mismatch: &[],
            duals: &[],
            slack_penalty: 1e5,
            sigma: 0.0,
            steps: 1,
        };
        let step = qp.solve().expect("a convex pivot");
        assert!((step.du[0][1] - 1.0).abs() < 1e-6, "{}", step.du[0]);
        assert!((step.du[0][0] + 0.5).abs() < 1e-6, "{}", step.du[0]);
        assert_eq!(step.regularized, 0);
        assert!(step.sweeps < MAX_SWEEPS);
    }
}
