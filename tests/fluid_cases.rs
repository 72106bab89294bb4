//! Fluid acceptance cases (VALIDATION.md T1, T2, T3, T4, T10 and hard cases) at CI rungs.

use crate::common::*;

/// Koshizuka & Oka 1996 dam-break front data (T, Z), digitised in PySPH `db_exp_data.py`.
const KO96: [(f64, f64); 9] = [
    (0.000, 1.000),
    (0.381, 1.111),
    (0.769, 1.252),
    (1.153, 1.505),
    (1.537, 1.892),
    (1.935, 2.241),
    (2.323, 2.615),
    (2.719, 3.003),
    (3.096, 3.624),
];

#[test]
fn dam_break_front_within_8_percent_of_koshizuka_oka_at_l_over_40() {
    let l = 0.146f32;
    let g = 9.81f64;
    let dx = l / 40.0;
    let c = 10.0 * (2.0 * 9.81 * 2.0 * l).sqrt();
    let mut w = dam_break(l, dx, c, 0.4);
    let t_of = |tt: f64| tt / (2.0 * g / l as f64).sqrt();
    let mut errs = Vec::new();
    for &(tt, z_ref) in &KO96[1..] {
        let now = w.resource::<porous_sph::prelude::SphState>().time;
        porous_sph::prelude::advance(&mut w, t_of(tt) - now).expect("stable run");
        let front = fluid_state(&mut w).iter().map(|s| s.0.x).fold(0.0f32, f32::max) as f64;
        let z = (front + 0.5 * dx as f64) / l as f64;
        errs.push((z - z_ref) / z_ref);
        println!("T = {tt:.3}: Z = {z:.3} (data {z_ref:.3})");
    }
    let mean = errs.iter().map(|e| e.abs()).sum::<f64>() / errs.len() as f64;
    println!("mean |rel err| = {mean:.4}");
    assert!(mean < 0.08, "mean relative error of the front {mean:.3} ≥ 8 %");
    assert!(errs.iter().all(|e| *e > -0.05), "front behind the data by more than 5 %: {errs:?}");
}

#[test]
#[ignore = "diagnostic"]
fn dam_break_diagnostic() {
    let l = 0.146f32;
    let dx = l / 20.0;
    let c = 10.0 * (2.0 * 9.81 * 2.0 * l).sqrt();
    let mut w = dam_break(l, dx, c, 0.4);
    for k in 0..10 {
        let t0 = std::time::Instant::now();
        let n = porous_sph::prelude::advance(&mut w, 0.01).unwrap();
        let st = w.resource::<porous_sph::prelude::SphStats>().clone();
        let mut xs: Vec<f32> = fluid_state(&mut w).iter().map(|s| s.0.x).collect();
        xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "t={:.2} substeps {n} wall {:?} dt_min {:e} vmax {:.2} front max {:.4} p99 {:.4} pairs {}",
            (k + 1) as f64 * 0.01,
            t0.elapsed(),
            st.dt_min,
            st.max_speed,
            xs[xs.len() - 1],
            xs[xs.len() * 99 / 100],
            st.pairs
        );
        let fs = fluid_state(&mut w);
        let k = (0..fs.len()).max_by(|&a, &b| fs[a].1.length().partial_cmp(&fs[b].1.length()).unwrap()).unwrap();
        println!("fastest at {:?} v {:?}", fs[k].0, fs[k].1);
    }
}

#[test]
#[ignore = "diagnostic"]
fn dam_break_first_step_diagnostic() {
    let l = 0.146f32;
    let dx = l / 20.0;
    let c = 10.0 * (2.0 * 9.81 * 2.0 * l).sqrt();
    let mut w = dam_break(l, dx, c, 0.4);
    for s in 0..3 {
        porous_sph::prelude::step(&mut w).unwrap();
        let st = w.resource::<porous_sph::prelude::SphState>();
        let p = &st.particles;
        let mut idx: Vec<usize> = (0..p.len()).filter(|&i| p.phase[i] == porous_sph::core::Phase::Fluid).collect();
        idx.sort_by(|&a, &b| p.acc[b].length().partial_cmp(&p.acc[a].length()).unwrap());
        for &i in idx.iter().take(4) {
            println!("step {s} pos {:?} acc {:?} rho {} p {} nb {}", p.pos[i], p.acc[i], p.density[i], p.pressure[i], st.neighbors.of(i).len());
        }
    }
}
