//! Compact sub-systems of the particle arrays, so that the porous stages cost in proportion to
//! the porous bodies and their surroundings, not to the whole scene.
//!
//! A [`Zone`] is a subset of the particles of a parent system (the packed arrays, or another
//! zone) with copies of the geometry the porous kernels read (positions, velocities, h, phase,
//! body) and a neighbour list in *local* indices, filtered to members. Every kernel of
//! [`crate::porous`] takes a [`PorousContext`] and so runs unchanged on a zone.
//!
//! Two zones serve the porous stages (docs/design.md §3; the ECS builds them whenever the parent list is
//! rebuilt, i.e. when the Verlet list is rebuilt or the particle set changes):
//!
//! * the **porous zone** ([`Zone::porous`]): every porous particle and every particle in its
//!   support (the one-ring, any phase). Porous members keep their complete neighbour lists; the
//!   others keep their neighbours inside the zone. The implicit porous–porous solve, density,
//!   pressures, seepage (which must see fluid and solid neighbours) and the `Paper` model run here.
//! * the **interface** ([`Zone::interface`]), a sub-zone of the porous zone: fluid particles
//!   with a porous neighbour and porous particles with a fluid neighbour, with only their
//!   fluid–porous and fluid–fluid pairs. The explicit fluid–porous exchange and the volume floor
//!   run here, every fluid substep, at a cost proportional to the wetted surface.
//!
//! Because the parent list is a Verlet list (support + skin), membership computed at a rebuild
//! stays a superset of the true one-ring until the next rebuild: kernels test distances
//! themselves. Built lists are symmetric (j ∈ N(i) ⇔ i ∈ N(j)) whenever the parent list is and the
//! edge filter is symmetric, which the pair-flux limiter needs.

use super::state::PorousContext;
use super::PorousMaterial;
use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::Phase;
use glam::Vec3A;
use rayon::prelude::*;

/// Members per parallel task when a zone's neighbour list is built.
const MEMBER_CHUNK: usize = 256;

/// Borrowed geometry of a parent system (the packed arrays or another zone).
#[derive(Debug, Clone, Copy)]
pub struct ZoneParent<'a> {
    /// Positions (m).
    pub pos: &'a [Vec3A],
    /// Velocities (m/s).
    pub vel: &'a [Vec3A],
    /// Smoothing lengths (m).
    pub h: &'a [f32],
    /// Phases.
    pub phase: &'a [Phase],
    /// Body indices (`u32::MAX` for free fluid).
    pub body: &'a [u32],
    /// Neighbour list of the parent (parent indices).
    pub neighbors: &'a NeighborList,
}

impl<'a> PorousContext<'a> {
    /// This context's geometry as the parent of a [`Zone`].
    pub fn as_zone_parent(&self) -> ZoneParent<'a> {
        ZoneParent {
            pos: self.pos,
            vel: self.vel,
            h: self.h,
            phase: self.phase,
            body: self.body,
            neighbors: self.neighbors,
        }
    }
}

/// A subset of a parent system with local copies of its geometry and a local neighbour list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Zone {
    /// Parent index of every member, ascending.
    pub slots: Vec<u32>,
    /// Positions of the members (m), refreshed by [`Zone::refresh`].
    pub pos: Vec<Vec3A>,
    /// Velocities of the members (m/s).
    pub vel: Vec<Vec3A>,
    /// Smoothing lengths of the members (m).
    pub h: Vec<f32>,
    /// Phases of the members.
    pub phase: Vec<Phase>,
    /// Body indices of the members.
    pub body: Vec<u32>,
    /// Neighbour list in local indices, filtered to members.
    pub neighbors: NeighborList,
}

impl Zone {
    /// The members `members` (ascending parent indices) of `parent`, each keeping the parent
    /// neighbours j that are members and for which `keep(i, j)` holds (parent indices).
    pub fn build(
        parent: ZoneParent,
        members: Vec<u32>,
        keep: impl Fn(usize, usize) -> bool + Sync,
    ) -> Self {
        debug_assert!(members.windows(2).all(|w| w[0] < w[1]), "members ascending");
        let n_parent = parent.pos.len();
        let mut local = vec![u32::MAX; n_parent];
        for (k, &s) in members.iter().enumerate() {
            local[s as usize] = k as u32;
        }
        // Blocks of members in parallel, concatenated in order (the list does not depend on
        // the thread count).
        let blocks: Vec<(Vec<u32>, Vec<u32>)> = members
            .par_chunks(MEMBER_CHUNK)
            .map(|chunk| {
                let mut indices = Vec::new();
                let mut lens = Vec::with_capacity(chunk.len());
                for &s in chunk {
                    let i = s as usize;
                    let before = indices.len();
                    for &j in parent.neighbors.of(i) {
                        let lj = local[j as usize];
                        if lj != u32::MAX && keep(i, j as usize) {
                            indices.push(lj);
                        }
                    }
                    lens.push((indices.len() - before) as u32);
                }
                (indices, lens)
            })
            .collect();
        let mut offsets = Vec::with_capacity(members.len() + 1);
        let mut indices = Vec::with_capacity(blocks.iter().map(|b| b.0.len()).sum());
        offsets.push(0u32);
        for (block, lens) in blocks {
            let mut end = indices.len() as u32;
            for len in lens {
                end += len;
                offsets.push(end);
            }
            indices.extend_from_slice(&block);
        }
        let gather = |k: usize| members[k] as usize;
        let m = members.len();
        Self {
            pos: (0..m).map(|k| parent.pos[gather(k)]).collect(),
            vel: (0..m).map(|k| parent.vel[gather(k)]).collect(),
            h: (0..m).map(|k| parent.h[gather(k)]).collect(),
            phase: (0..m).map(|k| parent.phase[gather(k)]).collect(),
            body: (0..m).map(|k| parent.body[gather(k)]).collect(),
            slots: members,
            neighbors: NeighborList { offsets, indices },
        }
    }

    /// The porous zone: porous particles and every particle in their neighbour lists; porous
    /// members keep all their neighbours, other members their neighbours in the zone.
    pub fn porous(parent: ZoneParent) -> Self {
        let n = parent.pos.len();
        let mut member = vec![false; n];
        for i in 0..n {
            if parent.phase[i] == Phase::Porous {
                member[i] = true;
                for &j in parent.neighbors.of(i) {
                    member[j as usize] = true;
                }
            }
        }
        let members = (0..n as u32).filter(|&i| member[i as usize]).collect();
        Self::build(parent, members, |_, _| true)
    }

    /// The fluid–porous interface of this zone: fluid members with a porous neighbour and
    /// porous members with a fluid neighbour, keeping fluid–porous and fluid–fluid pairs.
    /// Its `slots` index this zone, whose neighbour list must be symmetric (the porous zone's
    /// is).
    pub fn interface(&self) -> Self {
        let nl = &self.neighbors;
        let n = self.len();
        // Scanned from the fluid side only (the list is symmetric): a porous member is in
        // the interface when a fluid member lists it. Most members are porous and touch no
        // fluid, so this visits a fraction of the pairs.
        let mut member = vec![false; n];
        for i in (0..n).filter(|&i| self.phase[i] == Phase::Fluid) {
            for &j in nl.of(i) {
                if self.phase[j as usize] == Phase::Porous {
                    member[i] = true;
                    member[j as usize] = true;
                }
            }
        }
        let members = (0..n as u32).filter(|&i| member[i as usize]).collect();
        let phase = &self.phase;
        Self::build(self.as_parent(), members, |i, j| {
            phase[i] == Phase::Fluid || phase[j] == Phase::Fluid
        })
    }

    /// This zone as the parent of a sub-zone.
    pub fn as_parent(&self) -> ZoneParent<'_> {
        ZoneParent {
            pos: &self.pos,
            vel: &self.vel,
            h: &self.h,
            phase: &self.phase,
            body: &self.body,
            neighbors: &self.neighbors,
        }
    }

    /// Number of members.
    #[inline]
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// True when the zone has no members.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Copies the current positions, velocities and smoothing lengths from the parent (same
    /// parent order as at [`Zone::build`]).
    pub fn refresh(&mut self, pos: &[Vec3A], vel: &[Vec3A], h: &[f32]) {
        for (k, &s) in self.slots.iter().enumerate() {
            let s = s as usize;
            self.pos[k] = pos[s];
            self.vel[k] = vel[s];
            self.h[k] = h[s];
        }
    }

    /// `parent[slot]` of every member.
    pub fn gather<T: Copy>(&self, parent: &[T]) -> Vec<T> {
        self.slots.iter().map(|&s| parent[s as usize]).collect()
    }

    /// Writes `local[k]` to `parent[slot_k]` for every member.
    pub fn scatter<T: Copy>(&self, local: &[T], parent: &mut [T]) {
        for (k, &s) in self.slots.iter().enumerate() {
            parent[s as usize] = local[k];
        }
    }

    /// The porous context of this zone.
    pub fn context<'a>(
        &'a self,
        periodic: &'a Periodicity,
        kernel: Kernel,
        gravity: Vec3A,
        fluid_density: f64,
        materials: &'a [PorousMaterial],
    ) -> PorousContext<'a> {
        PorousContext {
            pos: &self.pos,
            vel: &self.vel,
            h: &self.h,
            phase: &self.phase,
            body: &self.body,
            neighbors: &self.neighbors,
            periodic,
            kernel,
            gravity,
            fluid_density,
            materials,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::SUPPORT_RATIO;
    use crate::neighbors::brute_force;

    /// A 1D row: fluid | porous | boundary, spacing 1 cm, h = 1.2 cm (support 2.4 cm: two
    /// neighbours each side).
    fn row() -> (Vec<Vec3A>, Vec<f32>, Vec<Phase>, Vec<u32>, NeighborList) {
        let mut phase = vec![Phase::Fluid; 6];
        phase.extend(vec![Phase::Porous; 4]);
        phase.extend(vec![Phase::Boundary; 6]);
        let n = phase.len();
        let pos: Vec<Vec3A> = (0..n)
            .map(|i| Vec3A::new(0.01 * i as f32, 0.0, 0.0))
            .collect();
        let h = vec![0.012; n];
        let body = (0..n)
            .map(|i| {
                if phase[i] == Phase::Fluid {
                    u32::MAX
                } else {
                    0
                }
            })
            .collect();
        let nl = brute_force(&pos, &h, SUPPORT_RATIO, &Periodicity::default());
        (pos, h, phase, body, nl)
    }

    fn parent<'a>(
        d: &'a (Vec<Vec3A>, Vec<f32>, Vec<Phase>, Vec<u32>, NeighborList),
    ) -> ZoneParent<'a> {
        ZoneParent {
            pos: &d.0,
            vel: &d.0,
            h: &d.1,
            phase: &d.2,
            body: &d.3,
            neighbors: &d.4,
        }
    }

    fn symmetric(nl: &NeighborList) -> bool {
        (0..nl.len()).all(|i| {
            nl.of(i)
                .iter()
                .all(|&j| nl.of(j as usize).contains(&(i as u32)))
        })
    }

    /// Porous zone = porous particles 6..10 plus two neighbours on each side (4, 5 fluid;
    /// 10, 11 boundary); porous members keep their full lists; lists stay symmetric.
    #[test]
    fn porous_zone_is_the_one_ring_with_complete_porous_lists() {
        let d = row();
        let z = Zone::porous(parent(&d));
        assert_eq!(z.slots, (4..12).collect::<Vec<u32>>());
        for (k, &s) in z.slots.iter().enumerate() {
            if z.phase[k] == Phase::Porous {
                let global: Vec<u32> = d.4.of(s as usize).to_vec();
                let local: Vec<u32> = z
                    .neighbors
                    .of(k)
                    .iter()
                    .map(|&j| z.slots[j as usize])
                    .collect();
                assert_eq!(local, global, "porous member {s} lost neighbours");
            }
        }
        assert!(symmetric(&z.neighbors));
        assert_eq!(z.pos[0], d.0[4]);
    }

    /// Interface = fluid 4, 5 (porous within two spacings) and porous 6, 7 (fluid within two
    /// spacings); it keeps fluid–porous and fluid–fluid pairs only.
    #[test]
    fn interface_holds_only_fluid_porous_and_fluid_fluid_pairs() {
        let d = row();
        let z = Zone::porous(parent(&d));
        let i = z.interface();
        let parents: Vec<u32> = i.slots.iter().map(|&k| z.slots[k as usize]).collect();
        assert_eq!(parents, vec![4, 5, 6, 7]);
        assert!(symmetric(&i.neighbors));
        for k in 0..i.len() {
            for &j in i.neighbors.of(k) {
                let (a, b) = (i.phase[k], i.phase[j as usize]);
                assert!(
                    a == Phase::Fluid || b == Phase::Fluid,
                    "{a:?}–{b:?} pair kept"
                );
            }
        }
        // Porous 6 sees fluid 4 and 5 and nothing porous.
        assert_eq!(i.neighbors.of(2).len(), 2);
    }

    /// Gather and scatter are inverse on members and leave non-members untouched.
    #[test]
    fn gather_scatter_round_trip() {
        let d = row();
        let z = Zone::porous(parent(&d));
        let values: Vec<f64> = (0..16).map(|i| i as f64).collect();
        let local = z.gather(&values);
        let mut out = vec![-1.0; 16];
        z.scatter(&local, &mut out);
        for (i, &v) in out.iter().enumerate() {
            let expect = if (4..12).contains(&i) { i as f64 } else { -1.0 };
            assert_eq!(v, expect);
        }
    }
}
