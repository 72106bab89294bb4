//! Hard case 3 (issue 12): a saturated elastic sponge squeezed to 50 % of its height in 0.1 s
//! between the floor and a plate (scene `hard_squeeze_saturated.ron`). The pore water is solved
//! implicitly with the skeleton and leaves through the open faces.

use crate::common::*;
use bevy_ecs::prelude::*;
use porous_sph::prelude::*;

/// Particle spacing of `hard_squeeze_saturated` (m).
const FLOOR_SPACING: f32 = 0.005;

/// Liquid held by the porous particles (absorbed plus waiting at a seepage face) and free (kg).
pub(crate) fn liquid(w: &mut World) -> (f64, f64) {
    let mut q = w.query::<(&AbsorbedMass, &Porous)>();
    let held = q.iter(w).map(|(m, c)| m.0 + c.seep_pending).sum();
    let mut q = w.query_filtered::<&Mass, With<Fluid>>();
    let free = q.iter(w).map(|m| m.0).sum();
    (held, free)
}

/// Squeezed to 50 % in 0.1 s and held 0.02 s: no NaN and no inverted particle (the run does
/// not stop, every det F > 0), no sponge particle through the floor or the plate (every centre
/// between the floor's top layer and the plate's bottom layer), liquid (held + free − in + out)
/// conserved to 1e-9, and water expelled (the held liquid falls by more than 5 %).
#[test]
fn saturated_sponge_squeezed_to_half_in_a_tenth_of_a_second() {
    let (_, _, w) = load_validation("hard_squeeze_saturated");
    squeeze(w, 0.12);
}

/// The same sponge squeezed 1.5 times as fast (0.3 m/s, to half height in 1/15 s, held
/// 0.02 s), which inverted a particle at t = 0.08 s before the pore-water solve became a
/// complementarity problem (measured): the same checks.
#[test]
fn saturated_sponge_squeezed_faster_holds_together() {
    let (_, _, w) = load_validation_edited(
        "hard_squeeze_saturated",
        &[(
            "velocity: (0, 0, -0.2), start: 0, stop: 0.1",
            "velocity: (0, 0, -0.3), start: 0, stop: 0.0666667",
        )],
    );
    squeeze(w, 0.0866667);
}

/// Runs a squeeze of `hard_squeeze_saturated`'s sponge for `duration` (s) and checks it.
fn squeeze(mut w: World, duration: f64) {
    let (held0, free0) = liquid(&mut w);
    let plate_ids: Vec<Entity> = {
        let mut q = w.query_filtered::<(Entity, &Position), With<Boundary>>();
        q.iter(&w)
            .filter(|(_, x)| x.0.z > 0.02)
            .map(|(e, _)| e)
            .collect()
    };
    advance(&mut w, duration).expect("the squeeze runs to the end");
    let plate_bottom = plate_ids
        .iter()
        .map(|&e| w.get::<Position>(e).expect("plate particle").0.z)
        .fold(f32::INFINITY, f32::min);
    let (lo, hi) = {
        let mut q = w.query_filtered::<&Position, With<Porous>>();
        q.iter(&w)
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| {
                assert!(x.0.is_finite(), "a NaN position");
                (lo.min(x.0.z), hi.max(x.0.z))
            })
    };
    let det_min = {
        let mut q = w.query::<&ElasticRest>();
        q.iter(&w)
            .flat_map(|r| r.deformation().iter().map(|f| f.determinant()))
            .fold(f32::INFINITY, f32::min)
    };
    let (held, free) = liquid(&mut w);
    let ledger = w.resource::<SphLedger>();
    let balance = (held + free - ledger.inflow_mass + ledger.outflow_mass) - (held0 + free0);
    println!(
        "squeeze: plate bottom {plate_bottom:.4} m, sponge z in [{lo:.4}, {hi:.4}] m, \
         min det F {det_min:.3}, held {held:.5e} of {held0:.5e} kg, free {free:.4e} kg, \
         balance {:.2e}",
        balance / held0
    );
    assert!(
        (plate_bottom - 0.02 - 0.0025).abs() < 1e-4,
        "the plate stands at half height"
    );
    // The floor's top layer of centres lies dx/2 below its surface z = 0 (the walls' contract:
    // no centre more than dx/2 inside a wall), the plate's bottom layer at `plate_bottom`.
    let floor_top_layer = -0.5 * FLOOR_SPACING;
    assert!(
        lo > floor_top_layer && hi < plate_bottom,
        "a particle passed a plate: z in [{lo}, {hi}]"
    );
    assert!(det_min > 0.0, "an inverted particle (det F {det_min})");
    assert!(
        balance.abs() < 1e-9 * held0,
        "liquid balance {balance:.3e} kg"
    );
    assert!(
        held < 0.95 * held0,
        "no water expelled: {held:.4e} of {held0:.4e}"
    );
}

/// Dry (non-free) and held liquid of the poured sponge, its pore space (kg of water it fits,
/// ρ_f Σ (V − V0 (1 − φ0)) with φ0 = 0.7), and the largest overfill S − 1 beyond what its own
/// pore-water pressure allows (S − 1 − max(1e-6, P^w/K_w), per particle) and the lowest det F.
fn poured_sponge(w: &mut World) -> (f64, f64, f64, f32) {
    use std::collections::HashMap;
    let k_w = porous_sph::core::porous::material::WATER_BULK_MODULUS;
    // S = m / (ρ_f V_p) in f64 from the skeleton's own pore volume (the quantity the
    // pore-water solve holds; the f32 `Saturation` component rounds by 6e-8 at S = 1).
    let mut q = w.query::<(&Particle, &AbsorbedMass)>();
    let absorbed: HashMap<u64, f64> = q.iter(w).map(|(p, m)| (p.id(), m.0)).collect();
    let (mut pores, mut excess, mut det) = (0.0, f64::NEG_INFINITY, f32::INFINITY);
    let mut q = w.query::<&ElasticRest>();
    for er in q.iter(w) {
        let Some(rest) = er.rest() else { continue };
        for (r, (&id, v)) in er.ids().iter().zip(er.volumes()).enumerate() {
            let pore_volume = v - rest.volume[r] * 0.3;
            pores += 1000.0 * pore_volume;
            let allowed = (er.pore_water()[r] / k_w).max(1e-6);
            if let Some(m) = absorbed.get(&id) {
                excess = excess.max(m / (1000.0 * pore_volume) - 1.0 - allowed);
            }
        }
        det = er
            .deformation()
            .iter()
            .map(|f| f.determinant())
            .fold(det, f32::min);
    }
    let (held, _) = liquid(w);
    (held, pores, excess, det)
}

/// T8 squeeze of the poured sponge (`t8_squeeze_poured_sponge.ron`): poured on for 0.3 s in a
/// tank, squeezed to half its height from 0.45 s to 0.65 s, held to 0.75 s, released by
/// 0.95 s, run to 1.3 s. Asserted at every 0.05 s: liquid (held + free − in + out) conserved
/// to 1e-9 of the inflow, every det F > 0, every S ≤ 1 + max(1e-6, P^w/K_w) to the pore-water
/// solve's tolerance (each row's balance is met to `PoreWaterSettings::tolerance` of its pore
/// water, so the overfill beyond the bound is that residual: 6.1e-8 and 4.7e-8 at 1e-7,
/// 5.8e-9 at 1e-8, measured); the water expelled by the squeeze (the most held in
/// [0.45, 0.75] s minus what is held at 0.75 s) equals ρ max(0, held − pore space at 0.75 s)
/// within 10 %; after the release the sponge re-absorbs at least a quarter of what it
/// expelled. Measured (session 18: Coulomb friction with static stick at walls and plates,
/// tolerance 1e-8; 15 minutes on one thread beside other runs): balance 1.3e-14,
/// det F ≥ 0.506, worst overfill beyond the bound 5.8e-9, expelled 0.0111 kg against
/// 0.0113 kg (1.8 %), re-absorbed 0.0088 kg by 1.3 s. Before (session 17, the viscous-bound
/// friction): the pore space grew 12 % under the held plate (the sponge crept sideways),
/// expelled 0.0069 kg against 0.0014 kg: failed. History of the contact in
/// docs/validation.md (T8).
#[test]
#[ignore = "about 15-21 minutes on one thread: run by name"]
fn t8_poured_sponge_squeezed_and_released() {
    let (_, _, mut w) = load_validation("t8_squeeze_poured_sponge");
    let mut t = 0.0f64;
    let (mut held_max, mut at_hold, mut worst_excess) = (0.0f64, None, f64::NEG_INFINITY);
    while t < 1.3 - 1e-9 {
        advance(&mut w, 0.05).expect("the squeeze runs");
        t += 0.05;
        let (held, pores, excess, det) = poured_sponge(&mut w);
        let (h, free) = liquid(&mut w);
        let ledger = w.resource::<SphLedger>();
        let balance = h + free - ledger.inflow_mass + ledger.outflow_mass;
        let inflow = ledger.inflow_mass;
        println!(
            "t8 squeeze t {t:.2}: held {held:.4} kg, pores {pores:.4} kg, overfill beyond \
             P^w/K_w {excess:.2e}, min det F {det:.3}, balance {:.1e}",
            balance / inflow.max(1e-12)
        );
        assert!(
            balance.abs() < 1e-9 * inflow.max(1e-12),
            "liquid balance {balance:.3e} kg"
        );
        assert!(det > 0.0, "an inverted particle at t = {t:.2} s");
        worst_excess = worst_excess.max(excess);
        if (0.45..0.75 + 1e-9).contains(&t) {
            held_max = held_max.max(held);
        }
        if (t - 0.75).abs() < 1e-6 {
            at_hold = Some((held, pores));
        }
    }
    let (held_hold, pores_hold) = at_hold.expect("the hold was reached");
    let (held_end, _) = liquid(&mut w);
    let expelled = held_max - held_hold;
    let expected = (held_max - pores_hold).max(0.0);
    println!(
        "t8 squeeze: expelled {expelled:.4} kg against {expected:.4} kg; re-absorbed \
         {:.4} kg by 1.3 s; worst overfill beyond P^w/K_w {worst_excess:.2e}",
        held_end - held_hold
    );
    assert!(
        (expelled - expected).abs() <= 0.1 * expected,
        "expelled {expelled:.4} kg against {expected:.4} kg"
    );
    assert!(
        held_end - held_hold > 0.25 * expelled,
        "no re-absorption: {held_hold:.4} -> {held_end:.4} kg"
    );
    let tolerance = porous_sph::core::porous::consolidation::PoreWaterSettings::default().tolerance;
    assert!(
        worst_excess <= tolerance,
        "S overfilled by {worst_excess:.2e} beyond what P^w/K_w allows (solve tolerance {tolerance:.0e})"
    );
}
