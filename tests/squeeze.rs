//! Hard case 3 (issue 12): a saturated elastic sponge squeezed to 50 % of its height in 0.1 s
//! between the floor and a plate (scene `hard_squeeze_saturated.ron`). The pore water is solved
//! implicitly with the skeleton and leaves through the open faces.

use crate::common::*;
use bevy_ecs::prelude::*;
use porous_sph::prelude::*;

/// Particle spacing of `hard_squeeze_saturated` (m).
const FLOOR_SPACING: f32 = 0.005;

/// Liquid held by the porous particles (absorbed plus waiting at a seepage face) and free (kg).
fn liquid(w: &mut World) -> (f64, f64) {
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
