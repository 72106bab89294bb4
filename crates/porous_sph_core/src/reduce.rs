//! Deterministic parallel reductions: sums over fixed chunks combined in chunk order, so the
//! result is bit-identical for every thread count (rayon's `sum` is not).

use rayon::prelude::*;

/// Chunk length of every reduction.
pub const REDUCE_CHUNK: usize = 4096;

/// Σ f(i) for i in 0..n in f64, deterministic for any thread count.
pub fn sum_f64(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let partial: Vec<f64> = (0..n.div_ceil(REDUCE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * REDUCE_CHUNK;
            let hi = (lo + REDUCE_CHUNK).min(n);
            let mut s = 0.0;
            for i in lo..hi {
                s += f(i);
            }
            s
        })
        .collect();
    partial.iter().sum()
}

/// max f(i) for i in 0..n (max is order-independent; returns `init` for n = 0).
pub fn max_f32(n: usize, init: f32, f: impl Fn(usize) -> f32 + Sync) -> f32 {
    (0..n.div_ceil(REDUCE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * REDUCE_CHUNK;
            let hi = (lo + REDUCE_CHUNK).min(n);
            let mut m = init;
            for i in lo..hi {
                m = m.max(f(i));
            }
            m
        })
        .reduce(|| init, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_are_bit_identical_across_thread_counts() {
        let f = |i: usize| ((i as f64) * 0.1).sin() * 1e-3 + 1.0 / (1.0 + i as f64);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| sum_f64(100_003, f));
        let b = two.install(|| sum_f64(100_003, f));
        assert_eq!(a.to_bits(), b.to_bits());
        assert_eq!(max_f32(10, 0.0, |i| i as f32), 9.0);
    }
}
