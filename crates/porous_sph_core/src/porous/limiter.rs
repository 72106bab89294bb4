//! Bounds by pair-flux limiting: scale the transfers of pairs, never clamp a particle afterwards
//! (docs/design.md §3, "Masses"). Used by every exchange of both models.
//!
//! Input: for every directed edge e = (i → j) of the CSR neighbour list the mass `flow[e]` that
//! i would give j over the step (bit-exactly `flow[(j→i)] = −flow[(i→j)]`), each particle's mass
//! and bounds [lo_i, hi_i]. Output: a factor s_e ∈ [0, 1] per edge, symmetric
//! (s = min(a_out(donor), a_in(receiver))), such that every particle's
//! m_i − Σ_j flow_ij s_ij stays in [min(lo_i, m_i), max(hi_i, m_i)].
//!
//! Algorithm: a few passes that lower a particle's out- (in-) factor in proportion to how far it
//! would go below (above) its bound given its neighbours' current factors; then any particle
//! still violating switches to its "safe" factors, which hold whatever its neighbours do
//! (out ≤ m − lo ignoring inflow, in ≤ hi − m ignoring outflow). Factors only decrease and the
//! safe set only grows, so this terminates; in practice one or two passes suffice.

use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Number of proportional passes before the safe fallback.
const PROPORTIONAL_PASSES: usize = 6;

/// Relative margin by which safe factors undershoot, so that round-off cannot cross a bound.
const SAFE_MARGIN: f64 = 1e-12;

/// Result of [`limit`]: per-edge factors and how many particles were limited.
#[derive(Debug, Clone, Default)]
pub struct Limited {
    /// s_e per directed edge, aligned with `NeighborList::indices`.
    pub factor: Vec<f64>,
    /// Number of particles whose out- or in-factor is below 1.
    pub limited_particles: usize,
}

#[inline]
fn edge_factor(flow: f64, a_out_i: f64, a_in_i: f64, a_out_j: f64, a_in_j: f64) -> f64 {
    if flow > 0.0 {
        a_out_i.min(a_in_j)
    } else if flow < 0.0 {
        a_out_j.min(a_in_i)
    } else {
        0.0
    }
}

/// The net change −Σ_j flow_ij s_ij of particle i, summed in CSR order (the same expression
/// [`apply`] uses, so the bound checks are exact).
#[inline]
fn net_change(nl: &NeighborList, flow: &[f64], a_out: &[f64], a_in: &[f64], i: usize) -> f64 {
    let (lo, hi) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
    let mut d = 0.0;
    for e in lo..hi {
        let f = flow[e];
        if f != 0.0 {
            let j = nl.indices[e] as usize;
            d -= f * edge_factor(f, a_out[i], a_in[i], a_out[j], a_in[j]);
        }
    }
    d
}

/// Computes symmetric pair factors keeping every particle within its bounds (module docs).
/// `lo`/`hi` may be ±∞ for unbounded particles (fixed reservoirs).
pub fn limit(nl: &NeighborList, flow: &[f64], mass: &[f64], lo: &[f64], hi: &[f64]) -> Limited {
    let n = nl.len();
    let mut a_out = vec![1.0f64; n];
    let mut a_in = vec![1.0f64; n];
    let mut safe = vec![false; n];
    // Full (unscaled) out and in sums per particle.
    let full: Vec<(f64, f64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let (mut out, mut inn) = (0.0, 0.0);
            for &f in &flow[a..b] {
                if f > 0.0 {
                    out += f;
                } else {
                    inn -= f;
                }
            }
            (out, inn)
        })
        .collect();
    let mut pass = 0usize;
    loop {
        let updates: Vec<Option<(f64, f64, bool)>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (out_full, in_full) = full[i];
                if out_full == 0.0 && in_full == 0.0 {
                    return None;
                }
                let d = net_change(nl, flow, &a_out, &a_in, i);
                let new = mass[i] + d;
                let below = new < lo[i].min(mass[i]) && out_full > 0.0;
                let above = new > hi[i].max(mass[i]) && in_full > 0.0;
                if !below && !above {
                    return None;
                }
                if safe[i] {
                    // Safe factors and still outside by round-off: stop that direction.
                    let o = if below { 0.0 } else { a_out[i] };
                    let a = if above { 0.0 } else { a_in[i] };
                    return Some((o, a, true));
                }
                if pass >= PROPORTIONAL_PASSES {
                    let mut o = a_out[i];
                    let mut a = a_in[i];
                    if below {
                        o = o.min((mass[i] - lo[i]).max(0.0) / out_full * (1.0 - SAFE_MARGIN));
                    }
                    if above {
                        a = a.min((hi[i] - mass[i]).max(0.0) / in_full * (1.0 - SAFE_MARGIN));
                    }
                    return Some((o, a, true));
                }
                // Current actual out and in given the neighbours' factors.
                let (ea, eb) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
                let (mut out, mut inn) = (0.0, 0.0);
                for e in ea..eb {
                    let f = flow[e];
                    let j = nl.indices[e] as usize;
                    let s = edge_factor(f, a_out[i], a_in[i], a_out[j], a_in[j]);
                    if f > 0.0 {
                        out += f * s;
                    } else {
                        inn -= f * s;
                    }
                }
                let mut o = a_out[i];
                let mut a = a_in[i];
                if below && out > 0.0 {
                    let r = ((mass[i] + inn - lo[i]).max(0.0) / out).min(1.0);
                    o *= r * (1.0 - SAFE_MARGIN);
                }
                if above && inn > 0.0 {
                    let r = ((hi[i] - mass[i] + out).max(0.0) / inn).min(1.0);
                    a *= r * (1.0 - SAFE_MARGIN);
                }
                Some((o, a, false))
            })
            .collect();
        let mut any = false;
        for (i, u) in updates.into_iter().enumerate() {
            if let Some((o, a, s)) = u {
                any = true;
                a_out[i] = o;
                a_in[i] = a;
                safe[i] |= s;
            }
        }
        if !any {
            break;
        }
        pass += 1;
    }
    let factor: Vec<f64> = (0..n)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let (ao, ai) = (a_out[i], a_in[i]);
            let (a_out, a_in) = (&a_out, &a_in);
            (a..b).map(move |e| {
                let j = nl.indices[e] as usize;
                edge_factor(flow[e], ao, ai, a_out[j], a_in[j])
            })
        })
        .collect();
    let limited_particles = (0..n).filter(|&i| a_out[i] < 1.0 || a_in[i] < 1.0).count();
    Limited {
        factor,
        limited_particles,
    }
}

/// Net mass change −Σ_j flow_ij s_ij of every particle (kg), in CSR order.
pub fn apply(nl: &NeighborList, flow: &[f64], factor: &[f64]) -> Vec<f64> {
    (0..nl.len())
        .into_par_iter()
        .map(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let mut d = 0.0;
            for e in a..b {
                let f = flow[e];
                if f != 0.0 {
                    d -= f * factor[e];
                }
            }
            d
        })
        .collect()
}

/// Per-edge values f(i, j, e) over the CSR list, computed in parallel, in CSR order.
pub fn per_edge(nl: &NeighborList, f: impl Fn(usize, usize) -> f64 + Sync) -> Vec<f64> {
    (0..nl.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let f = &f;
            (a..b).map(move |e| f(i, nl.indices[e] as usize))
        })
        .collect()
}

/// Per-edge values f(i, e, j) over the CSR list (e the edge index), in parallel, in CSR order.
pub fn per_edge_indexed(
    nl: &NeighborList,
    f: impl Fn(usize, usize, usize) -> f64 + Sync,
) -> Vec<f64> {
    (0..nl.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let f = &f;
            (a..b).map(move |e| f(i, e, nl.indices[e] as usize))
        })
        .collect()
}
