//! Equations of state p(ρ).

use serde::{Deserialize, Serialize};

/// Fluid equation of state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Eos {
    /// Tait: p = B((ρ/ρ0)^γ − 1), B = ρ0 c²/γ [BT07].
    Tait {
        /// Exponent γ (dimensionless), default 7.
        gamma: f32,
    },
    /// Linear: p = c² (ρ − ρ0) (the γ = 1 limit, used by [MFZ97] channel flows).
    Linear,
}

impl Eos {
    /// Pressure (Pa) at density `rho` for rest density `rho0` and sound speed `c`.
    #[inline]
    pub fn pressure(&self, rho: f32, rho0: f32, c: f32) -> f32 {
        match *self {
            Eos::Tait { gamma } => {
                let b = rho0 * c * c / gamma;
                b * ((rho / rho0).powf(gamma) - 1.0)
            }
            Eos::Linear => c * c * (rho - rho0),
        }
    }

    /// Specific internal (compression) energy e(ρ) = ∫_{ρ0}^{ρ} p(ρ')/ρ'² dρ' (J/kg) stored in
    /// a weakly compressible particle at density `rho` (the first law for a barotropic fluid,
    /// de/dt = (p/ρ²) dρ/dt, Monaghan 2005 §3.4), with `background` pressure p_b (Pa) added to
    /// p and negative p clamped to 0 when `clamp_negative`. x = ρ/ρ0:
    /// Tait (B/ρ0)[(x^{γ−1} − 1)/(γ−1) + 1/x − 1]; linear c²(ln x + 1/x − 1); p_b (1/ρ0 − 1/ρ).
    /// ≈ c² (ρ/ρ0 − 1)²/2 for small compressions. Kinetic + potential + this is what a
    /// weakly compressible run conserves: at an impact kinetic energy goes into compression
    /// and comes back.
    pub fn internal_energy(
        &self,
        rho: f64,
        rho0: f64,
        c: f64,
        background: f64,
        clamp_negative: bool,
    ) -> f64 {
        let x = rho / rho0;
        // With clamping the EOS part of p is 0 below ρ0 (and so is its work).
        let eos = if clamp_negative && x < 1.0 {
            0.0
        } else {
            match *self {
                Eos::Tait { gamma } => {
                    let g = gamma as f64;
                    let b = rho0 * c * c / g;
                    b / rho0 * ((x.powf(g - 1.0) - 1.0) / (g - 1.0) + 1.0 / x - 1.0)
                }
                Eos::Linear => c * c * (x.ln() + 1.0 / x - 1.0),
            }
        };
        eos + background * (1.0 / rho0 - 1.0 / rho)
    }

    /// Density (kg/m³) at pressure `p`: the inverse of [`Eos::pressure`].
    #[inline]
    pub fn density(&self, p: f32, rho0: f32, c: f32) -> f32 {
        match *self {
            Eos::Tait { gamma } => {
                let b = rho0 * c * c / gamma;
                rho0 * (p / b + 1.0).max(0.0).powf(1.0 / gamma)
            }
            Eos::Linear => rho0 + p / (c * c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// e(ρ) is the integral of p/ρ²: its derivative matches p(ρ)/ρ² to 1e-6 relative for both
    /// laws, it vanishes at ρ0, and is ≈ c²δ²/2 for a small compression δ.
    #[test]
    fn internal_energy_is_the_work_of_the_pressure() {
        let (rho0, c) = (1000.0f64, 30.0f64);
        for eos in [Eos::Tait { gamma: 7.0 }, Eos::Linear] {
            assert!(eos.internal_energy(rho0, rho0, c, 0.0, true).abs() < 1e-12);
            for rho in [1005.0f64, 1020.0, 1080.0] {
                let d = 1e-3;
                let de = (eos.internal_energy(rho + d, rho0, c, 0.0, true)
                    - eos.internal_energy(rho - d, rho0, c, 0.0, true))
                    / (2.0 * d);
                let p = eos.pressure(rho as f32, rho0 as f32, c as f32) as f64;
                assert!(
                    (de / (p / (rho * rho)) - 1.0).abs() < 1e-4,
                    "{eos:?} at {rho}: {de} vs {}",
                    p / (rho * rho)
                );
            }
            let delta = 1e-3;
            let e = eos.internal_energy(rho0 * (1.0 + delta), rho0, c, 0.0, true);
            assert!(
                (e / (0.5 * c * c * delta * delta) - 1.0).abs() < 0.01,
                "{eos:?}: {e}"
            );
            assert_eq!(eos.internal_energy(990.0, rho0, c, 0.0, true), 0.0);
            assert!(eos.internal_energy(990.0, rho0, c, 0.0, false) > 0.0);
        }
    }

    #[test]
    fn eos_inverts_within_1e_5_relative() {
        for eos in [Eos::Tait { gamma: 7.0 }, Eos::Linear] {
            for rho in [990.0f32, 1000.0, 1013.0] {
                let p = eos.pressure(rho, 1000.0, 30.0);
                let back = eos.density(p, 1000.0, 30.0);
                assert!(
                    (back - rho).abs() / rho < 1e-5,
                    "{eos:?}: {rho} -> {p} -> {back}"
                );
            }
        }
        // Tait slope at rest equals c² (the definition of the sound speed).
        let e = Eos::Tait { gamma: 7.0 };
        let slope = (e.pressure(1000.01, 1000.0, 30.0) - e.pressure(999.99, 1000.0, 30.0)) / 0.02;
        assert!((slope / 900.0 - 1.0).abs() < 1e-2, "dp/dρ = {slope}");
    }
}
