//! The loader never panics, aborts or hangs: deterministic mutants of every scene under
//! `assets/scenes/` go through `porous_sph_io::check::check_source` (parse, validate,
//! estimate, build, neighbour grid) under `FUZZ_BUDGET`; none may panic, take over 3 s, or be
//! rejected without a location in its text. Bounded: at least 2000 mutants, at most
//! 10 000 or 40 s. The long run is `porous-sph fuzz --minutes 10` (docs/loader.md).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use porous_sph_io::fuzz::{fuzz, seeds_under, FUZZ_BUDGET};

/// A mutant slower than this fails. The slowest legitimate mutant (3571: the elastic T8 pour
/// with its sponge stretched to 3.05 m, about 61 000 particles whose rest neighbourhoods the
/// loader builds to refuse a thin body) takes 1.05–1.11 s on the CI machine (measured), so
/// a 1 s bound failed about every other run; 3 s still catches a hang.
const SLOW: Duration = Duration::from_secs(3);
/// Mutants checked at least.
const MIN_MUTANTS: u64 = 2000;
/// Mutants checked at most.
const MAX_MUTANTS: u64 = 10_000;
/// Time after which the run stops once `MIN_MUTANTS` are done.
const TIME_LIMIT: Duration = Duration::from_secs(40);

#[test]
fn mutants_of_the_shipped_scenes_never_panic_hang_or_go_unlocated() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes");
    let seeds = seeds_under(&root).unwrap_or_else(|e| panic!("reading the scenes: {e}"));
    assert!(seeds.len() >= 40, "{} seed scenes", seeds.len());
    std::panic::set_hook(Box::new(|_| {}));
    let start = Instant::now();
    let mut stats = fuzz(&seeds, 1, 0, MIN_MUTANTS, None, FUZZ_BUDGET, SLOW);
    let rest = fuzz(
        &seeds,
        1,
        MIN_MUTANTS,
        MAX_MUTANTS - MIN_MUTANTS,
        Some(start + TIME_LIMIT),
        FUZZ_BUDGET,
        SLOW,
    );
    stats.merge(&rest);
    let _ = std::panic::take_hook();
    println!("{stats}");
    assert!(stats.mutants >= MIN_MUTANTS);
    assert!(stats.accepted > 0 && stats.rejected > 0, "{stats}");
    assert!(stats.clean(), "{stats}");
}
