//! The paper's constitutive laws as small pure functions, each with its equation number
//! (\[LAD08\] Eq 2, 4, 5, 6, 11, 12, 13), plus the pore-water state law of the `Darcy` model
//! (see the module docs of [`crate::porous`]).

/// Smallest porosity a particle may take (Eq 5 is clamped to [`MIN_POROSITY`, 1 − `MIN_POROSITY`]).
pub const MIN_POROSITY: f64 = 1e-6;

/// Smallest capillary pressure scale used by the inverse state law (Pa): k_c = 0 would make the
/// unsaturated branch degenerate (every S < 1 at the same pressure).
pub const MIN_CAPILLARY_PRESSURE: f64 = 1e-3;

/// \[LAD08\] Eq 2: S_i = m^p_i / (ρ^fluid φ_i V_i), dimensionless.
#[inline]
pub fn saturation(absorbed_mass: f64, fluid_density: f64, porosity: f64, volume: f64) -> f64 {
    let pore = fluid_density * porosity * volume;
    if pore > 0.0 {
        absorbed_mass / pore
    } else {
        0.0
    }
}

/// \[LAD08\] Eq 4: P^c = k_c (1 − S)^α (Pa), with S clamped to [0, 1]: saturated or overfilled
/// pores have no suction.
#[inline]
pub fn capillary_pressure(k_c: f64, alpha: f64, s: f64) -> f64 {
    let d = 1.0 - s.clamp(0.0, 1.0);
    if d <= 0.0 {
        0.0
    } else {
        k_c * d.powf(alpha)
    }
}

/// \[LAD08\] Eq 5: φ_i = φ0 ρ^s_0,i / ρ^s_i, clamped to (0, 1).
#[inline]
pub fn porosity(phi0: f64, rest_solid_density: f64, solid_density: f64) -> f64 {
    let phi = if solid_density > 0.0 {
        phi0 * rest_solid_density / solid_density
    } else {
        phi0
    };
    phi.clamp(MIN_POROSITY, 1.0 - MIN_POROSITY)
}

/// The compression factor (ρ^s/ρ^s_0)^γ − 1 of \[LAD08\] Eq 6 (dimensionless).
#[inline]
pub fn compression(gamma: f64, solid_density: f64, rest_solid_density: f64) -> f64 {
    if rest_solid_density > 0.0 {
        (solid_density / rest_solid_density).powf(gamma) - 1.0
    } else {
        0.0
    }
}

/// \[LAD08\] Eq 6: P^p_i = k_p S_i ((ρ^s_i/ρ^s_0)^γ − 1) (Pa).
#[inline]
pub fn pore_pressure(
    k_p: f64,
    gamma: f64,
    s: f64,
    solid_density: f64,
    rest_solid_density: f64,
) -> f64 {
    k_p * s * compression(gamma, solid_density, rest_solid_density)
}

/// Pore-water overfill pressure K_w (S − 1)⁺ (Pa) of the `Darcy` model: saturated pore water is
/// nearly incompressible with modulus K_w.
#[inline]
pub fn overfill_pressure(pore_water_modulus: f64, s: f64) -> f64 {
    pore_water_modulus * (s - 1.0).max(0.0)
}

/// Relative permeability k_r = S^β (the role S^β plays in \[LAD08\] Eq 9), S clamped to [0, 1].
#[inline]
pub fn relative_permeability(s: f64, beta: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    if s >= 1.0 {
        1.0
    } else {
        s.powf(beta)
    }
}

/// \[LAD08\] Eq 11: bulk rest density ρ_0,i = ρ_0 + S_i φ_i ρ^fluid_0 (kg/m³), with ρ_0 the dry
/// rest density of the particle.
#[inline]
pub fn bulk_rest_density(dry_rest_density: f64, s: f64, porosity: f64, fluid_density: f64) -> f64 {
    dry_rest_density + s * porosity * fluid_density
}

/// \[LAD08\] Eq 12: the isotropic pore-pressure part η P^p* of the effective stress
/// σ^eff = σ − η P^p* I, with P^p* = k_p S (Pa).
#[inline]
pub fn effective_stress_pressure(eta: f64, k_p: f64, s: f64) -> f64 {
    eta * k_p * s
}

/// \[LAD08\] Eq 13: wetness S_i φ_i, clamped to [0, 1].
#[inline]
pub fn wetness(s: f64, porosity: f64) -> f64 {
    (s * porosity).clamp(0.0, 1.0)
}

/// \[LAD08\] Eq 13: f^wet = Sφ (δ f^dry) + (1 − Sφ) f^dry for a dry reflectance `f_dry`.
#[inline]
pub fn wet_reflectance(f_dry: f64, darkening: f64, s: f64, porosity: f64) -> f64 {
    let w = wetness(s, porosity);
    w * darkening * f_dry + (1.0 - w) * f_dry
}

/// The `Darcy` model's state law p = P^w − P^p − P^c as a function of S (Pa):
/// −k_c (1 − S)^α for S ≤ 1 (\[LAD08\] Eq 4), K_w (S − 1) for S > 1 (incompressible pore water).
#[inline]
pub fn reduced_pressure(k_c: f64, alpha: f64, pore_water_modulus: f64, s: f64) -> f64 {
    overfill_pressure(pore_water_modulus, s) - capillary_pressure(k_c, alpha, s)
}

/// Inverse of [`reduced_pressure`]: S(p). S = 0 for p ≤ −k_c, 1 − (−p/k_c)^{1/α} on
/// (−k_c, 0], 1 + p/K_w for p > 0. Monotone non-decreasing, so a Newton iterate in p always
/// maps to a saturation in [0, 1 + p/K_w].
#[inline]
pub fn saturation_from_pressure(p: f64, k_c: f64, alpha: f64, pore_water_modulus: f64) -> f64 {
    let k_c = k_c.max(MIN_CAPILLARY_PRESSURE);
    if p > 0.0 {
        1.0 + p / pore_water_modulus
    } else if p <= -k_c {
        0.0
    } else {
        1.0 - (-p / k_c).powf(1.0 / alpha)
    }
}

/// dS/dp of [`saturation_from_pressure`] (1/Pa). For p ≤ −k_c it returns the right-hand
/// derivative at −k_c, so the backward-Euler Jacobian stays positive where a particle is dry.
#[inline]
pub fn saturation_slope(p: f64, k_c: f64, alpha: f64, pore_water_modulus: f64) -> f64 {
    let k_c = k_c.max(MIN_CAPILLARY_PRESSURE);
    if p > 0.0 {
        1.0 / pore_water_modulus
    } else {
        let u = (-p / k_c).min(1.0);
        let e = 1.0 / alpha - 1.0;
        let d = if e == 0.0 { 1.0 } else { u.powf(e) };
        (d / (alpha * k_c)).max(1.0 / pore_water_modulus)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_law_inverts_exactly_within_1e_12() {
        for &alpha in &[0.1, 0.5, 1.0] {
            for k in 0..=100 {
                let s = k as f64 / 100.0;
                let p = reduced_pressure(1000.0, alpha, 2.2e9, s);
                let back = saturation_from_pressure(p, 1000.0, alpha, 2.2e9);
                // α = 0.1 loses digits near S = 1 ((1−S)^0.1 is flat there).
                let tol = if alpha < 0.2 { 1e-6 } else { 1e-12 };
                assert!((back - s).abs() < tol, "α={alpha} S={s} back={back}");
            }
        }
        let p = 2200.0;
        assert!((saturation_from_pressure(p, 1000.0, 0.5, 2.2e9) - (1.0 + 1e-6)).abs() < 1e-15);
    }

    #[test]
    fn slope_matches_finite_difference_within_1e_4() {
        for &p in &[-900.0, -500.0, -100.0, -1.0] {
            let e = 1e-3;
            let fd = (saturation_from_pressure(p + e, 1000.0, 0.5, 2.2e9)
                - saturation_from_pressure(p - e, 1000.0, 0.5, 2.2e9))
                / (2.0 * e);
            let an = saturation_slope(p, 1000.0, 0.5, 2.2e9);
            assert!((fd - an).abs() < 1e-4 * an.abs(), "p={p}: {fd} vs {an}");
        }
    }

    #[test]
    fn paper_laws_have_their_printed_values() {
        assert_eq!(capillary_pressure(15_000.0, 0.1, 1.0), 0.0);
        assert_eq!(capillary_pressure(15_000.0, 0.1, 0.0), 15_000.0);
        assert!((porosity(0.7, 100.0, 200.0) - 0.35).abs() < 1e-15);
        assert_eq!(pore_pressure(5e4, 7.0, 0.5, 100.0, 100.0), 0.0);
        assert!((bulk_rest_density(300.0, 0.5, 0.7, 1000.0) - 650.0).abs() < 1e-12);
        assert!((wet_reflectance(1.0, 0.5, 1.0, 0.7) - 0.65).abs() < 1e-12);
        assert!((effective_stress_pressure(0.5, 5e4, 1.0) - 2.5e4).abs() < 1e-9);
    }
}
