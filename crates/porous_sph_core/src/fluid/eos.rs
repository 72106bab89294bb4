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
