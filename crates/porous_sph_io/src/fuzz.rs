//! A deterministic mutation fuzzer of the scene loader, on stable Rust.
//!
//! `cargo fuzz` needs a nightly toolchain; this harness needs nothing: a small PRNG
//! ([`Rng`], SplitMix64) drives byte, token and number mutations ([`mutate`]) of seed scenes
//! (the shipped scenes), and each mutant goes through [`check_source`] — parse, validate,
//! estimate, build — under a small [`Budget`] inside [`std::panic::catch_unwind`]
//! ([`run_case`]). Mutant `i` of seed `s` is a pure function of `(s, i)` ([`mutant`]), so any
//! failure is reproduced by its index. A mutant fails when the check panics, takes longer
//! than the slow limit, or rejects the scene without a location inside the text. Allocation
//! aborts cannot be caught in-process: the long run (`porous-sph fuzz`) runs batches in child
//! processes and reports a batch that dies.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::check::{check_source, Budget};
use crate::scene::SceneError;

/// The budget mutants are checked with: 64 MiB of particles (about 84 000), 4·10⁶ lattice
/// points walked, 4·10⁷ mesh inside tests — small enough that no accepted mutant takes long
/// to build, large enough that every shipped scene is built.
pub const FUZZ_BUDGET: Budget = Budget {
    bytes: 64 << 20,
    lattice_points: 4e6,
    mesh_work: 4e7,
};

/// SplitMix64: a tiny, fast, deterministic PRNG (not for cryptography).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Numbers a mutation writes in place of a number: edge cases of every range and of the
/// lattice arithmetic (huge extents, wrapping lattice sizes, underflow).
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "1e30",
    "-1e30",
    "NaN",
    "inf",
    "-inf",
    "1e-300",
    "1e9",
    "1e3",
    "4.29e7",
    "1e19",
    "1e39",
    "1e-4",
    "2.5e-3",
    "-0",
    "1e308",
    "18446744073709551616",
    "4294967296",
    "255",
    "65536",
    "0.5",
    "1e-9",
    "7",
];

/// Text a mutation inserts.
const SNIPPETS: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "Some(",
    "None",
    "true",
    "false",
    "\"x\"",
    "// c\n",
    "/*",
    "\r",
    "\u{feff}",
    "periodic: (true, true, true),",
    "domain: (min: (0, 0, 0), max: (0.1, 1e30, 0.1), periodic: (false, true, false)),",
    "domain: (min: (0, 0, 0), max: (1, 1, 1), periodic: (true, true, true)),",
    "emitters: [(position: (0, 0, 1e19), direction: (0, 0, -1), speed: 1, radius: 0.01)],",
    "boundaries: [(shape: Container(min: (0, 0, 0), max: (0.1, 0.1, 0.1)))],",
    "fluid_blocks: [(shape: Box(min: (0, 0, 0), max: (0.05, 0.05, 0.05)))],",
    "spacing: 1e-5,",
    "velocity: (1e30, 0, 0),",
];

/// Byte ranges of the number tokens of `text` (a digit, or a sign or dot before one, and the
/// characters of a float after it).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'.') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit()
                    || b[i] == b'.'
                    || b[i] == b'e'
                    || b[i] == b'E'
                    || ((b[i] == b'-' || b[i] == b'+') && matches!(b[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// A char boundary at or before byte `i`.
fn boundary(text: &str, mut i: usize) -> usize {
    i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Line ranges (start, end including the line feed) of `text`.
fn lines(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, c) in text.char_indices() {
        if c == '\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

/// Applies one random mutation to `text`.
fn mutate_once(text: &str, rng: &mut Rng) -> String {
    let nums = numbers(text);
    let lns = lines(text);
    let mut s = text.to_owned();
    match rng.below(12) {
        // Replace a number by an edge case (the most productive mutation: twice as likely).
        0 | 1 if !nums.is_empty() => {
            let (a, b) = *rng.pick(&nums);
            let number = NUMBERS[rng.below(NUMBERS.len())];
            s.replace_range(a..b, number);
        }
        // Flip one digit of a number.
        2 if !nums.is_empty() => {
            let (a, b) = *rng.pick(&nums);
            let digits: Vec<usize> = (a..b)
                .filter(|&k| s.as_bytes()[k].is_ascii_digit())
                .collect();
            if !digits.is_empty() {
                let k = *rng.pick(&digits);
                let d = (b'0' + rng.below(10) as u8) as char;
                s.replace_range(k..k + 1, &d.to_string());
            }
        }
        // Scale a number by a power of ten.
        3 if !nums.is_empty() => {
            let (a, b) = *rng.pick(&nums);
            let e = [3, 6, 9, 15, 20, -6, -20][rng.below(7)];
            s.insert_str(b, &format!("e{e}"));
            let _ = a;
        }
        // Delete a line.
        4 if !lns.is_empty() => {
            let (a, b) = *rng.pick(&lns);
            s.replace_range(a..b, "");
        }
        // Duplicate a line (repeated fields, list entries).
        5 if !lns.is_empty() => {
            let (a, b) = *rng.pick(&lns);
            let line = s[a..b].to_owned();
            s.insert_str(b, &line);
        }
        // Swap two lines.
        6 if lns.len() > 1 => {
            let (a1, b1) = *rng.pick(&lns);
            let (a2, b2) = *rng.pick(&lns);
            if b1 <= a2 {
                let (l1, l2) = (s[a1..b1].to_owned(), s[a2..b2].to_owned());
                s.replace_range(a2..b2, &l1);
                s.replace_range(a1..b1, &l2);
            }
        }
        // Insert a bracket, a token or a field.
        7 | 8 => {
            let at = boundary(&s, rng.below(s.len() + 1));
            let snippet = *rng.pick(SNIPPETS);
            let times = if rng.below(8) == 0 {
                1 + rng.below(5000)
            } else {
                1
            };
            s.insert_str(at, &snippet.repeat(times));
        }
        // Delete a short range.
        9 if !s.is_empty() => {
            let a = boundary(&s, rng.below(s.len()));
            let b = boundary(&s, a + 1 + rng.below(16));
            s.replace_range(a..b.max(a), "");
        }
        // Truncate.
        10 => {
            let at = boundary(&s, rng.below(s.len() + 1));
            s.truncate(at);
        }
        // Flip a boolean.
        _ => {
            if let Some(k) = s.find(if rng.below(2) == 0 { "true" } else { "false" }) {
                let with = if s[k..].starts_with("true") {
                    ("true".len(), "false")
                } else {
                    ("false".len(), "true")
                };
                s.replace_range(k..k + with.0, with.1);
            }
        }
    }
    s
}

/// One to four random mutations of `text`.
pub fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut s = text.to_owned();
    for _ in 0..1 + rng.below(4) {
        s = mutate_once(&s, rng);
    }
    s
}

/// Mutant `i` of the run seeded by `seed`: which seed scene it mutates, and its text.
pub fn mutant(seeds: &[Seed], seed: u64, i: u64) -> (usize, String) {
    let mut rng = Rng::new(seed ^ i.wrapping_mul(0xD6E8_FEB8_6659_FD93));
    let k = rng.below(seeds.len());
    (k, mutate(&seeds[k].text, &mut rng))
}

/// A seed scene: its file (for errors and mesh paths) and its text.
#[derive(Debug, Clone)]
pub struct Seed {
    /// The scene file.
    pub file: PathBuf,
    /// Its text.
    pub text: String,
}

/// Reads every `.ron` file under `dir` (recursively, sorted) as a seed.
///
/// # Errors
/// A directory or file that cannot be read.
pub fn seeds_under(dir: &Path) -> std::io::Result<Vec<Seed>> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "ron") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
        .into_iter()
        .map(|file| {
            let text = std::fs::read_to_string(&file)?;
            Ok(Seed { file, text })
        })
        .collect()
}

/// What the check did with one mutant.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// Valid and built.
    Accepted,
    /// Refused with a located error.
    Rejected(SceneError),
    /// The check panicked (the panic message).
    Panicked(String),
}

/// Checks one scene text inside `catch_unwind` and times it.
pub fn run_case(source: &str, file: &Path, budget: Budget) -> (Outcome, Duration) {
    let dir = file.parent().unwrap_or_else(|| Path::new(""));
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| {
        check_source(source, file, dir, budget).map(|checked| neighbour_grid(&checked))
    }));
    let outcome = match result {
        Ok(Ok(_)) => Outcome::Accepted,
        Ok(Err(e)) => Outcome::Rejected(e),
        Err(payload) => Outcome::Panicked(
            payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".to_owned()),
        ),
    };
    (outcome, start.elapsed())
}

/// Builds the neighbour grid over an accepted scene's particles, as the first substep does
/// (periodic lengths and extents reach the grid's cell arithmetic there).
fn neighbour_grid(checked: &crate::check::Checked) {
    let b = &checked.build;
    let periodic = &b.config.periodic;
    let pts: Vec<glam::Vec3A> = b
        .fluid
        .iter()
        .flat_map(|f| f.0.iter())
        .chain(b.boundaries.iter().flat_map(|w| w.1.iter()))
        .chain(b.porous.iter().flat_map(|p| p.points.iter()))
        .map(|&p| periodic.wrap(p))
        .collect();
    let support = 2.0 * b.config.nominal_h();
    let _ = porous_sph_core::neighbors::CellGrid::build(&pts, support, periodic);
}

/// Whether a rejection is located: the file is the scene's, the field is named, and the
/// position is a character of the text (or just past its end).
pub fn is_located(e: &SceneError, source: &str, file: &Path) -> bool {
    let text = source.strip_prefix('\u{feff}').unwrap_or(source);
    let text = text.replace("\r\n", "\n").replace('\r', "\n");
    let lines: Vec<&str> = text.split('\n').collect();
    let in_text = e.line >= 1
        && e.column >= 1
        && lines
            .get(e.line - 1)
            .is_some_and(|l| e.column <= l.chars().count() + 1);
    e.file == file && !e.field.is_empty() && !e.message.is_empty() && in_text
}

/// Counts of a fuzz run.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Mutants checked.
    pub mutants: u64,
    /// Accepted (valid and built).
    pub accepted: u64,
    /// Rejected with a located error.
    pub rejected: u64,
    /// Rejected without a location in the text.
    pub unlocated: u64,
    /// Panics.
    pub panics: u64,
    /// Mutants whose check killed its process (only counted by runs in child processes).
    pub aborts: u64,
    /// Mutants slower than the limit.
    pub slow: u64,
    /// The slowest mutant's time.
    pub slowest: Duration,
    /// Index of the slowest mutant.
    pub slowest_index: u64,
    /// Total time.
    pub elapsed: Duration,
    /// The first failures (index, seed file, what), at most [`MAX_REPORTED`].
    pub failures: Vec<String>,
}

/// Failures kept in [`Stats::failures`].
pub const MAX_REPORTED: usize = 20;

impl Stats {
    /// No panic, no slow mutant, no unlocated rejection.
    pub fn clean(&self) -> bool {
        self.panics == 0 && self.aborts == 0 && self.slow == 0 && self.unlocated == 0
    }

    /// Adds another run's counts.
    pub fn merge(&mut self, other: &Stats) {
        self.mutants += other.mutants;
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.unlocated += other.unlocated;
        self.panics += other.panics;
        self.aborts += other.aborts;
        self.slow += other.slow;
        if other.slowest > self.slowest {
            self.slowest = other.slowest;
            self.slowest_index = other.slowest_index;
        }
        self.elapsed += other.elapsed;
        for f in &other.failures {
            if self.failures.len() < MAX_REPORTED {
                self.failures.push(f.clone());
            }
        }
    }
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} mutants in {:.1} s: {} accepted, {} rejected (located), {} unlocated, {} panics, \
             {} aborts, {} slow; slowest {:.3} s (mutant {})",
            self.mutants,
            self.elapsed.as_secs_f64(),
            self.accepted,
            self.rejected,
            self.unlocated,
            self.panics,
            self.aborts,
            self.slow,
            self.slowest.as_secs_f64(),
            self.slowest_index
        )?;
        for failure in &self.failures {
            write!(f, "\n  {failure}")?;
        }
        Ok(())
    }
}

/// Checks mutants `first..first + count` of the run seeded by `seed` (stopping early once
/// `deadline` has passed), each under `budget`; a mutant slower than `slow` fails.
pub fn fuzz(
    seeds: &[Seed],
    seed: u64,
    first: u64,
    count: u64,
    deadline: Option<Instant>,
    budget: Budget,
    slow: Duration,
) -> Stats {
    let start = Instant::now();
    let mut stats = Stats::default();
    for i in first..first + count {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        let (k, text) = mutant(seeds, seed, i);
        let file = &seeds[k].file;
        let (outcome, took) = run_case(&text, file, budget);
        stats.mutants += 1;
        if took > stats.slowest {
            stats.slowest = took;
            stats.slowest_index = i;
        }
        let mut fail = |what: String| {
            if stats.failures.len() < MAX_REPORTED {
                stats
                    .failures
                    .push(format!("mutant {i} of {}: {what}", file.display()));
            }
        };
        if took > slow {
            stats.slow += 1;
            fail(format!("took {:.3} s", took.as_secs_f64()));
        }
        match outcome {
            Outcome::Accepted => stats.accepted += 1,
            Outcome::Rejected(e) => {
                if is_located(&e, &text, file) {
                    stats.rejected += 1;
                } else {
                    stats.unlocated += 1;
                    fail(format!("unlocated rejection: {e}"));
                }
            }
            Outcome::Panicked(message) => {
                stats.panics += 1;
                fail(format!("panicked: {message}"));
            }
        }
    }
    stats.elapsed = start.elapsed();
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutants_are_deterministic_and_differ() {
        let seeds = vec![Seed {
            file: PathBuf::from("s.ron"),
            text: "(version: 1, name: \"a\", duration: 1.0, spacing: 0.01)\n".to_owned(),
        }];
        assert_eq!(mutant(&seeds, 7, 3), mutant(&seeds, 7, 3));
        let distinct: std::collections::HashSet<String> =
            (0..50).map(|i| mutant(&seeds, 7, i).1).collect();
        assert!(distinct.len() > 30, "{}", distinct.len());
    }

    #[test]
    fn finds_numbers() {
        let text = "(a: 1.5e-3, b: -2, c: x1, d: (0,1))";
        let found: Vec<&str> = numbers(text).iter().map(|&(a, b)| &text[a..b]).collect();
        assert_eq!(found, ["1.5e-3", "-2", "0", "1"]);
    }
}
