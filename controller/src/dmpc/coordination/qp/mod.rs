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
//! elimination sweep from the leaves to the network's center and one
//! substitution sweep back ([`Pivot`], [`Elimination`]): a building
//! eliminates its inputs, its mass balances and the rows of its edge toward
//! the center and sends its neighbour there the edge's block of its inverse
//! and a vector (4K × 4K, 4K); that neighbour sends back the change of its
//! coupled quantities. The sweeps run on threads, each building as soon as
//! those it waits for are done ([`Elimination::sweep`]). Its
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

use std::sync::Mutex;

use nalgebra::{DMatrix, DVector};

mod convexity;
mod elimination;
mod interior;
mod reduction;

use convexity::{curvature_correction, Convexity, NodeConvexity};
pub(super) use elimination::Elimination;
use elimination::{into_inner, lock, Toward};
use interior::{boundary, refused_for, Direction, Interior, FAR_OPS};
use reduction::Reduction;

use crate::dmpc::carrier::{Carrier, Kind, Reduce};
use crate::dmpc::subproblem::{Coupling, Sensitivity};
use crate::nmpc::qp_structure::{
    add_symmetric, nonzero_columns, subtract_on, update_entries, Entries, SPARSE_ROW,
};
use crate::nmpc::{Pivot, PivotRows, SparseRows};
use models::Topology;

/// The most interior-point iterations (Newton systems) of one QP; a QP
/// that has not settled by then gives its last iterate as the step, and
/// ALADIN's own acceptance judges it. Most QPs settle within 20 systems.
/// Those that do not are mostly QPs whose buildings' corrections come and
/// go ([`Convexity`]), and their later systems hardly move the step: with
/// a cap of 100, `line-100`'s longest step (the scarcity transition) spent
/// 100 of its 188 systems in one QP. Measured over the seven validation
/// runs (`line-10`, `-30`, `-100`, `tree-7`, `-40`, the paper's `dmpc-10h`
/// and `dmpc-24h` under ALADIN), each run three times with the stopping
/// tolerance 0.0045, 0.005 and 0.0055 K (a run's Newton systems move by up
/// to ±40 % with any perturbation), the Newton systems in all at a cap of
/// 100 / 50 / 40 / 30: `line-100` 4989 / 4508 / 4704 / 4419, `tree-40`
/// 13252 / 8046 / 8720 / 7971, `dmpc-24h` 21837 / 17208 / 16536 / 15470,
/// `dmpc-10h` 8679 / 5933 / 5800 / 5088, and fewer or as many on the three
/// others, with as many rounds at most in a step (`tree-40` 13–18 at 100,
/// 14–16 at 30). Measured again since (2026-12-25, the local steps started
/// from the center): `tree-40`'s scarcity step (2.75 h), every QP of it at
/// a cap of 30, reached the limit of 30 rounds at two of those three
/// tolerances (30 / 23 / 30 rounds, and so with the local steps started
/// from their plans), against 16 / 22 / 25 at a cap of 60; the street of
/// 1000's later steps took 3.6–3.9 s against 3.9–4.3 s, its QPs the same
/// 13 systems. With the oracle, a cap of 60 keeps every criterion of SPEC
/// §6.3 (README) and of issue 28.
pub(super) const MAX_SWEEPS: usize = 60;

/// The most buildings whose correction one Newton system forces.
const MAX_FORCED_PER_SYSTEM: usize = 3;

/// The initial slack of an inequality active at the local solution.
const T_START: f64 = 0.1;

/// The initial complementarity z t of every inequality is this × the
/// largest entry of the buildings' gradients g (at least 1; one scalar
/// gathered along the tree): an inequality active at the local solution
/// (slack [`T_START`]) starts with a multiplier as large as that entry,
/// the size a gradient's multiplier at a bound has. With a fixed z t = 100
/// instead (g is about 3e5 on `line-100`), the first 8–18 Newton systems
/// of a QP took steps of 1e-6–1e-2 while the mean z t rose to about 1e4:
/// 3070 systems over `line-100`, 2127 with this start.
const ZT_START: f64 = T_START;

/// The interior point has settled once the mean complementarity is this ×
/// its start (and the step was longer than a half): about 1e-7 on
/// `line-100`, where the fixed start's 1e-9 × 100 stopped before.
const ZT_SETTLED: f64 = 1e-12;

/// The fewest buildings whose sweeps run their branches on threads (a
/// thread costs about 60 µs to start, a building's pivot about as much).
const PARALLEL_SWEEP_BUILDINGS: usize = 24;

/// The QP's data: the buildings' sensitivities, every edge's mismatch and
/// multipliers, the coupling slack's penalty μ and the Levenberg term σ.
/// A building computes its own part only where the `carrier` hosts it:
/// the others' sensitivities are [`Sensitivity::empty`] there, and what
/// the sweeps need of them arrives as messages.
pub(super) struct CoupledQp<'a> {
    pub topology: &'a Topology,
    pub elimination: &'a Elimination,
    pub sens: &'a [Sensitivity],
    /// Every edge's mismatch and multipliers (those of the hosted
    /// buildings' edges).
    pub mismatch: &'a [Coupling],
    pub duals: &'a [Coupling],
    pub slack_penalty: f64,
    pub sigma: f64,
    pub steps: usize,
    /// Threads for the branches of the sweeps.
    pub threads: usize,
    /// What carries the sweeps' messages and the interior point's scalars.
    pub carrier: &'a dyn Carrier,
    /// Whether the buildings at the ends of branches take their step on
    /// their free inputs ([`Reduction`], ALADIN's `eliminate_balances`).
    pub eliminate_balances: bool,
}

/// The QP as its interior point solves it: [`CoupledQp`]'s, with every
/// reduced building's sensitivities on its free inputs ([`Reduction`]).
struct Qp<'a> {
    topology: &'a Topology,
    elimination: &'a Elimination,
    sens: Vec<&'a Sensitivity>,
    /// The sensitivities on every input: the interior point starts from
    /// their gradients' largest entry (the reduced ones' is smaller, and
    /// the first QP of the street of 1000 took 46 Newton systems from it
    /// instead of 31).
    unreduced: &'a [Sensitivity],
    /// Every building's reduction, if it has one.
    reductions: &'a [Option<Reduction>],
    mismatch: &'a [Coupling],
    duals: &'a [Coupling],
    slack_penalty: f64,
    sigma: f64,
    steps: usize,
    threads: usize,
    carrier: &'a dyn Carrier,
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
    /// Directions refused beyond [`interior::BLOWUP`] (each one more factorization
    /// and two more solves).
    pub refused: usize,
}

/// A building's rows in its pivot, the same in every Newton system of a QP.
struct NodeRows {
    rows: PivotRows,
    /// The right-hand side of its rows: 0 on its mass balances, the
    /// edge's target on the rows of its edge toward the center.
    r_l: DVector<f64>,
    /// Where its edge rows sit among its rows.
    edge: std::ops::Range<usize>,
    /// Its inequalities G by their nonzero coefficients.
    inequalities: SparseRows,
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

/// A coupling as the floats of a message (quantities in [`Coupling`]
/// order, then steps).
pub(in crate::dmpc) fn flat_coupling(c: &Coupling) -> Vec<f64> {
    c.as_array().into_iter().flatten().copied().collect()
}

/// The coupling of a message's floats ([`flat_coupling`]) over `steps`
/// steps.
pub(in crate::dmpc) fn unflat_coupling(v: &[f64], steps: usize) -> Coupling {
    Coupling::from_array(std::array::from_fn(|q| {
        v[q * steps..(q + 1) * steps].to_vec()
    }))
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

/// Threads for the branches of a sweep over `buildings`: one below
/// [`PARALLEL_SWEEP_BUILDINGS`], where starting the threads costs more than
/// the work they share, else `threads`.
fn sweep_threads(buildings: usize, threads: usize) -> usize {
    if buildings < PARALLEL_SWEEP_BUILDINGS {
        1
    } else {
        threads
    }
}

impl CoupledQp<'_> {
    /// Solves the QP; None if a building's pivot cannot be made convex.
    /// With `eliminate_balances`, a building at the end of a branch (no
    /// neighbour away from the center, no structure) takes its step on the
    /// inputs its mass balances leave free ([`Reduction`]): its pivot then
    /// has its edge's rows only.
    pub fn solve(&self) -> Option<QpSolution> {
        let n = self.sens.len();
        let reductions: Vec<Option<Reduction>> = if self.eliminate_balances {
            let hosts = |b: usize| self.carrier.hosts(b);
            let threads = sweep_threads(n, self.threads);
            self.elimination
                .sweep(Toward::Center, threads, hosts, |b| {
                    let s = &self.sens[b];
                    let leaf =
                        self.elimination.down[b].is_empty() && self.elimination.up[b].is_some();
                    (leaf && s.structure.is_none())
                        .then(|| Reduction::of(s))
                        .flatten()
                })
                .into_iter()
                .map(Option::flatten)
                .collect()
        } else {
            (0..n).map(|_| None).collect()
        };
        let qp = Qp {
            topology: self.topology,
            elimination: self.elimination,
            sens: (0..n)
                .map(|b| {
                    reductions[b]
                        .as_ref()
                        .map_or(&self.sens[b], Reduction::sensitivity)
                })
                .collect(),
            unreduced: self.sens,
            reductions: &reductions,
            mismatch: self.mismatch,
            duals: self.duals,
            slack_penalty: self.slack_penalty,
            sigma: self.sigma,
            steps: self.steps,
            threads: self.threads,
            carrier: self.carrier,
        };
        let mut solution = qp.solve()?;
        for (du, reduction) in solution.du.iter_mut().zip(&reductions) {
            if let Some(r) = reduction {
                *du = r.inputs(du);
            }
        }
        Some(solution)
    }
}

impl Qp<'_> {
    /// Solves the QP; None if a building's pivot cannot be made convex.
    /// Every interior-point iteration factorizes its Newton system (one
    /// elimination sweep of the pivots) and solves it twice (each one
    /// elimination sweep of vectors and one substitution sweep): Mehrotra's
    /// predictor (the affine direction, z t → 0) and corrector (z t → σ μ
    /// less the predictor's second-order term, σ = (μ_aff/μ)³). With a
    /// fixed centering (z t → 0.1 μ) instead, the first QP of `line-100`
    /// crawled at step lengths 1e-3–1e-6 to [`MAX_SWEEPS`]; the corrector
    /// costs a quarter more per iteration; with the bound below it took
    /// 32 % fewer iterations over `line-100` (3070 against 4529), and with
    /// the start scaled to the gradients ([`ZT_START`]) 2127.
    ///
    /// A direction that moves a building's inputs by more than
    /// [`interior::BLOWUP`] is refused: that building's
    /// curvature correction is forced to the QP's end and the system
    /// factorized again.
    pub fn solve(&self) -> Option<QpSolution> {
        let n = self.sens.len();
        let hosted: Vec<usize> = (0..n).filter(|&b| self.carrier.hosts(b)).collect();
        let data: Vec<(DMatrix<f64>, DVector<f64>)> =
            self.sens.iter().map(|s| inequalities(s)).collect();
        let mut du: Vec<DVector<f64>> = self
            .sens
            .iter()
            .map(|s| DVector::zeros(s.w.nrows()))
            .collect();
        let t: Vec<DVector<f64>> = data
            .iter()
            .map(|(_, h)| h.map(|v| v.max(T_START)))
            .collect();
        // The largest gradient entry and the inequalities in all, over
        // every building.
        let start_values = self.carrier.reduce(
            &[Reduce::Max(1.0), Reduce::Sum],
            hosted
                .iter()
                .map(|&b| (b, vec![self.unreduced[b].g.amax(), data[b].1.len() as f64]))
                .collect(),
        );
        let gradient = start_values[0];
        // A count of inequalities, exact in an f64.
        let total = start_values[1] as usize;
        let zt = ZT_START * gradient;
        let z: Vec<DVector<f64>> = t.iter().map(|t| t.map(|v| zt / v)).collect();
        let mut point = Interior {
            data: &data,
            t,
            z,
            total,
        };
        let mut lambda: Vec<DVector<f64>> = self.duals.iter().map(flat).collect();
        let mut convexity = Convexity::new(n);
        let mut forced = vec![false; n];
        let mut refused = 0;
        let rows: Vec<NodeRows> = (0..n).map(|b| self.node_rows(b)).collect();
        // The predictor's targets: z t = 0.
        let zeros: Vec<DVector<f64>> = point.t.iter().map(|t| DVector::zeros(t.len())).collect();
        let start = self.mean_zt(&point, &hosted);
        let mut mu = start;
        let mut sweeps = 0;
        loop {
            if crate::stop::requested() {
                break;
            }
            let ratios: Vec<DVector<f64>> = point
                .z
                .iter()
                .zip(&point.t)
                .map(|(z, t)| z.component_div(t))
                .collect();
            sweeps += 1;
            let mut refactorized = 0;
            let Direction {
                swept,
                steps,
                alpha,
            } = loop {
                convexity.reset(&forced, |b| self.carrier.hosts(b), |b| self.correction(b));
                let pivots = self.factor(&rows, &ratios, &mut convexity);
                // Whether every pivot could be made convex joins the
                // affine direction's step length in one reduction: a
                // failed pivot's messages are NaN, its direction unused.
                let (affine, convex) = self.direction(
                    &rows,
                    &pivots,
                    &point,
                    &ratios,
                    &zeros,
                    &[Reduce::Min(1.0)],
                    |b, _| vec![f64::from(u8::from(pivots[b].is_some()))],
                );
                if convex[0] < 1.0 {
                    return None;
                }
                let mu_affine = self.carrier.reduce(
                    &[Reduce::Sum],
                    hosted
                        .iter()
                        .map(|&b| (b, vec![point.zt_after(b, &affine.steps[b], affine.alpha)]))
                        .collect(),
                )[0] / point.total.max(1) as f64;
                let sigma = (mu_affine / mu.max(f64::MIN_POSITIVE)).powi(3).min(1.0);
                let targets: Vec<DVector<f64>> = affine
                    .steps
                    .iter()
                    .map(|(dt, dz)| dt.component_mul(dz).map(|v| sigma * mu - v))
                    .collect();
                // The building that moves farthest joins the corrector's
                // step length in one reduction.
                let (direction, far) = self.direction(
                    &rows,
                    &pivots,
                    &point,
                    &ratios,
                    &targets,
                    &FAR_OPS,
                    |b, swept| interior::far(swept, &du, b),
                );
                match refused_for(&far) {
                    Some(b) if !forced[b] && refactorized < MAX_FORCED_PER_SYSTEM => {
                        forced[b] = true;
                        refactorized += 1;
                        refused += 1;
                    }
                    _ => break direction,
                }
            };
            for (b, (dt, dz)) in steps.into_iter().enumerate() {
                if !self.carrier.hosts(b) {
                    continue;
                }
                let change = &swept.du[b] - &du[b];
                du[b] += change * alpha;
                point.t[b] += dt * alpha;
                point.z[b] += dz * alpha;
            }
            for &b in &hosted {
                if let Some((_, e)) = self.elimination.up[b] {
                    let l = &mut lambda[e];
                    let change = &swept.edges[e] - &*l;
                    *l += change * alpha;
                }
            }
            mu = self.mean_zt(&point, &hosted);
            let settled = mu <= ZT_SETTLED * start && alpha > 0.5;
            if settled || sweeps == MAX_SWEEPS || total == 0 || self.carrier.broken() {
                break;
            }
        }
        let regularized = self.carrier.reduce(
            &[Reduce::Sum],
            hosted
                .iter()
                .map(|&b| (b, vec![f64::from(u8::from(convexity.is_regularized(b)))]))
                .collect(),
        )[0] as usize;
        self.share_multipliers(&hosted, &mut lambda);
        Some(QpSolution {
            du,
            lambda: lambda.iter().map(|l| unflat(l, self.steps)).collect(),
            sweeps,
            regularized,
            refused,
        })
    }

    /// The mean complementarity z t over every building.
    fn mean_zt(&self, point: &Interior<'_>, hosted: &[usize]) -> f64 {
        let sum = self.carrier.reduce(
            &[Reduce::Sum],
            hosted.iter().map(|&b| (b, vec![point.zt(b)])).collect(),
        )[0];
        sum / point.total.max(1) as f64
    }

    /// Every edge's λ_QP, from the building that computed it (the one
    /// farther from the center) to the other one.
    fn share_multipliers(&self, hosted: &[usize], lambda: &mut [DVector<f64>]) {
        let order = self.elimination;
        for &b in hosted {
            if let Some((p, e)) = order.up[b] {
                self.carrier
                    .send(b, p, Kind::Multipliers, lambda[e].as_slice().to_vec());
            }
        }
        let m = 4 * self.steps;
        for &b in hosted {
            for &(c, e) in &order.down[b] {
                let got = self.carrier.receive(c, b, Kind::Multipliers, m);
                lambda[e] = DVector::from_vec(got);
            }
        }
    }

    /// The Newton direction of a factorized system (`pivots`) at `point`
    /// for complementarity targets `targets` (z t = targets, linearized),
    /// its step length reduced over the buildings together with their
    /// values `also(b, swept)` by `ops` (those results returned after the
    /// direction: one reduction instead of two).
    #[allow(clippy::too_many_arguments)]
    fn direction(
        &self,
        rows: &[NodeRows],
        pivots: &[Option<Pivot>],
        point: &Interior<'_>,
        ratios: &[DVector<f64>],
        targets: &[DVector<f64>],
        ops: &[Reduce],
        also: impl Fn(usize, &Swept) -> Vec<f64>,
    ) -> (Direction, Vec<f64>) {
        // Building b's right-hand side, and its inequalities' step once its
        // inputs' step is known: each on the thread of its sweep.
        let r_u = |b: usize| {
            let (g, h) = &point.data[b];
            let t = &point.t[b];
            let inner = targets[b].component_div(t) + ratios[b].component_mul(&(t - h));
            -&self.sens[b].g - g.tr_mul(&inner)
        };
        let step = |b: usize, du: &DVector<f64>| {
            let (g, h) = &point.data[b];
            let (t, z) = (&point.t[b], &point.z[b]);
            let dt = h - t - g * du;
            let dz = targets[b].component_div(t) - z - ratios[b].component_mul(&dt);
            let alpha = boundary(t, &dt).min(boundary(z, &dz));
            (dt, dz, alpha)
        };
        let (swept, per_building) = self.solve_with(rows, pivots, r_u, step);
        let mut steps = Vec::with_capacity(per_building.len());
        let mut lengths = Vec::new();
        for (b, found) in per_building.into_iter().enumerate() {
            let (dt, dz, a) = found.unwrap_or_else(|| (DVector::zeros(0), DVector::zeros(0), 1.0));
            if self.carrier.hosts(b) {
                let mut values = vec![a];
                values.extend(also(b, &swept));
                lengths.push((b, values));
            }
            steps.push((dt, dz));
        }
        let all_ops: Vec<Reduce> = std::iter::once(Reduce::Min(1.0))
            .chain(ops.iter().copied())
            .collect();
        let mut reduced = self.carrier.reduce(&all_ops, lengths);
        let alpha = reduced.remove(0);
        (
            Direction {
                swept,
                steps,
                alpha,
            },
            reduced,
        )
    }

    /// Building b's curvature correction: its W's ([`curvature_correction`]),
    /// or for a reduced building its full W's on its free inputs, Zᵀ C Z
    /// (the correction its pivot took with its mass balances as rows).
    fn correction(&self, b: usize) -> DMatrix<f64> {
        match &self.reductions[b] {
            Some(r) => r.on_free_inputs(&curvature_correction(&self.unreduced[b].w)),
            None => curvature_correction(&self.sens[b].w),
        }
    }

    /// Threads for the branches of a sweep ([`sweep_threads`]).
    fn sweep_threads(&self) -> usize {
        sweep_threads(self.sens.len(), self.threads)
    }

    /// Building b's coefficients in the coupling rows of edge e, with
    /// their sign: −(its rows to its parent) if it is the edge's child,
    /// +(its rows to that child) if it is the parent.
    fn coefficient(&self, b: usize, e: usize) -> (f64, &DMatrix<f64>) {
        let (p, c) = self.topology.edges()[e];
        if b == c {
            let rows = self.sens[c].to_parent.as_ref();
            (-1.0, rows.expect("a child has rows to its parent"))
        } else {
            let slot = self.topology.slot(c).expect("a child has a slot");
            (1.0, &self.sens[p].to_children[slot])
        }
    }

    /// Factorizes one Newton system by the elimination sweep from the
    /// leaves to the center ([`Elimination::sweep`], on threads),
    /// every building's block ([`Self::block`], from its inequalities'
    /// z/t `ratios[b]`) with its rows `rows[b]` (its mass balances and the
    /// rows of its edge toward the center): a building takes its outer
    /// neighbours' edge blocks −Fᵀ B F into its own and sends its inner
    /// neighbour its edge's block B of its pivot's inverse. A building
    /// whose pivot does not have the inertia of a convex problem makes its
    /// W's negative curvature small and positive, then adds δ I (raised
    /// until it does: [`Convexity`]). A hosted building's pivot is None
    /// where that fails (there or farther from the center); the caller
    /// learns whether any did in its next reduction.
    fn factor(
        &self,
        rows: &[NodeRows],
        ratios: &[DVector<f64>],
        convexity: &mut Convexity,
    ) -> Vec<Option<Pivot>> {
        let slots: Vec<Mutex<NodeConvexity>> = std::mem::take(&mut convexity.0)
            .into_iter()
            .map(Mutex::new)
            .collect();
        let carrier = self.carrier;
        let nodes = self.elimination.sweep(
            Toward::Center,
            self.sweep_threads(),
            |b| carrier.hosts(b),
            |b| {
                let mut conv = lock(&slots[b]);
                self.factor_node(b, &rows[b], &ratios[b], &mut conv)
            },
        );
        convexity.0 = slots.into_iter().map(into_inner).collect();
        nodes.into_iter().map(Option::flatten).collect()
    }

    /// Building b's pivot block: W + Gᵀ diag(z/t) G + σ I, its
    /// inequalities G eliminated, each term built from the row's nonzeros
    /// only (`rows.inequalities`).
    fn block(&self, b: usize, rows: &NodeRows, ratios: &DVector<f64>) -> DMatrix<f64> {
        let mut a = self.sens[b].w.clone();
        rows.inequalities.add_weighted_gram(&mut a, ratios);
        for i in 0..a.nrows() {
            a[(i, i)] += self.sigma;
        }
        a
    }

    /// One building's pivot: its block ([`Self::block`], from its
    /// inequalities' z/t `ratios`) with its outer neighbours' edge blocks
    /// −Fᵀ B F taken in (their messages), made convex by its own correction
    /// `conv` ([`NodeConvexity::pivot`]); it sends its inner neighbour its
    /// edge's block (none at the center), or a block of NaN if it failed,
    /// or an outer neighbour did: None then. A building with a structure
    /// (a split node of many children) takes the pivot by it while it
    /// needs no correction ([`Self::structured_pivot`]).
    fn factor_node(
        &self,
        b: usize,
        rows: &NodeRows,
        ratios: &DVector<f64>,
        conv: &mut NodeConvexity,
    ) -> Option<Pivot> {
        let m = 4 * self.steps;
        let mut outer = Vec::with_capacity(self.elimination.down[b].len());
        let mut failed = false;
        for &(c, e) in &self.elimination.down[b] {
            let block = DMatrix::from_vec(m, m, self.carrier.receive(c, b, Kind::Block, m * m));
            failed |= block.iter().any(|v| v.is_nan());
            outer.push((e, block));
        }
        let pivot = if failed {
            None
        } else {
            conv.is_plain()
                .then(|| self.structured_pivot(b, rows, ratios, &outer))
                .flatten()
                .or_else(|| {
                    let mut a = self.block(b, rows, ratios);
                    // A wide node's neighbours reach few of its columns
                    // each (a star's center: about 20 of 1200): their
                    // updates go on those, as in its structured pivot,
                    // instead of n² each.
                    let wide = self.sens[b].structure.is_some();
                    for (e, block) in &outer {
                        let (_, f) = self.coefficient(b, *e);
                        if wide {
                            add_symmetric(&mut a, &update_entries(f, block).1);
                        } else {
                            // (Fᵀ B) F on F's nonzero columns: bit for
                            // bit the dense product.
                            let columns = nonzero_columns(f);
                            let fc = f.select_columns(&columns);
                            subtract_on(&mut a, &columns, &(fc.transpose() * block * &fc));
                        }
                    }
                    let a = (&a + a.transpose()) * 0.5;
                    conv.pivot(a, || self.correction(b), &rows.rows)
                })
        };
        if let Some((p, _)) = self.elimination.up[b] {
            let block = pivot.as_ref().map_or_else(
                || vec![f64::NAN; m * m],
                |pivot| pivot.rows_block(rows.edge.clone()).as_slice().to_vec(),
            );
            self.carrier.send(b, p, Kind::Block, block);
        }
        pivot
    }

    /// Building b's pivot taken by its structure, without its dense block:
    /// W = D + V Q Vᵀ ([`Sensitivity::structure`]), its barrier terms (a
    /// row of few nonzeros into D, the others of low rank), σ I, and every
    /// outer neighbour's update −Fᵀ B F (`outer`: its edge and block) on
    /// the columns F touches (its own copies of that neighbour's quantities, and the inputs every
    /// neighbour's rows touch, such as the supply temperature's: those
    /// are the hub, eliminated last, `Structured::split_hub`). None if the
    /// building has no structure or the pivot has not the inertia of a
    /// convex problem by it (the dense path then corrects it).
    fn structured_pivot(
        &self,
        b: usize,
        rows: &NodeRows,
        ratios: &DVector<f64>,
        outer: &[(usize, DMatrix<f64>)],
    ) -> Option<Pivot> {
        let structure = self.sens[b].structure.as_ref()?;
        let n = self.sens[b].w.nrows();
        let mut extra: Entries = Vec::new();
        if self.sigma != 0.0 {
            extra.extend((0..n).map(|i| ((i, i), self.sigma)));
        }
        let mut dense_rows = Vec::new();
        for (row, &ratio) in rows.inequalities.rows().iter().zip(ratios.iter()) {
            if row.len() <= SPARSE_ROW {
                for &(i, gi) in row {
                    for &(j, gj) in row.iter().filter(|(j, _)| i <= *j) {
                        extra.push(((i, j), ratio * gi * gj));
                    }
                }
            } else if !row.is_empty() {
                dense_rows.push((row, ratio));
            }
        }
        let mut touched = vec![0usize; n];
        for (e, block) in outer {
            let (_, f) = self.coefficient(b, *e);
            let (columns, entries) = update_entries(f, block);
            columns.iter().for_each(|&i| touched[i] += 1);
            extra.extend(entries);
        }
        let mut a = structure.structured(extra);
        if !dense_rows.is_empty() {
            let mut u = DMatrix::zeros(n, dense_rows.len());
            for (c, (row, _)) in dense_rows.iter().enumerate() {
                for &(i, gi) in row.iter() {
                    u[(i, c)] = gi;
                }
            }
            let weights = DVector::from_iterator(dense_rows.len(), dense_rows.iter().map(|r| r.1));
            let c_inv = weights.map(|v| if v == 0.0 { 0.0 } else { 1.0 / v });
            a.add_low_rank(
                &u,
                &DMatrix::from_diagonal(&weights),
                &DMatrix::from_diagonal(&c_inv),
            );
        }
        let hub: Vec<usize> = (0..n).filter(|&i| touched[i] > 1).collect();
        a.split_hub(&hub);
        // A pivot that needs a correction takes the dense path, whose
        // curvature correction (W's negative eigenvalues raised to a tenth
        // of their size) the structure has no cheap equal of: one
        // corrected in the metric of W's sparse part instead kept ALADIN
        // from meeting its rule within 30 rounds on a star of 50 leaves.
        Pivot::new_structured(&a, &rows.rows).ok()
    }

    /// Building b's rows in its pivot: its mass balances, then the rows of
    /// its edge toward the center (none at the center), with their
    /// regularization and right-hand side (none for a building not hosted).
    fn node_rows(&self, b: usize) -> NodeRows {
        let delta_edge = 1.0 / self.slack_penalty;
        let delta_local = 1e-9 * delta_edge;
        let s = &self.sens[b];
        let k = s.w.nrows();
        let local = s.equalities.nrows();
        let inner = self.elimination.up[b].filter(|_| self.carrier.hosts(b));
        let edge_rows = inner.map_or(0, |(_, e)| self.coefficient(b, e).1.nrows());
        let rows = local + edge_rows;
        let mut e = DMatrix::zeros(rows, k);
        let mut d = DVector::from_element(rows, delta_local);
        let mut r_l = DVector::zeros(rows);
        e.rows_mut(0, local).copy_from(&s.equalities);
        if let Some((_, edge)) = inner {
            let (sign, m) = self.coefficient(b, edge);
            e.rows_mut(local, edge_rows).copy_from(&(m * sign));
            d.rows_mut(local, edge_rows).fill(delta_edge);
            let target = flat(&self.mismatch[edge]) + flat(&self.duals[edge]) * delta_edge;
            r_l.rows_mut(local, edge_rows).copy_from(&(-target));
        }
        let inequalities = SparseRows::new(
            s.w.nrows(),
            s.inequalities.iter().map(|q| q.row.iter().copied()),
        );
        NodeRows {
            inequalities,
            rows: PivotRows::keeping(e, d, local..rows),
            r_l,
            edge: local..rows,
        }
    }

    /// Solves a factorized Newton system (the buildings' `pivots` over
    /// their `rows`) for their input right-hand sides `r_u(b)`: the
    /// elimination sweep of vectors from the leaves to the center (a
    /// building sends its inner neighbour its edge's part of its forward
    /// solution), and the substitution back (a building sends its outer
    /// neighbours the change of its coupled quantities), both on threads.
    /// A building's right-hand side is built, and `finish` run on
    /// its new inputs, on the thread that swept it: the result holds
    /// `finish`'s value for every building, in building order.
    fn solve_with<X: Send>(
        &self,
        rows: &[NodeRows],
        pivots: &[Option<Pivot>],
        r_u: impl Fn(usize) -> DVector<f64> + Sync,
        finish: impl Fn(usize, &DVector<f64>) -> X + Sync,
    ) -> (Swept, Vec<Option<X>>) {
        let n = pivots.len();
        let m = 4 * self.steps;
        let order = self.elimination;
        let carrier = self.carrier;
        type Forward = (DVector<f64>, DVector<f64>);
        // A building whose pivot failed sends NaN and its direction is
        // NaN (the QP is given up at the step length's reduction).
        let nan = |b: usize| {
            let k = self.sens[b].w.nrows();
            (
                DVector::from_element(k, f64::NAN),
                DVector::from_element(rows[b].r_l.len(), f64::NAN),
            )
        };
        // The forward solution of building b from its outer neighbours'
        // (their edge's part of it, their messages); its own edge's part
        // goes to its inner neighbour.
        let forward_of = |b: usize| {
            let mut r = r_u(b);
            for &(c, e) in &order.down[b] {
                let l = DVector::from_vec(carrier.receive(c, b, Kind::Forward, m));
                let (sign, f) = self.coefficient(b, e);
                r -= f.transpose() * l * sign;
            }
            let forward = pivots[b]
                .as_ref()
                .map_or_else(|| nan(b), |pivot| pivot.solve_vector(&r, &rows[b].r_l));
            if let Some((p, _)) = order.up[b] {
                let edge = &rows[b].edge;
                let part = forward.1.rows(edge.start, edge.len());
                carrier.send(b, p, Kind::Forward, part.iter().copied().collect());
            }
            forward
        };
        // The change of b's coupled quantities on each edge away from the
        // center, to the neighbour there.
        let changes = |b: usize, du: &DVector<f64>| {
            for &(c, e) in &order.down[b] {
                let (sign, f) = self.coefficient(b, e);
                let q = f * du * sign;
                carrier.send(b, c, Kind::Change, q.as_slice().to_vec());
            }
        };
        let hosts = |b: usize| carrier.hosts(b);
        let forward: Vec<Mutex<Option<Forward>>> = order
            .sweep(Toward::Center, self.sweep_threads(), hosts, forward_of)
            .into_iter()
            .map(Mutex::new)
            .collect();
        // Inner neighbours before outer ones.
        let done = order.sweep(Toward::Leaves, self.sweep_threads(), hosts, |b| {
            let edge = &rows[b].edge;
            let own = lock(&forward[b])
                .take()
                .unwrap_or_else(|| (DVector::zeros(0), DVector::zeros(0)));
            let (u, l) = match order.up[b] {
                Some((p, _)) => {
                    // The inner neighbour's change of its coupled
                    // quantities.
                    let q = DVector::from_vec(carrier.receive(p, b, Kind::Change, m));
                    match &pivots[b] {
                        Some(pivot) => pivot.substitute(own, edge.clone(), &q),
                        None => own,
                    }
                }
                None => own,
            };
            changes(b, &u);
            let lambda = l.rows(edge.start, edge.len()).into_owned();
            let x = finish(b, &u);
            (u, lambda, x)
        });
        let mut swept = Swept {
            du: vec![DVector::zeros(0); n],
            edges: vec![DVector::zeros(0); self.topology.edges().len()],
        };
        let mut finished: Vec<Option<X>> = (0..n).map(|_| None).collect();
        for (b, found) in done.into_iter().enumerate() {
            let Some((u, lambda, x)) = found else {
                continue;
            };
            if let Some((_, e)) = order.up[b] {
                swept.edges[e] = lambda;
            }
            swept.du[b] = u;
            finished[b] = Some(x);
        }
        (swept, finished)
    }
}

#[cfg(test)]
mod tests;
