//! The counter-based random stream of MODEL.md section 6.
//!
//! Every draw is addressed by `(seed, stream, counter)`: ChaCha8 keyed by the
//! seed, with the stream selecting one of 2^64 independent sequences and the
//! counter one 64-byte block within it. A draw does not depend on any draw
//! before it, so the result of a run is the same for any number of threads
//! and any order of evaluation.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Streams below this are agents' random-partner draws (stream = agent).
const START_STREAMS: u64 = 1 << 63;

/// A seeded family of independent uniform streams.
#[derive(Debug, Clone)]
pub struct CounterRng {
    proto: ChaCha8Rng,
}

impl CounterRng {
    /// The family for `seed`.
    pub fn new(seed: u64) -> Self {
        CounterRng {
            proto: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// A uniform number in `[0, 1)` for `(stream, counter)`.
    #[inline]
    pub fn uniform(&self, stream: u64, counter: u64) -> f64 {
        let mut r = self.proto.clone();
        r.set_stream(stream);
        r.set_word_pos(u128::from(counter) * 16);
        r.random::<f64>()
    }

    /// Two uniforms in `[0, 1)` for `(stream, counter)`, from one block.
    #[inline]
    pub fn uniform_pair(&self, stream: u64, counter: u64) -> (f64, f64) {
        let mut r = self.proto.clone();
        r.set_stream(stream);
        r.set_word_pos(u128::from(counter) * 16);
        (r.random::<f64>(), r.random::<f64>())
    }

    /// The draw of agent `agent`'s random partner at step `step`.
    #[inline]
    pub fn partner_draw(&self, agent: usize, step: u64) -> f64 {
        self.uniform(agent as u64, step)
    }

    /// The `attempt`-th draw of agent `agent`'s random start.
    #[inline]
    pub fn start_draw(&self, agent: usize, attempt: u64) -> (f64, f64) {
        self.uniform_pair(START_STREAMS | agent as u64, attempt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Golden values: the stream must never change under a dependency update.
    #[test]
    fn golden_values() {
        let r = CounterRng::new(42);
        let a = r.partner_draw(3, 17);
        let b = r.start_draw(0, 0);
        // Recorded from rand 0.10.5 / rand_chacha 0.10.0.
        let golden = [a, b.0, b.1];
        let printed = format!("{golden:?}");
        assert_eq!(printed, include_str!("rng_golden.txt").trim(), "the random stream changed");
    }

    #[test]
    fn draws_are_independent_of_order() {
        let r = CounterRng::new(7);
        let x = r.partner_draw(5, 100);
        let _ = r.partner_draw(1, 2);
        assert_eq!(x, r.partner_draw(5, 100));
        assert_ne!(x, r.partner_draw(5, 101));
        assert_ne!(x, r.partner_draw(6, 100));
        assert_ne!(x, CounterRng::new(8).partner_draw(5, 100));
    }
}
