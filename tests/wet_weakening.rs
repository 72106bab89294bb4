//! Fig. 8 of the paper (issue 12): a porous elastic ball held dry in a funnel sags through the
//! throat once water poured on it has made it heavier (scene `fig8_funnel_weakening.ron`; the
//! mechanism and the predicted margin are in the scene's header and docs/validation.md).

use crate::common::*;
use bevy_ecs::prelude::*;
use porous_sph::prelude::*;

/// Height of the funnel's throat (m): its top at z = 0.1 m minus its height 0.06 m.
const THROAT_Z: f64 = 0.04;
/// The ball's radius (m).
const BALL_RADIUS: f64 = 0.04;
/// The ball's rest porosity φ0 (dimensionless).
const POROSITY: f64 = 0.7;
/// Time the pour starts (s).
const POUR_START: f64 = 2.0;

/// The ball's centre of mass height (m, dry plus absorbed mass), its dry and absorbed mass
/// (kg), and its total pore space Σ (V − V0 (1 − φ0)) (m³) with φ0 = 0.7.
fn ball(w: &mut World) -> (f64, f64, f64, f64) {
    let mut q = w.query_filtered::<(&Position, &Mass, &AbsorbedMass), With<Porous>>();
    let (mut dry, mut held, mut mz) = (0.0, 0.0, 0.0);
    for (x, m, a) in q.iter(w) {
        dry += m.0;
        held += a.0;
        mz += (m.0 + a.0) * f64::from(x.0.z);
    }
    let mut q = w.query::<&ElasticRest>();
    let pores = q
        .iter(w)
        .filter_map(|er| {
            let rest = er.rest()?;
            Some(
                er.volumes()
                    .iter()
                    .zip(&rest.volume)
                    .map(|(v, &v0)| v - v0 * (1.0 - POROSITY))
                    .sum::<f64>(),
            )
        })
        .sum();
    (mz / (dry + held), dry, held, pores)
}

/// The ball's bulk volume as its deformation gives it, Σ V0 det F (m³).
fn deformation_volume(w: &mut World) -> f64 {
    let mut q = w.query::<&ElasticRest>();
    q.iter(w)
        .filter_map(|er| {
            let rest = er.rest()?;
            Some(
                er.deformation()
                    .iter()
                    .zip(&rest.volume)
                    .map(|(f, &v0)| v0 * f64::from(f.determinant()))
                    .sum::<f64>(),
            )
        })
        .sum()
}

/// Dry, the ball stays in the funnel for 2 s (its centre of mass above the throat, and it no
/// longer moves: the centre within 2 mm of where it was at 1 s) and its pore space changes
/// from 1 s to 2 s as its deformation does (the change of Σ V against that of Σ V0 det F,
/// within 0.5 % of the pore space; the wall guard's corrections used to be integrated as
/// volume, +6 % in 2 s; the ball still creeps into the throat, −0.5 % of pore space); with water poured on it from t = 2 s it sags through the
/// throat: by t = 3.5 s its centre of mass is below the throat by more than its radius, having
/// absorbed more than its dry mass (the weight rise the scene's header predicts it needs is a
/// factor 1.8).
#[test]
fn dry_ball_holds_in_the_funnel_and_passes_once_wet() {
    let (_, _, mut w) = load_validation("fig8_funnel_weakening");
    advance(&mut w, 1.0).expect("the dry hold runs");
    let (z1, dry, held1, pores1) = ball(&mut w);
    let j1 = deformation_volume(&mut w);
    advance(&mut w, POUR_START - 1.0).expect("the dry hold runs");
    let (z2, _, held2, pores2) = ball(&mut w);
    let j2 = deformation_volume(&mut w);
    // The pour, in 0.05 s steps: when the centre of mass first falls below the throat, and
    // what the ball held then.
    let mut passed: Option<(f64, f64)> = None;
    for k in 1..=30 {
        advance(&mut w, 0.05).expect("the pour runs");
        let (z, _, held, _) = ball(&mut w);
        if passed.is_none() && z < THROAT_Z {
            passed = Some((POUR_START + 0.05 * f64::from(k), held));
        }
    }
    let (z3, _, held3, _) = ball(&mut w);
    let (t_pass, held_pass) = passed.unwrap_or((f64::NAN, f64::NAN));
    println!(
        "fig8: dry mass {dry:.4} kg; centre of mass {z1:.4} m at 1 s, {z2:.4} m at 2 s \
         (throat {THROAT_Z} m), {z3:.4} m at 3.5 s; absorbed {held1:.2e}, {held2:.2e}, \
         {held3:.4} kg; below the throat at t = {t_pass:.2} s holding {held_pass:.4} kg \
         ({:.2} of the dry mass); pore space {pores1:.5e} -> {pores2:.5e} m^3, Σ V0 det F \
         {j1:.5e} -> {j2:.5e} m^3",
        held_pass / dry
    );
    assert!(
        held1 == 0.0 && held2 == 0.0,
        "the ball is dry before the pour"
    );
    assert!(
        z2 > THROAT_Z && (z2 - z1).abs() < 0.002,
        "the dry ball is not held: centre {z1:.4} m at 1 s, {z2:.4} m at 2 s"
    );
    assert!(
        ((pores2 - pores1) - (j2 - j1)).abs() < 5e-3 * pores1,
        "the dry ball's pore space drifts at rest: {pores1:.5e} -> {pores2:.5e} m^3 where \
         its deformation's volume goes {j1:.5e} -> {j2:.5e} m^3"
    );
    assert!(
        z3 < THROAT_Z - BALL_RADIUS,
        "the wet ball did not pass the throat: centre {z3:.4} m"
    );
    assert!(
        held3 > dry,
        "the ball passed with less water than its dry mass: {held3:.4} kg"
    );
}

/// The absorbed weight alone (Eq 11): at E = 3000 Pa the ball is held in the funnel dry and
/// passes the throat soaked beforehand (saturation 1, no pour, 2.75 times the dry weight),
/// each run for 1.5 s. Under the pour the water pooled above the ball pushes too (an
/// impermeable ball under the same pour passes about 0.3 s after the absorbing one,
/// measured); this case has no free water at all. Measured (session 17, current-
/// configuration volume rate, hourglass α = 1): dry, held at 2500 Pa (centre 6.43 cm after
/// 2 s); soaked, through at 2500 Pa (−6.0 cm at 0.5 s) and 3000 Pa (−8.0 cm at 0.75 s) and
/// held at 4000 Pa (5.17 cm from 1.5 s to 2.75 s while it drains, 0.1960 → 0.1827 kg), so
/// the soaked threshold lies between 3000 and 4000 Pa. With α = 0.05 and the rest-frame rate
/// the soaked ball passed at 4000 Pa within 1.5 s: the zero-energy modes and the rate's
/// over-counted compression softened it.
#[test]
fn soaked_ball_passes_the_throat_by_its_weight() {
    let (z0, z_dry, _, _) = ball_in_funnel(SOAKED_CASE_MODULUS, None, false);
    let (_, z, dry, held) = ball_in_funnel(SOAKED_CASE_MODULUS, None, true);
    assert!(
        z_dry > THROAT_Z,
        "the dry ball is not held: centre {z0:.4} -> {z_dry:.4} m"
    );
    assert!(held > 1.5 * dry, "the ball is soaked: {held:.4} kg");
    assert!(
        z < THROAT_Z - BALL_RADIUS,
        "the soaked ball did not pass the throat: centre {z0:.4} -> {z:.4} m"
    );
}

/// Young's modulus (Pa) of [`soaked_ball_passes_the_throat_by_its_weight`]: between the
/// measured dry and soaked thresholds (its doc).
const SOAKED_CASE_MODULUS: f64 = 3000.0;

/// The wet modulus ([LAD08] §7's weakening by a saturation-dependent Young's modulus): a
/// soaked ball of E = 9000 Pa, which its wet weight alone does not push through the throat
/// (the soaked threshold is between 3000 and 4000 Pa, above), is held for 1.5 s; with
/// `wet_youngs_modulus: 3000` (E(S = 1) = 3000 Pa, below that threshold) it passes.
#[test]
fn wet_modulus_weakens_a_soaked_ball_through_the_throat() {
    let (z0, z_stiff, _, _) = ball_in_funnel(9000.0, None, true);
    let (_, z_weak, _, _) = ball_in_funnel(9000.0, Some(3000.0), true);
    assert!(
        z_stiff > THROAT_Z && (z_stiff - z0).abs() < 0.02,
        "the stiff soaked ball is not held: centre {z0:.4} -> {z_stiff:.4} m"
    );
    assert!(
        z_weak < THROAT_Z - BALL_RADIUS,
        "the weakened soaked ball did not pass the throat: centre {z_weak:.4} m"
    );
}

/// The fig. 8 ball without the pour, soaked (saturation 1) or dry, of Young's modulus `e`
/// (Pa) and wet modulus `wet`, after 1.5 s: (centre of mass at the start and at the end (m),
/// dry mass and held liquid (kg) at the start).
fn ball_in_funnel(e: f64, wet: Option<f64>, soaked: bool) -> (f64, f64, f64, f64) {
    let elastic = match wet {
        Some(w) => format!("youngs_modulus: {e}, wet_youngs_modulus: {w},"),
        None => format!("youngs_modulus: {e},"),
    };
    let saturation = if soaked {
        r#"material: "foam", saturation: 1)"#
    } else {
        r#"material: "foam")"#
    };
    let (_, _, mut w) = load_validation_edited(
        "fig8_funnel_weakening",
        &[
            (r#"material: "foam")"#, saturation),
            ("start: 2.0, stop: 3.0", "start: 3.4, stop: 3.5"),
            ("youngs_modulus: 4000,", &elastic),
        ],
    );
    let (z0, dry, held0, _) = ball(&mut w);
    advance(&mut w, 1.5).expect("the ball runs");
    let (z, _, held, _) = ball(&mut w);
    println!(
        "fig8 soaked {soaked}, E = {e} Pa, wet {wet:?}: dry mass {dry:.4} kg holding {held0:.4} kg; \
         centre of mass {z0:.4} m -> {z:.4} m after 1.5 s, holding {held:.4} kg"
    );
    (z0, z, dry, held0)
}
