//! Kelvin–Voigt damping and the shear wave speed: a standing shear wave in a fully periodic
//! box. Run: cargo test --release -p porous_sph_core --test elastic_damping -- --nocapture

mod elastic_common;

use elastic_common::{lattice, rest_of, H_OVER_DX};
use porous_sph_core::elastic::stepper::Stepper;
use porous_sph_core::elastic::{ElasticMaterial, ElasticModel};
use porous_sph_core::{Periodicity, Vec3A};

const DX: f32 = 0.01;
const NX: usize = 32;
const NT: usize = 5;

/// Standing shear wave u_y = A sin(k x), k = 2π/L_x, in a box periodic on all axes
/// (32 × 5 × 5 particles, 32 per wavelength), amplitude 1e-3 L_x. Continuum
/// (Kelvin–Voigt, σ_xy = μ γ + η γ̇): ω = c_s k with c_s = sqrt(μ/ρ), amplitude decay rate
/// β = η k² / (2ρ) (light damping). Measured from the projected amplitude's zero crossings
/// and extrema: frequency within 3 % of c_s k, β within 10 % of η k²/(2ρ), and β/β_ref
/// within 2 % of (ω_meas/ω)² (both scale with the discrete k², so their ratio isolates the
/// damping law from the SPH dispersion); with η = 0 the amplitude is kept to 1 % over three
/// periods. Hourglass control off (pure physics). At 16 per wavelength: period +2.9 %,
/// β −5.4 %, consistent with k_eff² 5.6 % low.
#[test]
fn shear_wave_speed_and_kelvin_voigt_decay() {
    let lx = NX as f32 * DX;
    let pos = lattice([NX, NT, NT], DX, Vec3A::ZERO);
    let per = Periodicity::new(
        [true; 3],
        Vec3A::ZERO,
        Vec3A::new(lx, NT as f32 * DX, NT as f32 * DX),
    );
    let rest = rest_of(&pos, DX, &per);
    let k = 2.0 * std::f64::consts::PI / lx as f64;
    for eta in [0.0, 10.0] {
        let mat = ElasticMaterial {
            youngs_modulus: 1e5,
            poisson_ratio: 0.3,
            density: 1000.0,
            damping: eta,
            model: ElasticModel::Corotated,
            hourglass: 0.0,
            wet_youngs_modulus: None,
        };
        let cs = (mat.shear_modulus() / mat.density).sqrt();
        let omega = cs * k;
        let period = 2.0 * std::f64::consts::PI / omega;
        let mut s = Stepper::new(&rest, &pos, mat.density);
        let amp = 1e-3 * lx as f64;
        let modes: Vec<f64> = pos.iter().map(|p| (k * p.x as f64).sin()).collect();
        for (x, m) in s.pos.iter_mut().zip(&modes) {
            x.y += amp * m;
        }
        let project = |s: &Stepper| -> f64 {
            let num: f64 = (0..pos.len())
                .map(|i| (s.pos[i].y - pos[i].y as f64) * modes[i])
                .sum();
            let den: f64 = modes.iter().map(|m| m * m).sum();
            num / den
        };
        let dt = mat.max_time_step((H_OVER_DX * DX) as f64);
        let steps = (3.0 * period / dt).ceil() as usize;
        let (mut prev, mut cur_ext) = (project(&s), 0.0f64);
        let (mut crossings, mut extrema) = (Vec::new(), Vec::new());
        for _ in 0..steps {
            s.step(&rest, &mat, dt).expect("step");
            let a = project(&s);
            if a.abs() > cur_ext.abs() {
                cur_ext = a;
            }
            if (prev < 0.0) != (a < 0.0) {
                crossings.push(s.time - dt * a / (a - prev));
                extrema.push(cur_ext.abs());
                cur_ext = 0.0;
            }
            prev = a;
        }
        let halves: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let t_meas = 2.0 * halves.iter().sum::<f64>() / halves.len() as f64;
        // Extrema after the first (the first half-interval starts at the peak itself).
        let e = &extrema[1..];
        let ratio = e[e.len() - 1] / e[0];
        let beta = -ratio.ln() / ((e.len() - 1) as f64 * 0.5 * t_meas);
        let beta_ref = eta * k * k / (2.0 * mat.density);
        println!(
            "eta = {eta} Pa s: period {t_meas:.5} s vs {period:.5} s ({:+.2} %), decay rate {beta:.3} 1/s vs {beta_ref:.3} 1/s, extrema {e:.4?}",
            100.0 * (t_meas / period - 1.0)
        );
        assert!(
            (t_meas / period - 1.0).abs() < 0.03,
            "shear wave period {t_meas} vs {period}"
        );
        if eta == 0.0 {
            assert!(
                (ratio - 1.0).abs() < 0.01,
                "undamped amplitude ratio {ratio}"
            );
        } else {
            assert!(
                (beta / beta_ref - 1.0).abs() < 0.10,
                "decay rate {beta} vs {beta_ref}"
            );
            let k2_ratio = (period / t_meas).powi(2);
            assert!(
                (beta / beta_ref / k2_ratio - 1.0).abs() < 0.02,
                "decay {beta} vs dispersion-corrected {}",
                beta_ref * k2_ratio
            );
        }
    }
}
