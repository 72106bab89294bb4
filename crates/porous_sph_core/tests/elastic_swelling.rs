//! Free swelling under a uniform pore pressure (issue 12 acceptance, [LAD08] Eq. 12 with the
//! Biot coefficient η): a free cube whose pores hold pressure p expands until its skeleton's
//! stress σ' balances η p I: ΔV/V = 3(1 − 2ν) η p / E (small strain). This is the closed form
//! behind the paper's Fig. 4 volume-gain ordering (softer or more pressurised swells more).
//! Run: cargo test --release -p porous_sph_core --test elastic_swelling -- --nocapture

mod elastic_common;

use elastic_common::{lattice, rest_of, H_OVER_DX};
use porous_sph_core::elastic::stepper::Stepper;
use porous_sph_core::elastic::ElasticMaterial;
use porous_sph_core::{Periodicity, Vec3A};

const DX: f32 = 0.01;

/// Relaxes a free n³ cube under the uniform pore term `eta_p` (Pa) with velocity drag and
/// returns the mean (J − 1) of its interior particles (two layers in from every face).
fn swelling(n: usize, mat: &ElasticMaterial, eta_p: f32) -> f64 {
    swelling_at(n, mat, eta_p, 1.0)
}

/// [`swelling`] with every particle's modulus scaled by `scale` (`ElasticScratch::
/// modulus_scale`, a soaked skeleton's E(S)/E).
fn swelling_at(n: usize, mat: &ElasticMaterial, eta_p: f32, scale: f32) -> f64 {
    let pos = lattice([n, n, n], DX, Vec3A::ZERO);
    let rest = rest_of(&pos, DX, &Periodicity::none());
    let mut s = Stepper::new(&rest, &pos, mat.density);
    s.scratch.pore_term = vec![eta_p; pos.len()];
    if scale != 1.0 {
        s.scratch.modulus_scale = vec![scale; pos.len()];
    }
    let dt = mat.max_time_step(f64::from(H_OVER_DX * DX));
    let length = n as f64 * f64::from(DX);
    let c_e = (mat.youngs_modulus / mat.density).sqrt();
    s.drag = std::f64::consts::PI * c_e / length;
    for _ in 0..3000 {
        s.step(&rest, mat, dt).expect("step");
    }
    let interior = |i: usize| {
        let (x, y, z) = (i % n, (i / n) % n, i / (n * n));
        [x, y, z].iter().all(|&c| c >= 2 && c < n - 2)
    };
    let js: Vec<f64> = (0..pos.len())
        .filter(|&i| interior(i))
        .map(|i| f64::from(s.scratch.deformation[i].determinant()) - 1.0)
        .collect();
    js.iter().sum::<f64>() / js.len() as f64
}

/// ΔV/V of the interior against 3(1 − 2ν) η p / E within 5 %, for two Poisson ratios (the
/// ordering: ν = 0.2 swells 1.5× more than ν = 0.3 at the same p), and twice the pressure
/// doubles it (linear regime).
#[test]
fn uniform_pore_pressure_swells_a_free_body_by_the_closed_form() {
    for nu in [0.2, 0.3] {
        let mat = ElasticMaterial {
            youngs_modulus: 1.0e5,
            poisson_ratio: nu,
            density: 1000.0,
            ..Default::default()
        };
        let p = 100.0f32;
        let expected = 3.0 * (1.0 - 2.0 * nu) * f64::from(p) / mat.youngs_modulus;
        let got = swelling(10, &mat, p);
        let err = (got - expected) / expected;
        println!(
            "ν = {nu}: ΔV/V = {got:.5e}, closed form {expected:.5e} ({:+.2} %)",
            100.0 * err
        );
        assert!(err.abs() < 0.05, "ν = {nu}: {got:.4e} vs {expected:.4e}");
        let doubled = swelling(10, &mat, 2.0 * p);
        let ratio = doubled / got;
        assert!(
            (ratio - 2.0).abs() < 0.02,
            "twice the pressure: ratio {ratio:.4}"
        );
    }
}

/// A saturation-dependent modulus ([LAD08] §7; `ElasticMaterial::wet_youngs_modulus`): a
/// soaked skeleton at E(S) = E/2 swells by the closed form with E/2, i.e. twice the dry
/// skeleton's swelling, within 2 % (the stress scales with both Lamé constants, ν unchanged).
#[test]
fn a_softer_wet_modulus_swells_by_the_closed_form_of_the_softer_modulus() {
    let mat = ElasticMaterial {
        youngs_modulus: 1.0e5,
        poisson_ratio: 0.3,
        density: 1000.0,
        wet_youngs_modulus: Some(0.5e5),
        ..Default::default()
    };
    let p = 100.0f32;
    let dry = swelling(10, &mat, p);
    let soaked = swelling_at(10, &mat, p, mat.wet_modulus_factor(1.0) as f32);
    let ratio = soaked / dry;
    println!("wet modulus E/2: ΔV/V {soaked:.5e} against {dry:.5e} dry (ratio {ratio:.4})");
    assert!((ratio - 2.0).abs() < 0.04, "ratio {ratio:.4}");
}
