//! What the engine runs: run indices, shards and the per-run random streams.
//!
//! Run `i`'s randomness depends only on `(seed, i)`: its sampled inputs come from ChaCha8
//! stream `2 i` ([`param_stream`]), its measurement noise from stream `2 i + 1`
//! ([`noise_stream`]). So neither the threads nor the shards change a result.

use crate::sensor::NoiseStream;

/// The run indices `[first, end)` of shard `k` of `n` over `total` runs (contiguous blocks).
pub fn shard_range(total: usize, k: usize, n: usize) -> [usize; 2] {
    // u128: no overflow for any usize inputs
    let at = |j: usize| (j as u128 * total as u128 / n.max(1) as u128) as usize;
    [at(k), at(k + 1)]
}

/// The random stream of run `i`'s sampled parameters.
pub fn param_stream(seed: u64, i: usize) -> NoiseStream {
    NoiseStream::new(seed, 2 * i as u64)
}

/// The random stream of run `i`'s measurement noise (every controller of the run gets
/// the same draws).
pub fn noise_stream(seed: u64, i: usize) -> NoiseStream {
    NoiseStream::new(seed, 2 * i as u64 + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_ranges_tile() {
        for total in [1, 7, 257, 10000] {
            for n in 1..=8.min(total) {
                let mut next = 0;
                for k in 0..n {
                    let [a, b] = shard_range(total, k, n);
                    assert_eq!(a, next);
                    next = b;
                }
                assert_eq!(next, total);
            }
        }
        assert_eq!(shard_range(usize::MAX, 1, 2)[1], usize::MAX);
    }
}
