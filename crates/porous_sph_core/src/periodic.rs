//! Periodic axes: minimum-image displacements and wrapping of positions.

use glam::Vec3A;

/// Which axes are periodic, and the periodic box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodicity {
    /// Periodic flag per axis.
    pub active: [bool; 3],
    /// Lower corner of the periodic box (m).
    pub min: Vec3A,
    /// Box length per axis (m); meaningful on periodic axes.
    pub length: Vec3A,
}

impl Default for Periodicity {
    fn default() -> Self {
        Self::none()
    }
}

impl Periodicity {
    /// No periodic axis.
    pub const fn none() -> Self {
        Self {
            active: [false; 3],
            min: Vec3A::ZERO,
            length: Vec3A::ONE,
        }
    }

    /// Periodic along `active` axes of the box [min, max].
    pub fn new(active: [bool; 3], min: Vec3A, max: Vec3A) -> Self {
        Self {
            active,
            min,
            length: max - min,
        }
    }

    /// True when any axis is periodic.
    #[inline]
    pub fn any(&self) -> bool {
        self.active[0] || self.active[1] || self.active[2]
    }

    /// Minimum-image displacement a − b, for positions inside the periodic box (|a − b| < L
    /// on every periodic axis, which [`Periodicity::wrap`] guarantees): one compare per axis,
    /// no rounding call.
    #[inline]
    pub fn delta(&self, a: Vec3A, b: Vec3A) -> Vec3A {
        let mut d = a - b;
        if self.any() {
            for k in 0..3 {
                if self.active[k] {
                    let l = self.length[k];
                    if d[k] > 0.5 * l {
                        d[k] -= l;
                    } else if d[k] < -0.5 * l {
                        d[k] += l;
                    }
                }
            }
        }
        d
    }

    /// Wraps a position into the periodic box on periodic axes.
    #[inline]
    pub fn wrap(&self, mut p: Vec3A) -> Vec3A {
        for k in 0..3 {
            if self.active[k] {
                let l = self.length[k];
                let mut v = (p[k] - self.min[k]).rem_euclid(l);
                if v >= l {
                    v = 0.0;
                }
                p[k] = self.min[k] + v;
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_and_wrap() {
        let p = Periodicity::new([true, false, false], Vec3A::ZERO, Vec3A::splat(1.0));
        let d = p.delta(Vec3A::new(0.95, 0.0, 0.0), Vec3A::new(0.05, 0.0, 0.0));
        assert!((d.x + 0.1).abs() < 1e-6);
        assert!((p.wrap(Vec3A::new(1.25, 2.0, 0.0)).x - 0.25).abs() < 1e-6);
        assert!((p.wrap(Vec3A::new(-0.25, 2.0, 0.0)).x - 0.75).abs() < 1e-6);
        assert_eq!(p.wrap(Vec3A::new(0.5, 2.0, 0.0)).y, 2.0);
    }
}
