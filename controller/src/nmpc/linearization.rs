//! The discretized dynamics at an iterate, block by block: the residual,
//! its exact Jacobian and the exact curvature of yᵀ r, and the roll-out
//! that puts the states back on the dynamics.
//!
//! For a multi-affine model every derivative is a difference at unit steps
//! (first: f(v + e_a) − f(v); second: f(v + e_a + e_b) − f(v + e_a) −
//! f(v + e_b) + f(v)), exact to round-off. They are taken per [`Block`]
//! and interval, so the work grows linearly with the number of blocks.
//!
//! Residual of interval k (x_0 is the measurement), factor φ = T_s
//! (implicit Euler) or T_s/2 (trapezoidal):
//!
//! ```text
//! implicit Euler:  r_k = x_{k+1} − x_k − T_s f_k(x_{k+1}, u_k)
//! trapezoidal:     r_k = x_{k+1} − x_k − T_s/2 (f_k(x_k, u_k) + f_k(x_{k+1}, u_k))
//! ```

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use super::problem::{Block, Discretization, Dynamics, Horizon, Stream};

/// One evaluation point of a block within an interval: the global indices
/// of its variables (None: a measured, fixed state) and their values.
struct Point<'a> {
    k: usize,
    block: usize,
    x: &'a [f64],
    u: &'a [f64],
    x_index: Vec<Option<usize>>,
    u_index: Vec<usize>,
}

/// f at a point, its first derivatives (columns: states then inputs) and
/// its second derivatives for every pair of variables.
struct Derivatives {
    f: Vec<f64>,
    first: Vec<Vec<f64>>,
    /// ((local a, local b), ∂²f/∂a∂b) for a < b.
    second: Vec<((usize, usize), Vec<f64>)>,
}

/// The pairs (a < b) of a block's variables whose second derivative is not
/// identically zero, found at a generic point (for a multi-affine model a
/// mixed derivative that vanishes there vanishes everywhere, but for a
/// coincidence of measure zero).
pub(crate) fn second_pattern(
    dynamics: &dyn Dynamics,
    block: usize,
    nx: usize,
    nu: usize,
) -> Vec<(usize, usize)> {
    let generic: Vec<f64> = (0..nx + nu)
        .map(|i| 1.0 + 0.1 * i as f64 + 0.013 * (i * i) as f64)
        .collect();
    let p = Point {
        k: 0,
        block,
        x: &generic[..nx],
        u: &generic[nx..],
        x_index: vec![None; nx],
        u_index: vec![],
    };
    let streams = dynamics.block_streams(block);
    derivatives(dynamics, &p, true, None, &streams, nx + nu)
        .second
        .into_iter()
        .filter(|(_, d2)| d2.iter().any(|v| *v != 0.0))
        .map(|(pair, _)| pair)
        .collect()
}

/// `derivatives` of the first `columns` variables of a point (all of them
/// for the second derivatives), the block's `streams` taken as the terms
/// they are.
fn derivatives(
    dynamics: &dyn Dynamics,
    p: &Point<'_>,
    with_second: bool,
    pairs: Option<&[(usize, usize)]>,
    streams: &[Stream],
    columns: usize,
) -> Derivatives {
    let nx = p.x.len();
    let mut v: Vec<f64> = p.x.iter().chain(p.u).copied().collect();
    let m = v.len();
    debug_assert!(!with_second || columns == m);
    let mut stream_of = vec![None; m];
    for (i, s) in streams.iter().enumerate() {
        stream_of[s.flow] = Some(i);
        stream_of[s.temp] = Some(i);
    }
    let eval = |v: &[f64]| {
        let mut out = vec![0.0; nx];
        dynamics.block_rate(p.k, p.block, &v[..nx], &v[nx..], &mut out);
        out
    };
    let f = eval(&v);
    // f(v + e_a) for a variable outside the streams; a stream's variable's
    // column is its coefficient times its partner's value, in its row.
    let mut shifted: Vec<Option<Vec<f64>>> = Vec::with_capacity(columns);
    let mut first = Vec::with_capacity(columns);
    for a in 0..columns {
        match stream_of[a] {
            Some(i) => {
                let s = &streams[i];
                let partner = if a == s.flow { s.temp } else { s.flow };
                let mut column = vec![0.0; nx];
                column[s.row] = s.coefficient * v[partner];
                first.push(column);
                shifted.push(None);
            }
            None => {
                v[a] += 1.0;
                let fa = eval(&v);
                v[a] -= 1.0;
                first.push(fa.iter().zip(&f).map(|(x, y)| x - y).collect());
                shifted.push(Some(fa));
            }
        }
    }
    let mut second = Vec::new();
    let mut pair = |a: usize, b: usize, v: &mut Vec<f64>| match (stream_of[a], stream_of[b]) {
        (None, None) => {
            let (Some(fa), Some(fb)) = (&shifted[a], &shifted[b]) else {
                unreachable!("every variable outside the streams is shifted")
            };
            v[a] += 1.0;
            v[b] += 1.0;
            let fab = eval(v);
            v[a] -= 1.0;
            v[b] -= 1.0;
            let d: Vec<f64> = (0..nx).map(|i| fab[i] - fa[i] - fb[i] + f[i]).collect();
            second.push(((a, b), d));
        }
        (Some(i), Some(j)) if i == j => {
            let mut d = vec![0.0; nx];
            d[streams[i].row] = streams[i].coefficient;
            second.push(((a, b), d));
        }
        // A stream's variable enters nothing but its own term.
        _ => {}
    };
    if with_second {
        match pairs {
            Some(pairs) => {
                for &(a, b) in pairs {
                    pair(a, b, &mut v);
                }
            }
            None => {
                for a in 0..m {
                    for b in a + 1..m {
                        pair(a, b, &mut v);
                    }
                }
            }
        }
    }
    Derivatives { f, first, second }
}

/// The linearization of one block over one interval k.
#[derive(Debug, Clone)]
pub(crate) struct IntervalPart {
    /// ∂r_k/∂x_{k+1} of the block, row-major nx_b × nx_b.
    pub next: Vec<f64>,
    /// ∂r_k/∂x_k of the block, row-major nx_b × nx_b (empty for k = 0,
    /// where x_0 is measured).
    pub prev: Vec<f64>,
    /// ∂r_k/∂u_k of the block, row-major nx_b × nu_b.
    pub input: Vec<f64>,
    /// The curvature of y_kᵀ r_k over the block's variables, as (global
    /// a < global b, value) in the order computed (zero when no multipliers
    /// were given: the pattern alone).
    pub curvature: Vec<((usize, usize), f64)>,
    /// With [`Curvature::Raw`]: every pair's second derivatives of the
    /// block's rows of r_k, ((global a < global b), ∂²r_i/∂a∂b per row i).
    pub second: Vec<((usize, usize), Vec<f64>)>,
}

/// What curvature a linearization computes.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Curvature<'a> {
    /// The pattern only (zero values).
    Pattern,
    /// Σ y_i ∇²r_i for these multipliers (one per residual row).
    Weighted(&'a [f64]),
    /// The second derivatives themselves, for multipliers given later
    /// ([`Linearization::weight`]).
    Raw,
}

/// The dynamics linearized at an iterate.
#[derive(Debug, Clone)]
pub(crate) struct Linearization {
    /// r(z̄), K · nx values (interval-major).
    pub residual: Vec<f64>,
    /// The model's blocks.
    pub blocks: Vec<Block>,
    /// `parts[k][b]`: block b over interval k.
    pub parts: Vec<Vec<IntervalPart>>,
}

fn discretization_factor(horizon: &Horizon) -> (bool, f64) {
    let trapezoidal = horizon.discretization == Discretization::Trapezoidal;
    let ts = horizon.sample_time_s;
    (trapezoidal, if trapezoidal { 0.5 * ts } else { ts })
}

/// Residual r(z), its exact Jacobian block by block, and with multipliers
/// `y` (one per residual row) the exact curvature Σ y_i ∇²r_i (zero on the
/// diagonal: the model is multi-affine).
pub(crate) fn linearize(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    z: &[f64],
    y: Option<&[f64]>,
) -> Linearization {
    let curvature = match y {
        Some(y) => Curvature::Weighted(y),
        None => Curvature::Pattern,
    };
    linearize_with(horizon, dynamics, z, curvature, None)
}

/// [`linearize`] with the curvature asked for; `patterns`, per block, the
/// only pairs whose second derivatives are taken ([`second_pattern`]).
pub(crate) fn linearize_with(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    z: &[f64],
    curvature: Curvature<'_>,
    patterns: Option<&[Vec<(usize, usize)>]>,
) -> Linearization {
    let y = match curvature {
        Curvature::Weighted(y) => Some(y),
        Curvature::Pattern | Curvature::Raw => None,
    };
    let raw = matches!(curvature, Curvature::Raw);
    let with_second = y.is_some() || raw;
    let nx = dynamics.state_count();
    let blocks = dynamics.blocks();
    let block_streams: Vec<Vec<Stream>> = (0..blocks.len())
        .map(|b| dynamics.block_streams(b))
        .collect();
    let (trapezoidal, factor) = discretization_factor(horizon);
    let mut residual = vec![0.0; horizon.steps * nx];
    let mut parts = Vec::with_capacity(horizon.steps);
    for k in 0..horizon.steps {
        let next_at = horizon.state(k + 1, 0);
        let u_at = horizon.input(k, 0);
        let mut interval = Vec::with_capacity(blocks.len());
        for (b, block) in blocks.iter().enumerate() {
            let (xs, us) = (&block.states, &block.inputs);
            let (nxb, nub) = (xs.len(), us.len());
            let u = &z[u_at + us.start..u_at + us.end];
            let u_index: Vec<usize> = (u_at + us.start..u_at + us.end).collect();
            let next = Point {
                k,
                block: b,
                x: &z[next_at + xs.start..next_at + xs.end],
                u,
                x_index: (next_at + xs.start..next_at + xs.end).map(Some).collect(),
                u_index: u_index.clone(),
            };
            let prev = if k == 0 {
                Point {
                    k,
                    block: b,
                    x: &horizon.initial_state[xs.clone()],
                    u,
                    x_index: vec![None; nxb],
                    u_index,
                }
            } else {
                let at = horizon.state(k, 0);
                Point {
                    k,
                    block: b,
                    x: &z[at + xs.start..at + xs.end],
                    u,
                    x_index: (at + xs.start..at + xs.end).map(Some).collect(),
                    u_index,
                }
            };
            let pairs = patterns.map(|p| p[b].as_slice());
            let streams = &block_streams[b];
            let columns = nxb + nub;
            let at = |p: &Point<'_>| derivatives(dynamics, p, with_second, pairs, streams, columns);
            let mut points = vec![(&next, at(&next))];
            if trapezoidal {
                points.push((&prev, at(&prev)));
            }
            let mut part = IntervalPart {
                next: Vec::with_capacity(nxb * nxb),
                prev: Vec::with_capacity(if k > 0 { nxb * nxb } else { 0 }),
                input: Vec::with_capacity(nxb * nub),
                curvature: Vec::new(),
                second: Vec::new(),
            };
            for i in 0..nxb {
                let rate: f64 = points.iter().map(|(_, d)| d.f[i]).sum();
                residual[k * nx + xs.start + i] = next.x[i] - prev.x[i] - factor * rate;
                for j in 0..nxb {
                    let identity = if i == j { 1.0 } else { 0.0 };
                    part.next.push(identity - factor * points[0].1.first[j][i]);
                }
                if k > 0 {
                    for j in 0..nxb {
                        let identity = if i == j { 1.0 } else { 0.0 };
                        let curvature = if trapezoidal {
                            factor * points[1].1.first[j][i]
                        } else {
                            0.0
                        };
                        part.prev.push(-identity - curvature);
                    }
                }
                for j in 0..nub {
                    let d: f64 = points.iter().map(|(_, d)| d.first[nxb + j][i]).sum();
                    part.input.push(-factor * d);
                }
            }
            // Curvature of y_kᵀ r_k: r_k = … − φ f, so −φ Σ_i y_i ∇²f_i.
            for (point, d) in &points {
                let global = |local: usize| {
                    if local < nxb {
                        point.x_index[local]
                    } else {
                        Some(point.u_index[local - nxb])
                    }
                };
                for ((a, b), d2) in &d.second {
                    let (Some(ga), Some(gb)) = (global(*a), global(*b)) else {
                        continue;
                    };
                    let h: f64 = match y {
                        Some(y) => {
                            let row = k * nx + xs.start;
                            -factor * (0..nxb).map(|i| y[row + i] * d2[i]).sum::<f64>()
                        }
                        None => 0.0,
                    };
                    part.curvature.push(((ga.min(gb), ga.max(gb)), h));
                    if raw {
                        let scaled = d2.iter().map(|v| -factor * v).collect();
                        part.second.push(((ga.min(gb), ga.max(gb)), scaled));
                    }
                }
            }
            interval.push(part);
        }
        parts.push(interval);
    }
    Linearization {
        residual,
        blocks,
        parts,
    }
}

impl Linearization {
    /// The Jacobian ∂r/∂z as (row, column) entries and their values, interval
    /// by interval and block by block; per row: x_{k+1}, then x_k, then u_k.
    pub fn jacobian_entries(&self, horizon: &Horizon) -> Vec<((usize, usize), f64)> {
        let nx = horizon.state_count();
        let mut entries = Vec::new();
        for (k, interval) in self.parts.iter().enumerate() {
            let next_at = horizon.state(k + 1, 0);
            let u_at = horizon.input(k, 0);
            for (block, part) in self.blocks.iter().zip(interval) {
                let (xs, us) = (&block.states, &block.inputs);
                let (nxb, nub) = (xs.len(), us.len());
                for i in 0..nxb {
                    let row = k * nx + xs.start + i;
                    for j in 0..nxb {
                        entries.push(((row, next_at + xs.start + j), part.next[i * nxb + j]));
                    }
                    if k > 0 {
                        let prev_at = horizon.state(k, 0);
                        for j in 0..nxb {
                            entries.push(((row, prev_at + xs.start + j), part.prev[i * nxb + j]));
                        }
                    }
                    for j in 0..nub {
                        entries.push(((row, u_at + us.start + j), part.input[i * nub + j]));
                    }
                }
            }
        }
        entries
    }

    /// Sets every part's curvature to Σ y_i ∇²r_i for the multipliers `y`
    /// (one per residual row), from the raw second derivatives.
    pub fn weight(&mut self, y: &[f64], state_count: usize) {
        for (k, interval) in self.parts.iter_mut().enumerate() {
            for (block, part) in self.blocks.iter().zip(interval.iter_mut()) {
                let row = k * state_count + block.states.start;
                part.curvature = part
                    .second
                    .iter()
                    .map(|(pair, d2)| {
                        let h: f64 = d2.iter().enumerate().map(|(i, v)| y[row + i] * v).sum();
                        (*pair, h)
                    })
                    .collect();
            }
        }
    }

    /// The curvature as (a < b, value) entries, summed over intervals and
    /// blocks, in index order.
    pub fn curvature_entries(&self) -> Vec<((usize, usize), f64)> {
        let mut pairs: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for part in self.parts.iter().flatten() {
            for (pair, h) in &part.curvature {
                *pairs.entry(*pair).or_insert(0.0) += h;
            }
        }
        pairs.into_iter().collect()
    }
}

/// Makes `z`'s states consistent with its inputs, block by block: x_{k+1}
/// solves r_k(x_{k+1}) = 0 given x_k and u_k (Newton; exact in one step
/// since the residual is affine in x_{k+1} for fixed inputs, a second step
/// removes round-off). Leaves `z` as it is from the first block whose
/// Newton step is singular or not finite.
pub(crate) fn roll_out(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    blocks: &[Block],
    z: &mut [f64],
) {
    let (trapezoidal, factor) = discretization_factor(horizon);
    let block_streams: Vec<Vec<Stream>> = (0..blocks.len())
        .map(|b| dynamics.block_streams(b))
        .collect();
    for k in 0..horizon.steps {
        let u_at = horizon.input(k, 0);
        let at = horizon.state(k + 1, 0);
        for (b, block) in blocks.iter().enumerate() {
            let (xs, us) = (&block.states, &block.inputs);
            let nxb = xs.len();
            let streams = &block_streams[b];
            let u: Vec<f64> = z[u_at + us.start..u_at + us.end].to_vec();
            let prev: Vec<f64> = if k == 0 {
                horizon.initial_state[xs.clone()].to_vec()
            } else {
                let prev_at = horizon.state(k, 0);
                z[prev_at + xs.start..prev_at + xs.end].to_vec()
            };
            let mut f_prev = vec![0.0; nxb];
            if trapezoidal {
                dynamics.block_rate(k, b, &prev, &u, &mut f_prev);
            }
            let at = at + xs.start;
            for _ in 0..2 {
                let x: Vec<f64> = z[at..at + nxb].to_vec();
                let point = Point {
                    k,
                    block: b,
                    x: &x,
                    u: &u,
                    x_index: vec![None; nxb],
                    u_index: vec![],
                };
                // The states' columns are all the Newton step needs.
                let d = derivatives(dynamics, &point, false, None, streams, nxb);
                let jac = DMatrix::from_fn(nxb, nxb, |i, j| {
                    (if i == j { 1.0 } else { 0.0 }) - factor * d.first[j][i]
                });
                let r = DVector::from_fn(nxb, |i, _| {
                    let rate = d.f[i] + if trapezoidal { f_prev[i] } else { 0.0 };
                    x[i] - prev[i] - factor * rate
                });
                let Some(delta) = jac.lu().solve(&r) else {
                    return;
                };
                if delta.iter().any(|v| !v.is_finite()) {
                    return;
                }
                for i in 0..nxb {
                    z[at + i] = x[i] - delta[i];
                }
            }
        }
    }
}

/// The dynamics residual r(z) alone.
pub(crate) fn residual(horizon: &Horizon, dynamics: &dyn Dynamics, z: &[f64]) -> Vec<f64> {
    let nx = dynamics.state_count();
    let nu = dynamics.input_count();
    let (trapezoidal, _) = discretization_factor(horizon);
    let ts = horizon.sample_time_s;
    let mut r = vec![0.0; horizon.steps * nx];
    let mut f_next = vec![0.0; nx];
    let mut f_prev = vec![0.0; nx];
    for k in 0..horizon.steps {
        let next = &z[horizon.state(k + 1, 0)..horizon.state(k + 1, 0) + nx];
        let prev: &[f64] = if k == 0 {
            &horizon.initial_state
        } else {
            &z[horizon.state(k, 0)..horizon.state(k, 0) + nx]
        };
        let u = &z[horizon.input(k, 0)..horizon.input(k, 0) + nu];
        dynamics.rate(k, next, u, &mut f_next);
        if trapezoidal {
            dynamics.rate(k, prev, u, &mut f_prev);
        }
        for i in 0..nx {
            r[k * nx + i] = if trapezoidal {
                next[i] - prev[i] - 0.5 * ts * (f_next[i] + f_prev[i])
            } else {
                next[i] - prev[i] - ts * f_next[i]
            };
        }
    }
    r
}
