//! The bulk volume rate of a porous skeleton (`porous::consolidation`): dV_k/dt = Σ_j
//! b_kj·(v_j − v_k) must be the current configuration's V_k ∇·v at any deformation, so that
//! a squeezed sponge's pore space follows its skeleton. Tested through
//! `add_displacement_volume`, which adds the rate's change for a displacement field δ
//! (with every particle displaced, ΔV_k = Σ_j b_kj·(δ_j − δ_k), the rate times Δt for δ = v Δt).
//!
//! Reference: for an affine deformation x = F X with volumes V = V0 det F and a linear
//! displacement δ = ε D x, the exact change of a particle's volume is ε V tr D. Tolerance 1e-3
//! of it at the lattice's centre particle (f32 positions, f64 sums). The rest-frame rate
//! (V0 and λ of the rest state at the current distances, before session 17) gave, on these
//! cases in order: 1.000, 2.908, 1.978, 0.583, 1.508, 0.988, 1.468 (measured): the test fails
//! on it.

mod elastic_common;

use elastic_common::{lattice, rest_of_with};
use glam::{DMat3, DVec3, Mat3A};
use porous_sph_core::elastic::{GradientCorrection, RestState};
use porous_sph_core::porous::consolidation::{add_displacement_volume, volume_rate_normalisation};
use porous_sph_core::{Periodicity, Vec3A};

const N: usize = 9;
const DX: f32 = 0.01;
/// Size of the probing displacement relative to D x (dimensionless).
const EPS: f64 = 1e-4;

fn block() -> (RestState, Vec<Vec3A>) {
    let pos = lattice([N, N, N], DX, Vec3A::splat(-0.5 * N as f32 * DX));
    let rest = rest_of_with(&pos, DX, &Periodicity::none(), GradientCorrection::Linear);
    (rest, pos)
}

/// ΔV of every particle of the block deformed by `f`, probed by δ = ε D x.
fn volume_change(rest: &RestState, x0: &[Vec3A], f: DMat3, d: DMat3) -> (Vec<f64>, Vec<f64>) {
    let pos: Vec<Vec3A> = x0.iter().map(|x| (f * x.as_dvec3()).as_vec3a()).collect();
    let j = f.determinant();
    let volume: Vec<f64> = rest.volume.iter().map(|v| v * j).collect();
    let deformation = vec![Mat3A::from(f.as_mat3()); pos.len()];
    let shifts: Vec<(usize, Vec3A)> = pos
        .iter()
        .enumerate()
        .map(|(i, x)| (i, (d * x.as_dvec3() * EPS).as_vec3a()))
        .collect();
    let mut after = volume.clone();
    let lambda = volume_rate_normalisation(rest);
    add_displacement_volume(rest, &pos, &deformation, lambda, &shifts, &mut after);
    let change = after.iter().zip(&volume).map(|(a, b)| a - b).collect();
    (change, volume)
}

/// ΔV of every particle of the block deformed by `f` and translated by ε dx along (1, 2, 3).
fn translate(rest: &RestState, x0: &[Vec3A], f: DMat3) -> (Vec<f64>, Vec<f64>) {
    let pos: Vec<Vec3A> = x0.iter().map(|x| (f * x.as_dvec3()).as_vec3a()).collect();
    let volume: Vec<f64> = rest.volume.iter().map(|v| v * f.determinant()).collect();
    let deformation = vec![Mat3A::from(f.as_mat3()); pos.len()];
    let shift = Vec3A::new(1.0, 2.0, 3.0) * (EPS as f32 * DX);
    let shifts: Vec<(usize, Vec3A)> = (0..pos.len()).map(|i| (i, shift)).collect();
    let mut after = volume.clone();
    let lambda = volume_rate_normalisation(rest);
    add_displacement_volume(rest, &pos, &deformation, lambda, &shifts, &mut after);
    (
        after.iter().zip(&volume).map(|(a, b)| a - b).collect(),
        volume,
    )
}

fn rotation() -> DMat3 {
    DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 30f64.to_radians())
}

/// The centre particle's ΔV against ε V tr D under compression, stretch, shear and rotation.
#[test]
fn bulk_rate_is_the_current_divergence_at_large_deformation() {
    let (rest, x0) = block();
    let centre = x0
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.length().total_cmp(&b.1.length()))
        .map(|(i, _)| i)
        .unwrap();
    let d = DMat3::from_cols_array(&[1.0, 0.3, -0.2, 0.1, -0.5, 0.4, 0.2, 0.0, 2.0]);
    let cases = [
        ("rest", DMat3::IDENTITY),
        (
            "uniaxial 50 %",
            DMat3::from_diagonal(DVec3::new(1.0, 1.0, 0.5)),
        ),
        (
            "uniaxial 70 %",
            DMat3::from_diagonal(DVec3::new(0.7, 1.0, 1.0)),
        ),
        (
            "stretch 130 %",
            DMat3::from_diagonal(DVec3::new(1.3, 1.0, 1.0)),
        ),
        (
            "squeezed 1.2, 1.2, 0.5",
            DMat3::from_diagonal(DVec3::new(1.2, 1.2, 0.5)),
        ),
        (
            "shear 0.4",
            DMat3::from_cols(DVec3::X, DVec3::new(0.4, 1.0, 0.0), DVec3::Z),
        ),
        (
            "rotated and squeezed",
            rotation() * DMat3::from_diagonal(DVec3::new(1.2, 1.1, 0.6)),
        ),
    ];
    for (name, f) in cases {
        let (change, volume) = volume_change(&rest, &x0, f, d);
        let exact = EPS * volume[centre] * (d.x_axis.x + d.y_axis.y + d.z_axis.z);
        let ratio = change[centre] / exact;
        println!("{name}: centre dV / (eps V tr D) = {ratio:.6}");
        assert!((ratio - 1.0).abs() < 1e-3, "{name}: ratio {ratio}");
        // Pairs give and take the same volume (b_jk = −b_kj): a uniform translation of the
        // deformed block changes no particle's volume.
        let (moved, _) = volume_change(&rest, &x0, f, DMat3::ZERO);
        let (one_way, _) = translate(&rest, &x0, f);
        let worst = one_way.iter().map(|c| c.abs()).fold(0.0, f64::max);
        let scale = change.iter().map(|c| c.abs()).fold(0.0, f64::max);
        assert!(moved.iter().all(|&c| c == 0.0));
        assert!(
            worst < 1e-9 * scale,
            "{name}: a translation changed a volume by {worst:e}"
        );
    }
}

/// A rigid rotation of the deformed block changes no particle's rate (surface particles
/// included): the rest moment is carried by the polar rotation of F.
#[test]
fn rate_is_rotation_invariant_at_every_particle() {
    let (rest, x0) = block();
    let u = DMat3::from_diagonal(DVec3::new(1.15, 0.9, 0.7));
    let d = DMat3::from_cols_array(&[0.5, 0.2, 0.0, -0.1, 1.0, 0.3, 0.0, 0.4, -0.8]);
    let (plain, _) = volume_change(&rest, &x0, u, d);
    // Rotating the configuration by R and the velocity gradient with it: D' = R D Rᵀ.
    let r = rotation();
    let (turned, _) = volume_change(&rest, &x0, r * u, r * d * r.transpose());
    let scale = plain.iter().map(|c| c.abs()).fold(0.0, f64::max);
    let worst = plain
        .iter()
        .zip(&turned)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "rotation: worst |dV - dV_rotated| = {:.2e} of the largest dV",
        worst / scale
    );
    assert!(
        worst < 1e-4 * scale,
        "worst difference {worst:e} of {scale:e}"
    );
}
