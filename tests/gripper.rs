//! Fig. 7 of the paper (issue 12): a 90 % wet sponge bar squeezed in its middle by a closing
//! gripper of two kinematic jaws (scene `fig7_gripper_squeeze.ron`, header for the setup).

use crate::common::*;
use crate::squeeze::liquid;
use bevy_ecs::prelude::*;
use porous_sph::prelude::*;
use std::collections::HashMap;

/// Half the jaws' length along the bar (m): they press |x| < 0.015 m.
const JAW_HALF_LENGTH: f32 = 0.015;
/// Particle spacing of the scene (m).
const SPACING: f32 = 0.005;

/// Water held by the sponge particles whose spawn position satisfies `pick` (kg).
fn held_where(w: &mut World, x0: &HashMap<u64, f32>, pick: impl Fn(f32) -> bool) -> f64 {
    let mut q = w.query::<(&Particle, &AbsorbedMass, &Porous)>();
    q.iter(w)
        .filter(|(p, _, _)| x0.get(&p.id()).is_some_and(|&x| pick(x)))
        .map(|(_, m, c)| m.0 + c.seep_pending)
        .sum()
}

/// Squeezed for 0.1 s and held to 0.25 s. Asserted every 0.05 s: liquid (held + free − in +
/// out) conserved to 1e-9 of what was held, every det F > 0, no sponge particle between or
/// behind the jaws' inner layers (|y| below the inner jaw centres where the jaws press) nor
/// below the floor's top layer. At the end: the middle third (spawned at |x| < 1.5 cm) has
/// lost more than 10 % of its water (halved in width at ν = 0.3 its pores fit about 80 % of
/// it), the ends (|x| > 2.5 cm, unsqueezed and 90 % full) have taken up more than 10 % of what the
/// middle lost (re-absorbed elsewhere), and droplets have left the sponge (free liquid at some
/// snapshot). Measured: the middle keeps 1.48e-2 of 1.70e-2 kg (−13 %), the ends take up
/// 1.70e-3 kg (78 % of it), 2.4e-4 kg of droplets at 0.1 s all re-absorbed by 0.2 s, det F ≥
/// 0.589, the bar on the floor (lowest centre 1.2 mm), balance 7.5e-15.
#[test]
#[ignore = "about 4 minutes: cargo test --release --test integration -- --ignored fig7"]
fn fig7_gripper_squeezes_water_out_of_the_middle_into_the_ends() {
    let (_, _, mut w) = load_validation("fig7_gripper_squeeze");
    let x0: HashMap<u64, f32> = {
        let mut q = w.query_filtered::<(&Particle, &Position), With<Porous>>();
        q.iter(&w).map(|(p, x)| (p.id(), x.0.x)).collect()
    };
    let jaws: Vec<Entity> = {
        let mut q = w.query_filtered::<(Entity, &Position), With<Boundary>>();
        q.iter(&w)
            .filter(|(_, x)| x.0.y.abs() > 0.01 && x.0.z > 0.0)
            .map(|(e, _)| e)
            .collect()
    };
    let middle = |x: f32| x.abs() < JAW_HALF_LENGTH;
    let ends = |x: f32| x.abs() > JAW_HALF_LENGTH + 2.0 * SPACING;
    let (held0, free0) = liquid(&mut w);
    let (middle0, ends0) = (
        held_where(&mut w, &x0, middle),
        held_where(&mut w, &x0, ends),
    );
    let (mut t, mut free_most) = (0.0, 0.0f64);
    while t < 0.25 - 1e-9 {
        advance(&mut w, 0.05).expect("the squeeze runs");
        t += 0.05;
        let (held, free) = liquid(&mut w);
        free_most = free_most.max(free);
        let ledger = w.resource::<SphLedger>();
        let balance = held + free - ledger.inflow_mass + ledger.outflow_mass - (held0 + free0);
        let jaw_inner = jaws
            .iter()
            .map(|&e| w.get::<Position>(e).expect("jaw particle").0.y.abs())
            .fold(f32::INFINITY, f32::min);
        let det = {
            let mut q = w.query::<&ElasticRest>();
            q.iter(&w)
                .flat_map(|r| r.deformation().iter().map(|f| f.determinant()))
                .fold(f32::INFINITY, f32::min)
        };
        let (widest, lowest) = {
            let mut q = w.query_filtered::<&Position, With<Porous>>();
            q.iter(&w).fold((0.0f32, f32::INFINITY), |(y, z), x| {
                assert!(x.0.is_finite(), "a NaN position");
                let pressed = x.0.x.abs() < JAW_HALF_LENGTH - SPACING && x.0.z < 0.03;
                (if pressed { y.max(x.0.y.abs()) } else { y }, z.min(x.0.z))
            })
        };
        let (mid, end) = (
            held_where(&mut w, &x0, middle),
            held_where(&mut w, &x0, ends),
        );
        println!(
            "fig7 t {t:.2}: jaws' inner centres at |y| {jaw_inner:.4} m, pressed sponge to |y| \
             {widest:.4} m, lowest z {lowest:.4} m, min det F {det:.3}, middle {mid:.4e} of \
             {middle0:.4e} kg, ends {end:.4e} of {ends0:.4e} kg, free {free:.3e} kg, balance \
             {:.1e}",
            balance / held0
        );
        assert!(
            balance.abs() < 1e-9 * held0,
            "liquid balance {balance:.3e} kg"
        );
        assert!(
            det > 0.0,
            "an inverted particle at t = {t:.2} s (det F {det})"
        );
        assert!(
            widest < jaw_inner,
            "a particle passed a jaw: |y| {widest} >= {jaw_inner}"
        );
        assert!(
            lowest > -0.5 * SPACING,
            "a particle passed the floor: z {lowest}"
        );
    }
    let (mid, end) = (
        held_where(&mut w, &x0, middle),
        held_where(&mut w, &x0, ends),
    );
    assert!(
        mid < 0.9 * middle0,
        "the middle kept its water: {mid:.4e} of {middle0:.4e} kg"
    );
    assert!(
        end - ends0 > 0.1 * (middle0 - mid),
        "the ends took up {:.3e} kg of the {:.3e} kg the middle lost",
        end - ends0,
        middle0 - mid
    );
    assert!(free_most > 0.0, "no droplet left the sponge");
}
