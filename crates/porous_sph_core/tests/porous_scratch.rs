use porous_sph_core::porous::cases::*;

#[test]
fn scratch_dx2() {
    for dx in [2.5e-3, 1.25e-3] {
        let r = darcy_column(&DarcyColumnParams { dx, ..Default::default() });
        println!("darcy {dx} {:?}", r);
        let r = darcy_column(&DarcyColumnParams { dx, ponded_head: 0.05, ..Default::default() });
        println!("darcy hp {dx} {:?}", r);
        let r = darcy_column(&DarcyColumnParams { dx, layers: vec![(0.05, 1e-9), (0.05, 2.5e-10)], ..Default::default() });
        println!("darcy 2 {dx} {:?}", r);
    }
}
