//! Material parameters of an elastic solid, their validation, the Lamé constants and the
//! elastic time-step bound.

use std::fmt;

/// Which constitutive law gives the first Piola–Kirchhoff stress P(F).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ElasticModel {
    /// Corotated linear elasticity (Becker, Ihmsen & Teschner 2009 [BIT09]): Hooke's law on
    /// the rotation-free strain ε = ½(RᵀF + FᵀR) − I. Accurate for small strains at any
    /// rotation; no barrier against inversion.
    #[default]
    Corotated,
    /// Compressible Neo-Hookean (Bonet & Wood 2008, §6.4.3):
    /// Ψ = μ/2 (I₁ − 3) − μ ln J + λ/2 (ln J)²; Ψ → ∞ as J → 0, for large compression.
    NeoHookean,
}

/// Default Young's modulus E (Pa): a soft sponge.
pub const DEFAULT_YOUNGS_MODULUS: f64 = 1.0e5;
/// Largest accepted Young's modulus (Pa): steel is 2e11; anything stiffer is an input error.
pub const MAX_YOUNGS_MODULUS: f64 = 1.0e13;
/// Default Poisson's ratio ν (dimensionless).
pub const DEFAULT_POISSON_RATIO: f64 = 0.3;
/// Default density ρ (kg/m³).
pub const DEFAULT_DENSITY: f64 = 1000.0;
/// Accepted density range (kg/m³).
pub const DENSITY_RANGE: (f64, f64) = (1.0, 1.0e5);
/// Default Kelvin–Voigt viscosity η (Pa·s): no physical damping.
pub const DEFAULT_DAMPING: f64 = 0.0;
/// Default hourglass-control coefficient α of Ganzenmüller 2015 (dimensionless), of order one
/// as in his tests. It pushes the checkerboard zero-energy mode back
/// (tests/elastic_hourglass.rs) and leaves smooth deformations alone: on the 4-across T5
/// plate α = 0, 0.05, 0.5, 1 give periods 0.2760, 0.2759, 0.2755, 0.2750 s
/// (tests/elastic_plate.rs, `t5_plate_hourglass_sensitivity`), and the cantilever's bending
/// compliance is 1.0637 at 0.05 and 1.0633 at 1 (`cantilever_bulk_bends_as_the_discrete_beam`).
/// Under large compression a small α does not hold the modes: in the saturated sponge
/// squeezed to half height (hard case 3) α = 0.05 let skeleton particles reach 7.7 m/s
/// against the plate's 0.2 m/s, with det F down to 0.45 and the pore space growing by 14 %
/// in the 20 ms hold; α = 0.2 delayed it (2.1 m/s at the end), α = 0.5 and 1 held it (at most
/// 0.5 and 0.4 m/s, det F ≥ 0.61 and 0.635, the pore space consolidating through the hold;
/// measured in session 17). Any α > 0 costs about half the force pass (benches/elastic.rs).
pub const DEFAULT_HOURGLASS: f64 = 1.0;
/// Largest accepted hourglass coefficient (dimensionless); Ganzenmüller reports α ≲ 1–10.
pub const MAX_HOURGLASS: f64 = 100.0;

/// Courant number C of the elastic time-step bound Δt ≤ C h / c_p (dimensionless). With the
/// symplectic Euler stepper the highest SPH mode (wavelength ~2 dx) is stable for
/// ω_max Δt < 2; ω_max ≈ c_p π / dx = c_p 1.2π / h at h = 1.2 dx gives C < 0.53. 0.3 leaves
/// margin for the stiffer modes of free surfaces and the hourglass term.
pub const ELASTIC_CFL: f64 = 0.3;

/// Factor of the Kelvin–Voigt diffusion bound Δt ≤ f h² / ν_v (dimensionless): the fluid's
/// viscous factor ([`crate::integrate::TimestepParams::viscous_factor`] default 0.1), whose
/// derivation (Gershgorin bound of the SPH Laplacian at h = 1.2 dx) carries over.
pub const ELASTIC_VISCOUS_FACTOR: f64 = 0.1;

/// Parameters of an elastic material. Defaults: [`ElasticMaterial::default`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticMaterial {
    /// Young's modulus E (Pa). Default 1e5, range (0, 1e13].
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (dimensionless). Default 0.3, range (−1, 0.5) (0.5 is incompressible,
    /// where λ is infinite).
    pub poisson_ratio: f64,
    /// Density ρ (kg/m³) of the solid at rest. Default 1000, range [1, 1e5].
    pub density: f64,
    /// Kelvin–Voigt viscosity η (Pa·s) on the strain rate, σ_v = 2η D. Default 0, range ≥ 0.
    pub damping: f64,
    /// Constitutive law. Default [`ElasticModel::Corotated`].
    pub model: ElasticModel,
    /// Hourglass-control coefficient α of Ganzenmüller 2015 (dimensionless). Default 0.05,
    /// range [0, 100].
    pub hourglass: f64,
    /// Young's modulus of a porous skeleton when saturated (Pa), or `None` (default): the
    /// modulus does not depend on the water. With it, E(S) = E + (E_wet − E) S for saturation S
    /// in [0, 1], ν unchanged ([LAD08] §7: "Young's modulus generally seems to decrease with
    /// increasing water saturation"; the paper proposes the effective stress alone). Range
    /// (0, 1e13]; read only for porous skeletons.
    pub wet_youngs_modulus: Option<f64>,
}

impl Default for ElasticMaterial {
    fn default() -> Self {
        Self {
            youngs_modulus: DEFAULT_YOUNGS_MODULUS,
            poisson_ratio: DEFAULT_POISSON_RATIO,
            density: DEFAULT_DENSITY,
            damping: DEFAULT_DAMPING,
            model: ElasticModel::Corotated,
            hourglass: DEFAULT_HOURGLASS,
            wet_youngs_modulus: None,
        }
    }
}

/// A material parameter out of its valid range.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialError {
    /// Name of the offending field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// The valid range, in words with unit.
    pub expected: &'static str,
}

impl fmt::Display for MaterialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "elastic material: {} = {} is out of range (expected {})",
            self.field, self.value, self.expected
        )
    }
}

impl std::error::Error for MaterialError {}

impl ElasticMaterial {
    /// Checks every parameter against its range; the first offender is returned.
    pub fn validate(&self) -> Result<(), MaterialError> {
        let err = |field, value, expected| {
            Err(MaterialError {
                field,
                value,
                expected,
            })
        };
        let e = self.youngs_modulus;
        if !(e.is_finite() && e > 0.0 && e <= MAX_YOUNGS_MODULUS) {
            return err("youngs_modulus", e, "0 < E <= 1e13 Pa");
        }
        let nu = self.poisson_ratio;
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return err(
                "poisson_ratio",
                nu,
                "-1 < nu < 0.5 (0.5 is incompressible: lambda infinite)",
            );
        }
        let rho = self.density;
        if !(rho.is_finite() && rho >= DENSITY_RANGE.0 && rho <= DENSITY_RANGE.1) {
            return err("density", rho, "1 <= rho <= 1e5 kg/m^3");
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return err("damping", self.damping, "eta >= 0 Pa s");
        }
        if !(self.hourglass.is_finite() && self.hourglass >= 0.0 && self.hourglass <= MAX_HOURGLASS)
        {
            return err("hourglass", self.hourglass, "0 <= alpha <= 100");
        }
        if let Some(w) = self.wet_youngs_modulus {
            if !(w.is_finite() && w > 0.0 && w <= MAX_YOUNGS_MODULUS) {
                return err("wet_youngs_modulus", w, "0 < E_wet <= 1e13 Pa");
            }
        }
        Ok(())
    }

    /// E(S)/E (dimensionless) at saturation `s` (clamped to [0, 1]): 1 without a
    /// [`Self::wet_youngs_modulus`]. Both Lamé constants scale with it (ν is kept), so every
    /// elastic stress of the model scales with it too.
    pub fn wet_modulus_factor(&self, s: f64) -> f64 {
        match self.wet_youngs_modulus {
            Some(w) => 1.0 + (w / self.youngs_modulus - 1.0) * s.clamp(0.0, 1.0),
            None => 1.0,
        }
    }

    /// Shear modulus μ = E / (2(1 + ν)) (Pa).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// First Lamé parameter λ = E ν / ((1 + ν)(1 − 2ν)) (Pa).
    pub fn lame_lambda(&self) -> f64 {
        let nu = self.poisson_ratio;
        self.youngs_modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    }

    /// Bulk modulus K = E / (3(1 − 2ν)) (Pa).
    pub fn bulk_modulus(&self) -> f64 {
        self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson_ratio))
    }

    /// P-wave speed c_p = sqrt((λ + 2μ)/ρ) (m/s), the fastest elastic signal.
    pub fn p_wave_speed(&self) -> f64 {
        ((self.lame_lambda() + 2.0 * self.shear_modulus()) / self.density).sqrt()
    }

    /// Elastic time-step bound (s) at smoothing length `h` (m): the wave bound
    /// Δt ≤ C h / c_p with C = [`ELASTIC_CFL`] and, with Kelvin–Voigt damping, the explicit
    /// diffusion bound Δt ≤ [`ELASTIC_VISCOUS_FACTOR`] h² / ν_v with ν_v = 2η/ρ, the
    /// diffusivity of a longitudinal wave under σ_v = 2ηD (measured: a 6³ cube with η = 50 Pa·s
    /// at dx = 0.01 m blew up at the wave bound alone, 3.1e-4 s, against 2.9e-4 s for 0.1 h²/ν_v).
    pub fn max_time_step(&self, h: f64) -> f64 {
        // A skeleton that stiffens when wet is bounded by its wet wave speed.
        let stiffest = self.wet_modulus_factor(1.0).max(1.0);
        let wave = ELASTIC_CFL * h / (self.p_wave_speed() * stiffest.sqrt());
        if self.damping > 0.0 {
            let nu_v = 2.0 * self.damping / self.density;
            wave.min(ELASTIC_VISCOUS_FACTOR * h * h / nu_v)
        } else {
            wave
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lame_constants_and_wave_speed() {
        // E = 2e6, ν = 0.3975 (the T5 plate): μ = 7.156e5, λ = 2.775e6, c_p = 64.86 m/s.
        let m = ElasticMaterial {
            youngs_modulus: 2.0e6,
            poisson_ratio: 0.3975,
            ..Default::default()
        };
        assert!((m.shear_modulus() - 7.1556e5).abs() < 1e2);
        assert!((m.lame_lambda() - 2.7746e6).abs() < 1e3);
        assert!((m.p_wave_speed() - 64.86).abs() < 0.01);
        // Identity: K = λ + 2μ/3.
        assert!(
            (m.bulk_modulus() - (m.lame_lambda() + 2.0 * m.shear_modulus() / 3.0)).abs() < 1e-6
        );
        assert!((m.max_time_step(0.006) - ELASTIC_CFL * 0.006 / m.p_wave_speed()).abs() < 1e-15);
    }

    #[test]
    fn validate_refuses_out_of_range() {
        assert!(ElasticMaterial::default().validate().is_ok());
        let bad = |m: ElasticMaterial, field: &str| {
            let e = m.validate().unwrap_err();
            assert_eq!(e.field, field);
            assert!(e.to_string().contains(field));
        };
        let d = ElasticMaterial::default();
        bad(
            ElasticMaterial {
                poisson_ratio: 0.5,
                ..d
            },
            "poisson_ratio",
        );
        bad(
            ElasticMaterial {
                poisson_ratio: f64::NAN,
                ..d
            },
            "poisson_ratio",
        );
        bad(
            ElasticMaterial {
                youngs_modulus: 0.0,
                ..d
            },
            "youngs_modulus",
        );
        bad(
            ElasticMaterial {
                youngs_modulus: -1.0,
                ..d
            },
            "youngs_modulus",
        );
        bad(ElasticMaterial { density: 0.0, ..d }, "density");
        bad(ElasticMaterial { damping: -1.0, ..d }, "damping");
        bad(
            ElasticMaterial {
                hourglass: -0.1,
                ..d
            },
            "hourglass",
        );
        bad(
            ElasticMaterial {
                wet_youngs_modulus: Some(0.0),
                ..d
            },
            "wet_youngs_modulus",
        );
    }

    /// E(S)/E is linear in S from 1 (dry) to E_wet/E (saturated), clamped outside [0, 1]; a
    /// skeleton that stiffens when wet is bounded by its wet wave speed.
    #[test]
    fn wet_modulus_factor_interpolates_and_bounds_the_step() {
        let m = ElasticMaterial {
            youngs_modulus: 1.0e5,
            wet_youngs_modulus: Some(4.0e4),
            ..Default::default()
        };
        assert_eq!(m.wet_modulus_factor(0.0), 1.0);
        assert!((m.wet_modulus_factor(0.5) - 0.7).abs() < 1e-12);
        assert!((m.wet_modulus_factor(1.0) - 0.4).abs() < 1e-12);
        assert!((m.wet_modulus_factor(1.5) - 0.4).abs() < 1e-12);
        assert_eq!(ElasticMaterial::default().wet_modulus_factor(1.0), 1.0);
        let dry = ElasticMaterial::default();
        assert_eq!(m.max_time_step(0.006), dry.max_time_step(0.006));
        let stiffer = ElasticMaterial {
            wet_youngs_modulus: Some(4.0e5),
            ..Default::default()
        };
        assert!((stiffer.max_time_step(0.006) - 0.5 * dry.max_time_step(0.006)).abs() < 1e-15);
    }
}
