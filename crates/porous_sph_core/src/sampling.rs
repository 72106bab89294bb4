//! Particle sampling of shapes on a cubic lattice of spacing dx.
//!
//! Filled shapes place a particle at every lattice point inside (lattice aligned to the shape's
//! lower corner, offset by dx/2 so a box [a, b] of width n·dx gets exactly n particles a side).
//! Walls are sampled as `layers` lattice layers outside the free region, so that the first
//! layer sits dx/2 outside the wall plane and the fluid's first layer dx/2 inside it.
//!
//! The lattice of a box is counted in checked `u64` arithmetic by [`lattice_dims`] before
//! anything is allocated; filtered shapes (spheres, cylinders, containers, funnels, meshes)
//! walk their bounding lattice lazily and only store the points they keep. Callers that take
//! shapes from untrusted input check [`lattice_count`] against their budget first: a lattice
//! that does not fit [`MAX_LATTICE_POINTS`] samples to nothing rather than overflowing.

use glam::Vec3A;

/// Largest number of lattice points one sampling call walks (2^40, about 1.1e12); a box
/// whose lattice is larger, or whose extent is not finite, samples to no point. Loaders
/// enforce far smaller budgets before sampling; this bound only keeps the arithmetic exact.
pub const MAX_LATTICE_POINTS: u64 = 1 << 40;

/// Lattice points per axis of the box [min, max] at spacing `dx` (at least 1 per axis, as
/// [`fill_box`] samples), or `None` when an extent or `dx` is not finite and positive or the
/// total exceeds [`MAX_LATTICE_POINTS`].
pub fn lattice_dims(min: Vec3A, max: Vec3A, dx: f32) -> Option<[u64; 3]> {
    if !(dx.is_finite() && dx > 0.0) {
        return None;
    }
    let mut dims = [1u64; 3];
    let mut total = 1u64;
    for (a, d) in dims.iter_mut().enumerate() {
        let n = ((max[a] - min[a]) / dx).round();
        if n.is_nan() || n > MAX_LATTICE_POINTS as f32 {
            return None;
        }
        // Saturating float-to-int conversion; negative widths keep one layer.
        *d = (n as u64).max(1);
        total = total.checked_mul(*d)?;
    }
    (total <= MAX_LATTICE_POINTS).then_some(dims)
}

/// Lattice points of [min, max] at spacing `dx` (checked; `None` as for [`lattice_dims`]).
pub fn lattice_count(min: Vec3A, max: Vec3A, dx: f32) -> Option<u64> {
    lattice_dims(min, max, dx).map(|d| d[0] * d[1] * d[2])
}

/// The lattice points of the box [min, max], lazily, in the order of [`fill_box`]; empty when
/// [`lattice_dims`] refuses the box.
pub fn lattice_points(min: Vec3A, max: Vec3A, dx: f32) -> impl Iterator<Item = Vec3A> {
    let [nx, ny, nz] = lattice_dims(min, max, dx).unwrap_or([0; 3]);
    (0..nz).flat_map(move |k| {
        (0..ny).flat_map(move |j| {
            (0..nx)
                .map(move |i| min + Vec3A::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5) * dx)
        })
    })
}

/// Largest number of points reserved up front by a sampling call (2^24); beyond, the vector
/// grows as points are kept.
const MAX_RESERVED_POINTS: u64 = 1 << 24;

/// Points of a lattice of spacing `dx` inside the axis-aligned box [min, max] (none when
/// [`lattice_dims`] refuses the box).
pub fn fill_box(min: Vec3A, max: Vec3A, dx: f32) -> Vec<Vec3A> {
    let n = lattice_count(min, max, dx).unwrap_or(0);
    let mut out = Vec::with_capacity(n.min(MAX_RESERVED_POINTS) as usize);
    out.extend(lattice_points(min, max, dx));
    out
}

/// Lattice points inside the sphere.
pub fn fill_sphere(center: Vec3A, radius: f32, dx: f32) -> Vec<Vec3A> {
    lattice_points(
        center - Vec3A::splat(radius),
        center + Vec3A::splat(radius),
        dx,
    )
    .filter(|p| (*p - center).length() <= radius)
    .collect()
}

/// Lattice points inside the cylinder from `base` along `axis` (vector whose length is the
/// height) with the given radius.
pub fn fill_cylinder(base: Vec3A, axis: Vec3A, radius: f32, dx: f32) -> Vec<Vec3A> {
    let len = axis.length();
    let dir = axis / len;
    let lo = base.min(base + axis) - Vec3A::splat(radius);
    let hi = base.max(base + axis) + Vec3A::splat(radius);
    lattice_points(lo, hi, dx)
        .filter(|p| {
            let d = *p - base;
            let t = d.dot(dir);
            t >= 0.0 && t <= len && (d - dir * t).length() <= radius
        })
        .collect()
}

/// Walls of a container around the free region [min, max]: `layers` layers on the floor and the
/// four sides (and the lid unless `open_top`), z up.
pub fn container(min: Vec3A, max: Vec3A, dx: f32, layers: u32, open_top: bool) -> Vec<Vec3A> {
    let t = layers as f32 * dx;
    let top = if open_top { max.z } else { max.z + t };
    let lo = min - Vec3A::splat(t);
    let hi = Vec3A::new(max.x + t, max.y + t, top);
    lattice_points(lo, hi, dx)
        .filter(|p| {
            let inside = p.x > min.x
                && p.x < max.x
                && p.y > min.y
                && p.y < max.y
                && p.z > min.z
                && p.z < max.z;
            !inside
        })
        .collect()
}

/// A square wall patch of half-width `half_extent` through `point`, `layers` thick behind the
/// plane (opposite to `normal`); none when its lattice exceeds [`MAX_LATTICE_POINTS`].
pub fn plane(point: Vec3A, normal: Vec3A, half_extent: f32, dx: f32, layers: u32) -> Vec<Vec3A> {
    let n = normal.normalize();
    let helper = if n.x.abs() < 0.9 { Vec3A::X } else { Vec3A::Y };
    let u = n.cross(helper).normalize();
    let v = n.cross(u);
    let m = (half_extent / dx).round();
    // Checked as a lattice: a patch wider than MAX_LATTICE_POINTS samples to nothing.
    let side = 2.0 * m as f64;
    if !(side.is_finite() && side * side * layers as f64 <= MAX_LATTICE_POINTS as f64) {
        return Vec::new();
    }
    let m = m as i64;
    let mut out = Vec::with_capacity(
        ((side * side) as u64 * layers as u64).min(MAX_RESERVED_POINTS) as usize,
    );
    for l in 0..layers {
        for a in -m..m {
            for b in -m..m {
                out.push(
                    point + u * ((a as f32 + 0.5) * dx) + v * ((b as f32 + 0.5) * dx)
                        - n * ((l as f32 + 0.5) * dx),
                );
            }
        }
    }
    out
}

/// A funnel: a conical shell with its axis along −z, from `top_radius` at `top_center` down to
/// `bottom_radius` at `height` below, `layers` thick outside the cone surface.
pub fn funnel(
    top_center: Vec3A,
    top_radius: f32,
    bottom_radius: f32,
    height: f32,
    dx: f32,
    layers: u32,
) -> Vec<Vec3A> {
    let t = layers as f32 * dx;
    let rmax = top_radius.max(bottom_radius) + t;
    let lo = top_center - Vec3A::new(rmax, rmax, height);
    let hi = top_center + Vec3A::new(rmax, rmax, 0.0);
    let slope = (top_radius - bottom_radius) / height;
    let cos = 1.0 / (1.0 + slope * slope).sqrt();
    lattice_points(lo, hi, dx)
        .filter(|p| {
            let depth = top_center.z - p.z;
            let r_cone = top_radius - slope * depth;
            let rr = Vec3A::new(p.x - top_center.x, p.y - top_center.y, 0.0).length();
            let dist = (rr - r_cone) * cos;
            (0.0..t).contains(&dist)
        })
        .collect()
}

/// A closed triangle mesh for inside tests.
#[derive(Debug, Clone, Default)]
pub struct TriMesh {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3A>,
    /// Triangles as vertex index triples.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Axis-aligned bounds.
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        let mut lo = Vec3A::splat(f32::MAX);
        let mut hi = Vec3A::splat(f32::MIN);
        for v in &self.vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        (lo, hi)
    }

    /// Generalised winding number of `p` (≈1 inside a closed, outward-oriented mesh, ≈0 outside;
    /// Jacobson et al. 2013, via Van Oosterom & Strackee's solid angle).
    pub fn winding_number(&self, p: Vec3A) -> f32 {
        let mut total = 0.0f32;
        for t in &self.triangles {
            let a = self.vertices[t[0] as usize] - p;
            let b = self.vertices[t[1] as usize] - p;
            let c = self.vertices[t[2] as usize] - p;
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
            total += 2.0 * num.atan2(den);
        }
        total / (4.0 * std::f32::consts::PI)
    }

    /// Lattice points inside the mesh.
    pub fn fill(&self, dx: f32) -> Vec<Vec3A> {
        let (lo, hi) = self.bounds();
        lattice_points(lo, hi, dx)
            .filter(|p| self.winding_number(*p) > 0.5)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_counts_and_volume_are_exact() {
        let pts = fill_box(Vec3A::ZERO, Vec3A::new(0.1, 0.05, 0.02), 0.01);
        assert_eq!(pts.len(), 10 * 5 * 2);
        assert!((pts[0] - Vec3A::splat(0.005)).length() < 1e-6);
    }

    #[test]
    fn sphere_volume_within_3_percent() {
        let dx = 0.01;
        let pts = fill_sphere(Vec3A::ZERO, 0.2, dx);
        let v = pts.len() as f32 * dx * dx * dx;
        let exact = 4.0 / 3.0 * std::f32::consts::PI * 0.008;
        assert!((v / exact - 1.0).abs() < 0.03, "{v} vs {exact}");
    }

    #[test]
    fn container_leaves_interior_free() {
        let pts = container(Vec3A::ZERO, Vec3A::splat(0.1), 0.01, 2, true);
        assert!(pts.iter().all(|p| !(p.x > 0.0
            && p.x < 0.1
            && p.y > 0.0
            && p.y < 0.1
            && p.z > 0.0)));
        assert!(pts.iter().any(|p| p.z < 0.0));
    }

    #[test]
    fn cube_mesh_fill_matches_box_fill() {
        let v = |x: f32, y: f32, z: f32| Vec3A::new(x, y, z);
        let vertices = vec![
            v(0.0, 0.0, 0.0),
            v(0.1, 0.0, 0.0),
            v(0.1, 0.1, 0.0),
            v(0.0, 0.1, 0.0),
            v(0.0, 0.0, 0.1),
            v(0.1, 0.0, 0.1),
            v(0.1, 0.1, 0.1),
            v(0.0, 0.1, 0.1),
        ];
        let triangles = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        let mesh = TriMesh {
            vertices,
            triangles,
        };
        assert!((mesh.winding_number(v(0.05, 0.05, 0.05)).abs() - 1.0).abs() < 1e-4);
        assert!(mesh.winding_number(v(0.5, 0.05, 0.05)).abs() < 1e-4);
        assert_eq!(mesh.fill(0.01).len(), 1000);
    }
}
