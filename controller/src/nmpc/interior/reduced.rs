//! The linearization at an iterate reduced to the inputs: the states'
//! sensitivities, the equalities' reduced rows, the reduced gradient and
//! Hessians of the Lagrangian and the dynamics multipliers, the pieces of
//! the Newton system.

use nalgebra::{DMatrix, DVector};

use super::structure::{Slot, Structure};
use super::tree::{BlockMatrix, ReducedRow};
use crate::nmpc::blocks::BlockDynamics;
use crate::nmpc::linearization::{linearize_with, Curvature, Linearization};
use crate::nmpc::problem::{Dynamics, Horizon};
use crate::nmpc::qp::low_rank;

/// The linearization at an iterate, reduced to the inputs.
pub(super) struct Model {
    /// Per block: S and the map (for the adjoint).
    pub(super) maps: Vec<BlockDynamics>,
    pub(super) s: Vec<DMatrix<f64>>,
    /// Scaled cost gradient over z.
    pub(super) gradient: Vec<f64>,
    /// The equalities' reduced rows.
    pub(super) rows: Vec<ReducedRow>,
    pub(super) lin: Linearization,
}

pub(super) fn model_at(
    horizon: &Horizon,
    dynamics: &dyn Dynamics,
    st: &Structure,
    scale: f64,
    z: &[f64],
) -> Option<Model> {
    let lin = linearize_with(horizon, dynamics, z, Curvature::Raw, Some(&st.patterns));
    let nx = horizon.state_count();
    let mut maps = Vec::with_capacity(st.placements.len());
    let mut s = Vec::with_capacity(st.placements.len());
    for (b, block) in lin.blocks.iter().enumerate() {
        let map = BlockDynamics::new(&lin, b);
        let nxb = block.state_count();
        let res: Vec<f64> = (0..horizon.steps)
            .flat_map(|k| (0..nxb).map(move |i| k * nx + block.states.start + i))
            .map(|r| lin.residual[r])
            .collect();
        let (sb, _) = map.solve_states(&res)?;
        maps.push(map);
        s.push(sb);
    }
    let mut gradient = vec![0.0; z.len()];
    horizon.cost_gradient(z, &mut gradient);
    gradient.iter_mut().for_each(|g| *g *= scale);
    let rows = horizon
        .equalities
        .iter()
        .map(|row| {
            let mut parts: Vec<(usize, DVector<f64>)> = Vec::new();
            for &(g, a) in &row.terms {
                let (b, coef) = match st.slots[g] {
                    Slot::State { block, local } => (block, s[block].row(local).transpose() * a),
                    Slot::Input { block, local } => {
                        let mut v = DVector::zeros(st.placements[block].inputs.len());
                        v[local] = a;
                        (block, v)
                    }
                };
                match parts.iter_mut().find(|(x, _)| *x == b) {
                    Some((_, v)) => *v += coef,
                    None => parts.push((b, coef)),
                }
            }
            ReducedRow { parts }
        })
        .collect();
    Some(Model {
        maps,
        s,
        gradient,
        rows,
        lin,
    })
}

/// Per block: the reduced cost gradient ĝ_b = g_u + Sᵀ g_x.
pub(super) fn reduced_gradient(st: &Structure, m: &Model) -> Vec<DVector<f64>> {
    st.placements
        .iter()
        .enumerate()
        .map(|(b, p)| {
            let gx =
                DVector::from_iterator(p.states.len(), p.states.iter().map(|&g| m.gradient[g]));
            let gu =
                DVector::from_iterator(p.inputs.len(), p.inputs.iter().map(|&g| m.gradient[g]));
            gu + m.s[b].tr_mul(&gx)
        })
        .collect()
}

/// Ẽᵀλ per block.
pub(super) fn rows_transpose(
    st: &Structure,
    rows: &[ReducedRow],
    lambda: &[f64],
) -> Vec<DVector<f64>> {
    let mut out: Vec<DVector<f64>> = st
        .placements
        .iter()
        .map(|p| DVector::zeros(p.inputs.len()))
        .collect();
    for (row, l) in rows.iter().zip(lambda) {
        for (b, coef) in &row.parts {
            out[*b] += coef * *l;
        }
    }
    out
}

/// The dynamics multipliers from the adjoint, J_xᵀ y = −(g_x + E_xᵀ λ),
/// block by block, in residual-row order.
pub(super) fn dynamics_multipliers(
    horizon: &Horizon,
    st: &Structure,
    m: &Model,
    lambda: &[f64],
) -> Vec<f64> {
    let nx = horizon.state_count();
    let mut ex_lambda = m.gradient.clone();
    for (row, l) in horizon.equalities.iter().zip(lambda) {
        for &(g, a) in &row.terms {
            ex_lambda[g] += a * l;
        }
    }
    let mut y = vec![0.0; horizon.steps * nx];
    for (b, (p, block)) in st.placements.iter().zip(&m.lin.blocks).enumerate() {
        let rhs: Vec<f64> = p.states.iter().map(|&g| -ex_lambda[g]).collect();
        let yb = m.maps[b].adjoint(&rhs);
        let nxb = block.state_count();
        for k in 0..horizon.steps {
            for i in 0..nxb {
                y[k * nx + block.states.start + i] = yb[k * nxb + i];
            }
        }
    }
    y
}

/// W_b = T_bᵀ H_b T_b per block (H: scaled cost Hessian and the weighted
/// curvature), with T_b = [S_b; I] and H sparse (a diagonal and the
/// curvature's pairs): W = H_uu + Σ_states d_i s_i s_iᵀ + the pairs' terms,
/// s_i the state's row of S. A block of many more inputs than states (a
/// split node of many children) is kept by its structure, D + V Q Vᵀ
/// ([`low_rank`]), never formed.
pub(super) fn reduced_hessians(
    horizon: &Horizon,
    st: &Structure,
    m: &Model,
    scale: f64,
) -> Vec<BlockMatrix> {
    st.placements
        .iter()
        .enumerate()
        .map(|(b, p)| {
            let nul = p.inputs.len();
            if low_rank::is_wide(nul, p.states.len()) {
                return wide_hessian(horizon, st, m, scale, b);
            }
            let sb = &m.s[b];
            let mut w = DMatrix::<f64>::zeros(nul, nul);
            for (l, &g) in p.inputs.iter().enumerate() {
                w[(l, l)] = 2.0 * scale * horizon.weights[g];
            }
            // Σ d_i s_i s_iᵀ = (√D S)ᵀ (√D S).
            let mut sd = sb.clone();
            for (l, &g) in p.states.iter().enumerate() {
                let mut row = sd.row_mut(l);
                row *= (2.0 * scale * horizon.weights[g]).sqrt();
            }
            w += sd.transpose() * &sd;
            // The curvature's pairs: inputs with inputs directly; states with
            // inputs through Sᵀ H_xu (+ its transpose); states with states
            // through Sᵀ H_xx S.
            let nxl = p.states.len();
            let mut h_xu = DMatrix::<f64>::zeros(nxl, nul);
            let mut h_xx: Option<DMatrix<f64>> = None;
            for part in m.lin.parts.iter().map(|interval| &interval[b]) {
                for ((ga, gb), h) in &part.curvature {
                    if *h == 0.0 {
                        continue;
                    }
                    match (st.slots[*ga], st.slots[*gb]) {
                        (Slot::Input { local: i, .. }, Slot::Input { local: j, .. }) => {
                            w[(i, j)] += h;
                            if i != j {
                                w[(j, i)] += h;
                            }
                        }
                        (Slot::State { local: i, .. }, Slot::Input { local: j, .. })
                        | (Slot::Input { local: j, .. }, Slot::State { local: i, .. }) => {
                            h_xu[(i, j)] += h;
                        }
                        (Slot::State { local: i, .. }, Slot::State { local: j, .. }) => {
                            let hx = h_xx.get_or_insert_with(|| DMatrix::zeros(nxl, nxl));
                            hx[(i, j)] += h;
                            if i != j {
                                hx[(j, i)] += h;
                            }
                        }
                    }
                }
            }
            let cross = sb.transpose() * &h_xu;
            w += &cross + cross.transpose();
            if let Some(hx) = h_xx {
                w += sb.tr_mul(&(hx * sb));
            }
            BlockMatrix::Dense((&w + w.transpose()) * 0.5)
        })
        .collect()
}

/// Block b's W by its structure (see [`reduced_hessians`]): H over the
/// block's states then inputs, split into H_uu's nonzeros, H_ux and H_xx
/// ([`low_rank::split`]), and reduced by S_b.
fn wide_hessian(horizon: &Horizon, st: &Structure, m: &Model, scale: f64, b: usize) -> BlockMatrix {
    let p = &st.placements[b];
    let nxl = p.states.len();
    let local = |g: usize| match st.slots[g] {
        Slot::State { local, .. } => local,
        Slot::Input { local, .. } => nxl + local,
    };
    let weights: Vec<f64> = p
        .states
        .iter()
        .chain(&p.inputs)
        .map(|&g| scale * horizon.weights[g])
        .collect();
    let curvature: Vec<((usize, usize), f64)> = m
        .lin
        .parts
        .iter()
        .flat_map(|interval| interval[b].curvature.iter())
        .filter(|(_, h)| *h != 0.0)
        .map(|&((ga, gb), h)| ((local(ga), local(gb)), h))
        .collect();
    let split = low_rank::split(&weights, &curvature, nxl);
    BlockMatrix::structured(split.reduced(&m.s[b]).structured([]), p.inputs.len())
}
