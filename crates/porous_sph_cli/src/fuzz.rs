//! `porous-sph fuzz`: the long run of the loader fuzz harness ([`porous_sph_io::fuzz`]).
//!
//! The parent process hands out batches of mutant indices to child processes
//! (`porous-sph fuzz --worker FIRST COUNT`), one at a time, until the time is up. A child
//! prints its counts on one line; a child that dies (an allocation abort, a stack overflow)
//! has its batch re-run one mutant per process, so the culprit is named by its index.

use anyhow::{bail, Context, Result};
use porous_sph_io::fuzz::{fuzz, seeds_under, Stats, FUZZ_BUDGET, MAX_REPORTED};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// A mutant slower than this fails (s).
pub const SLOW_MUTANT_S: f64 = 1.0;

/// Options of the fuzz run.
#[derive(Debug, Clone)]
pub struct FuzzOptions {
    /// Minutes to run.
    pub minutes: f64,
    /// Seed of the mutants.
    pub seed: u64,
    /// Folder of seed scenes.
    pub scenes: PathBuf,
    /// Mutants per child process.
    pub batch: u64,
}

/// Checks mutants `first..first + count` here and prints the counts as one `STATS` line and
/// the failures as `FAIL` lines.
///
/// # Errors
/// The seed scenes cannot be read.
pub fn worker(opts: &FuzzOptions, first: u64, count: u64) -> Result<()> {
    let seeds = seeds_under(&opts.scenes)
        .with_context(|| format!("reading the seed scenes under {}", opts.scenes.display()))?;
    if seeds.is_empty() {
        bail!("no .ron scene under {}", opts.scenes.display());
    }
    // Panics are counted, not printed.
    std::panic::set_hook(Box::new(|_| {}));
    let slow = Duration::from_secs_f64(SLOW_MUTANT_S);
    let s = fuzz(&seeds, opts.seed, first, count, None, FUZZ_BUDGET, slow);
    println!(
        "STATS {} {} {} {} {} {} {} {} {}",
        s.mutants,
        s.accepted,
        s.rejected,
        s.unlocated,
        s.panics,
        s.slow,
        s.slowest.as_nanos(),
        s.slowest_index,
        s.elapsed.as_nanos()
    );
    for f in &s.failures {
        println!("FAIL {f}");
    }
    Ok(())
}

/// Runs one child over `first..first + count`: its counts, or `None` when it died.
fn child(opts: &FuzzOptions, first: u64, count: u64) -> Result<Option<Stats>> {
    let exe = std::env::current_exe().context("locating porous-sph")?;
    let out = Command::new(exe)
        .arg("fuzz")
        .arg("--seed")
        .arg(opts.seed.to_string())
        .arg("--scenes")
        .arg(&opts.scenes)
        .arg("--worker")
        .arg(first.to_string())
        .arg(count.to_string())
        .output()
        .context("starting a fuzz worker")?;
    if !out.status.success() {
        return Ok(None);
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut stats = Stats::default();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("STATS ") {
            let v: Vec<u64> = rest.split(' ').filter_map(|x| x.parse().ok()).collect();
            if v.len() == 9 {
                stats.mutants = v[0];
                stats.accepted = v[1];
                stats.rejected = v[2];
                stats.unlocated = v[3];
                stats.panics = v[4];
                stats.slow = v[5];
                stats.slowest = Duration::from_nanos(v[6]);
                stats.slowest_index = v[7];
                stats.elapsed = Duration::from_nanos(v[8]);
            }
        } else if let Some(rest) = line.strip_prefix("FAIL ") {
            if stats.failures.len() < MAX_REPORTED {
                stats.failures.push(rest.to_owned());
            }
        }
    }
    Ok(Some(stats))
}

/// The long run: batches in child processes for `opts.minutes`; the merged counts.
///
/// # Errors
/// A worker cannot be started.
pub fn run(opts: &FuzzOptions) -> Result<Stats> {
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(opts.minutes.max(0.0) * 60.0);
    let mut total = Stats::default();
    let mut next = 0u64;
    let batch = opts.batch.max(1);
    while Instant::now() < end {
        match child(opts, next, batch)? {
            Some(s) => total.merge(&s),
            None => {
                // Find the mutants that kill their process, one process each.
                for i in next..next + batch {
                    match child(opts, i, 1)? {
                        Some(s) => total.merge(&s),
                        None => {
                            total.mutants += 1;
                            total.aborts += 1;
                            if total.failures.len() < MAX_REPORTED {
                                total.failures.push(format!("mutant {i}: the process died"));
                            }
                        }
                    }
                }
            }
        }
        next += batch;
        eprintln!(
            "fuzz: {} mutants, {:.0} s",
            total.mutants,
            start.elapsed().as_secs_f64()
        );
    }
    total.elapsed = start.elapsed();
    Ok(total)
}
