use porous_sph_core::porous::cases::*;
use porous_sph_core::porous::implicit::ImplicitSettings;
use std::time::Instant;

#[test]
fn scratch_t7() {
    for (tol, frac) in [(1e-6, 0.1)] {
        let t0 = Instant::now();
        let r = imbibition(&ImbibitionParams { t_end: 0.05, dt_fraction: frac, solver: ImplicitSettings { tolerance: tol, ..Default::default() }, ..Default::default() });
        println!("T7 tol {tol} frac {frac} wall {:?} steps {} it {} cg {} maxres {} smin {} smax {} maxdec {} mass {}", t0.elapsed(), r.steps, r.iterations, r.cg_iterations, r.max_residual, r.s_min, r.s_max, r.max_decrease, r.mass_error);
    }
}
