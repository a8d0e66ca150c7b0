//! What robots sense (MODEL.md section 12): each agent sees the others
//! where they were `delay` ago, misses each of them with probability
//! `dropout`, and sees the rest displaced by Gaussian noise; each command
//! gets Gaussian actuation noise.
//!
//! Every draw is keyed: a missing pair and a pair's noise by
//! `(seed, i, j, n)`, an agent's actuation noise by `(seed, i, n)`, each in
//! a stream of its own, from a counter-based hash (no state: the same
//! draw for any number of threads and any order of evaluation, and no
//! stream changes when another's value does). The delayed positions are a
//! ring of the last `k` states' reference points (`k` positions per
//! agent), written as each step is taken.

use num_complex::Complex64;

/// The sensing of `[sense]`, in steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SenseSpec {
    /// `k = round(delay / dt)`: agent `i` at step `n` sees the others at
    /// state `n - k` (their start while `n - k < 0`).
    pub delay_steps: u64,
    /// The probability that `i` misses `j` at a step.
    pub dropout: f64,
    /// `sigma`: the standard deviation of each coordinate of the noise on
    /// a seen position.
    pub position_noise: f64,
    /// `sigma_a`: the same for each coordinate of a command's noise.
    pub actuation_noise: f64,
}

impl SenseSpec {
    /// Whether anything differs from exact, instant sensing.
    pub fn is_active(&self) -> bool {
        self.delay_steps > 0 || self.dropout > 0.0 || self.position_noise > 0.0 || self.actuation_noise > 0.0
    }

    /// Whether the others are seen other than they are now (delayed,
    /// missing or displaced).
    pub fn alters_others(&self) -> bool {
        self.delay_steps > 0 || self.dropout > 0.0 || self.position_noise > 0.0
    }

    /// How much nearer than it is a neighbour may be seen: the noise's
    /// largest possible length ([`NOISE_REACH`] sigma).
    pub fn reach(&self) -> f64 {
        NOISE_REACH * self.position_noise
    }
}

/// The largest length of a noise draw in units of sigma: each normal of
/// [`normal_pair`] is at most 14.12 in size (the ziggurat's tail from a
/// 53-bit uniform: `r + ln(2^53) / r`), so a pair's at most 19.97 (a
/// neighbour seen within range is always among the grid's candidates when
/// the grid searches `range + 19.97 sigma`).
pub const NOISE_REACH: f64 = 19.97;

/// The streams of the sensing draws.
#[derive(Debug, Clone, Copy)]
enum Stream {
    Dropout = 0,
    Position = 1,
    Actuation = 2,
}

/// `fmix64`, MurmurHash3's finaliser: a bijection of `u64` whose every
/// output bit depends on every input bit.
#[inline(always)]
const fn mix(mut h: u64) -> u64 {
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^ (h >> 33)
}

/// The golden ratio's 64 bits, to spread consecutive indices.
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// The keyed draws of a run's sensing.
#[derive(Debug, Clone)]
pub struct SenseRng {
    keys: [u64; 3],
}

impl SenseRng {
    /// The draws of a run with `seed`.
    pub fn new(seed: u64) -> Self {
        let key = |s: u64| mix(mix(seed ^ 0x5eed_5e75_0000_0000) ^ s.wrapping_mul(GOLDEN));
        SenseRng {
            keys: [key(1), key(2), key(3)],
        }
    }

    /// The part of a key that agent `i` at step `n` shares for every `j`.
    #[inline]
    fn base(&self, stream: Stream, i: usize, n: u64) -> u64 {
        mix(mix(self.keys[stream as usize] ^ n.wrapping_mul(GOLDEN)) ^ (i as u64))
    }

    /// The draws agent `i` makes at step `n` (computed once per agent).
    #[inline]
    pub fn observer(&self, i: usize, n: u64) -> Observer {
        Observer {
            dropout: self.base(Stream::Dropout, i, n),
            position: self.base(Stream::Position, i, n),
            ziggurat: ziggurat(),
        }
    }

    /// Agent `i`'s actuation noise at step `n`: `(n_1, n_2)`, each
    /// standard normal.
    #[inline]
    pub fn actuation(&self, i: usize, n: u64) -> Complex64 {
        normal_pair(mix(self.base(Stream::Actuation, i, n)))
    }
}

/// Agent `i`'s draws at one step, one per other agent `j`.
#[derive(Debug, Clone, Copy)]
pub struct Observer {
    dropout: u64,
    position: u64,
    /// The ziggurat's tables, looked up once per observer.
    ziggurat: &'static Ziggurat,
}

impl Observer {
    /// A uniform number in `[0, 1)` for pair `(i, j)`: `j` is missing
    /// where it is below the dropout.
    #[inline]
    pub fn dropout(&self, j: u32) -> f64 {
        self.dropout_bits(j) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// [`Observer::dropout`] times `2^53`, an integer below `2^53`.
    #[inline]
    fn dropout_bits(&self, j: u32) -> u64 {
        mix(self.dropout ^ (j as u64).wrapping_mul(GOLDEN)) >> 11
    }

    /// Whether `j` is missing for a dropout of `threshold`
    /// ([`dropout_threshold`]): the same as `dropout(j) < p`, without a
    /// conversion to `f64`.
    #[inline]
    pub fn missing(&self, j: u32, threshold: u64) -> bool {
        self.dropout_bits(j) < threshold
    }

    /// The noise `(n_1, n_2)` on `i`'s sight of `j`, each standard normal.
    #[inline]
    pub fn noise(&self, j: u32) -> Complex64 {
        self.ziggurat.pair(mix(self.position ^ (j as u64).wrapping_mul(GOLDEN)))
    }
}

/// The integer form of a dropout `p` for [`Observer::missing`]:
/// `ceil(p 2^53)` (an integer `u` is below `p 2^53` exactly when it is
/// below its ceiling).
pub fn dropout_threshold(p: f64) -> u64 {
    (p * (1u64 << 53) as f64).ceil() as u64
}

/// Two independent standard normals from one 64-bit draw `h`: each
/// 32-bit half is one draw of Marsaglia and Tsang's ziggurat (128
/// layers; "The ziggurat method for generating random variables", J.
/// Stat. Softw. 5, 2000), the rare draw that falls outside a layer's box
/// taking further 64-bit draws keyed by `h` (so it stays a function of the
/// key alone).
#[inline]
pub fn normal_pair(h: u64) -> Complex64 {
    ziggurat().pair(h)
}

/// The ziggurat's layers: `k` (the box's integer bound), `w` (the integer's
/// scale), `f` (the density at the layer's edge).
struct Ziggurat {
    k: [u32; 128],
    w: [f64; 128],
    f: [f64; 128],
}

impl std::fmt::Debug for Ziggurat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Ziggurat(128 layers)")
    }
}

/// The base strip's right edge, `r`.
const ZIG_R: f64 = 3.442_619_855_899;

fn ziggurat() -> &'static Ziggurat {
    static TABLES: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        // Marsaglia and Tsang's `zigset` for the normal.
        let m1 = 2_147_483_648.0;
        let (mut dn, vn) = (ZIG_R, 9.912_563_035_262_17e-3);
        let mut tn = dn;
        let q = vn / (-0.5 * dn * dn).exp();
        let mut z = Ziggurat {
            k: [0; 128],
            w: [0.0; 128],
            f: [0.0; 128],
        };
        z.k[0] = ((dn / q) * m1) as u32;
        z.k[1] = 0;
        z.w[0] = q / m1;
        z.w[127] = dn / m1;
        z.f[0] = 1.0;
        z.f[127] = (-0.5 * dn * dn).exp();
        for i in (1..=126).rev() {
            dn = (-2.0 * (vn / dn + (-0.5 * dn * dn).exp()).ln()).sqrt();
            z.k[i + 1] = ((dn / tn) * m1) as u32;
            tn = dn;
            z.f[i] = (-0.5 * dn * dn).exp();
            z.w[i] = dn / m1;
        }
        z
    })
}

impl Ziggurat {
    /// [`normal_pair`] from these tables.
    #[inline]
    fn pair(&self, h: u64) -> Complex64 {
        let a = self.normal((h >> 32) as u32 as i32, h, 1);
        let b = self.normal(h as u32 as i32, h, 2);
        Complex64::new(a, b)
    }

    /// One standard normal from the 32-bit draw `j`; `key` and `lane`
    /// give the further draws of a rejection.
    #[inline]
    fn normal(&self, mut j: i32, key: u64, lane: u64) -> f64 {
        let i = (j & 127) as usize;
        if j.unsigned_abs() < self.k[i] {
            return j as f64 * self.w[i];
        }
        self.rejection(&mut j, key, lane)
    }

    /// The slow path (about one draw in 80): the base strip's tail, or a
    /// wedge's test, then a fresh draw.
    #[cold]
    fn rejection(&self, j: &mut i32, key: u64, lane: u64) -> f64 {
        let mut counter = 0u64;
        let mut next = || {
            counter += 1;
            mix(key ^ lane.wrapping_mul(0x632b_e59b_d9b4_e019) ^ counter.wrapping_mul(GOLDEN))
        };
        // A uniform in (0, 1].
        let mut uniform = move || ((next() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64);
        loop {
            let i = (*j & 127) as usize;
            let x = *j as f64 * self.w[i];
            if i == 0 {
                // The tail beyond r: Marsaglia's method.
                loop {
                    let x = -uniform().ln() / ZIG_R;
                    let y = -uniform().ln();
                    if y + y >= x * x {
                        return if *j > 0 { ZIG_R + x } else { -ZIG_R - x };
                    }
                }
            }
            if self.f[i] + uniform() * (self.f[i - 1] - self.f[i]) < (-0.5 * x * x).exp() {
                return x;
            }
            *j = (uniform() * 4_294_967_296.0) as u64 as u32 as i32;
            let i = (*j & 127) as usize;
            if j.unsigned_abs() < self.k[i] {
                return *j as f64 * self.w[i];
            }
        }
    }
}

/// The delayed positions: the reference points of the last `k` states,
/// slot `n mod k` holding state `n` (written when step `n` is taken), the
/// start's seen until then. The slots are made as the states come, so a
/// run shorter than its delay keeps only the states it takes, and the
/// start's positions are kept only until the ring is full (at most `k`
/// positions per agent at any time).
#[derive(Debug, Clone, Default)]
pub struct DelayRing {
    k: usize,
    /// The start's positions, seen while `n < k` (none once every slot
    /// holds a state).
    start: Option<(Vec<f64>, Vec<f64>)>,
    /// State `m` in slot `m mod k` (fewer than `k` slots until `k` states
    /// are kept).
    x: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
    /// Changed by every write, to a number no ring had before: the same
    /// version, the same positions.
    version: u64,
}

/// A ring version never handed out before.
fn fresh_version() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl DelayRing {
    /// A ring of `k` states, the start's positions `(x, y)` seen until
    /// state `0` is `k` states old.
    pub fn new(k: u64, x: &[f64], y: &[f64]) -> Self {
        DelayRing {
            k: k as usize,
            start: Some((x.to_vec(), y.to_vec())),
            x: Vec::new(),
            y: Vec::new(),
            version: fresh_version(),
        }
    }

    /// How many states it keeps.
    pub fn len(&self) -> usize {
        self.k
    }

    /// Whether it keeps none (no delay).
    pub fn is_empty(&self) -> bool {
        self.k == 0
    }

    /// Its version: unchanged while no position it keeps changes (so that
    /// what is built from the positions seen at one step can be kept).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The positions seen at step `n`: those of state `n - k` (the start's
    /// while `n < k`).
    pub fn seen(&self, n: u64) -> (&[f64], &[f64]) {
        let s = (n % self.k.max(1) as u64) as usize;
        match &self.start {
            Some((x, y)) if n < self.k as u64 || s >= self.x.len() => (x, y),
            _ => (&self.x[s], &self.y[s]),
        }
    }

    /// Keeps state `n`'s positions (once it has been seen at step `n`;
    /// states are kept in order).
    pub fn keep(&mut self, n: u64, x: &[f64], y: &[f64]) {
        if self.k == 0 {
            return;
        }
        let s = (n % self.k as u64) as usize;
        if s < self.x.len() {
            self.x[s].copy_from_slice(x);
            self.y[s].copy_from_slice(y);
        } else {
            // States come in order: this is the next slot. The last one
            // takes the start's space, not seen once every slot holds a
            // state.
            debug_assert_eq!(s, self.x.len(), "states kept out of order");
            if s + 1 == self.k
                && let Some((mut sx, mut sy)) = self.start.take()
            {
                sx.copy_from_slice(x);
                sy.copy_from_slice(y);
                self.x.push(sx);
                self.y.push(sy);
            } else {
                self.x.push(x.to_vec());
                self.y.push(y.to_vec());
            }
        }
        self.version = fresh_version();
    }

    /// Room for one more agent, seen at `(x, y)` in every kept state.
    pub fn push(&mut self, x: f64, y: f64) {
        if let Some((sx, sy)) = &mut self.start {
            sx.push(x);
            sy.push(y);
        }
        for s in 0..self.x.len() {
            self.x[s].push(x);
            self.y[s].push(y);
        }
        self.version = fresh_version();
    }

    /// How many positions per agent it holds now (at most `k`).
    pub fn held(&self) -> usize {
        self.x.len() + usize::from(self.start.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The draws are standard normal and uniform, independent of each
    /// other and of the key's parts.
    #[test]
    fn draws_have_the_distributions_they_claim() {
        let rng = SenseRng::new(7);
        let (mut m1, mut m2, mut v1, mut v2, mut cov) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut dropped = 0;
        let mut largest: f64 = 0.0;
        let n = 200_000;
        for k in 0..n {
            let o = rng.observer(k % 97, (k / 97) as u64);
            let z = o.noise((k % 13) as u32 + 1000);
            m1 += z.re;
            m2 += z.im;
            v1 += z.re * z.re;
            v2 += z.im * z.im;
            cov += z.re * z.im;
            largest = largest.max(z.norm());
            dropped += usize::from(o.dropout(k as u32) < 0.2);
        }
        let n = n as f64;
        assert!((m1 / n).abs() < 0.01 && (m2 / n).abs() < 0.01);
        assert!((v1 / n - 1.0).abs() < 0.02 && (v2 / n - 1.0).abs() < 0.02, "{} {}", v1 / n, v2 / n);
        assert!(largest > 4.0, "the tails are reached: {largest}");
        assert!((cov / n).abs() < 0.01);
        assert!(largest <= NOISE_REACH);
        assert!((dropped as f64 / n - 0.2).abs() < 0.005);
    }

    /// The integer test of a dropout decides as the uniform does.
    #[test]
    fn missing_is_the_uniform_below_the_dropout() {
        let o = SenseRng::new(3).observer(1, 2);
        for p in [0.0, 1e-9, 0.1, 0.25, 0.5, 0.999, 1.0] {
            let t = dropout_threshold(p);
            for j in 0..20_000 {
                assert_eq!(o.missing(j, t), o.dropout(j) < p, "p = {p}, j = {j}");
            }
        }
    }

    /// Each key part and each stream gives another draw.
    #[test]
    fn every_part_of_a_key_counts() {
        let a = SenseRng::new(1);
        let z = a.observer(3, 10).noise(5);
        assert_eq!(z, SenseRng::new(1).observer(3, 10).noise(5));
        for other in [
            SenseRng::new(2).observer(3, 10).noise(5),
            a.observer(4, 10).noise(5),
            a.observer(3, 11).noise(5),
            a.observer(3, 10).noise(6),
            a.actuation(3, 10),
        ] {
            assert_ne!(z, other);
        }
        // (i, j) and (j, i) differ: each sees the other with its own noise.
        assert_ne!(a.observer(3, 10).noise(5), a.observer(5, 10).noise(3));
    }

    /// The ziggurat's normals: mean 0, variance 1, the tail probabilities
    /// of the normal distribution (P(|n| > 2) = 0.0455, > 3: 0.0027).
    #[test]
    fn the_ziggurat_is_normal() {
        let n = 1_000_000;
        let (mut m, mut v, mut two, mut three, mut four) = (0.0, 0.0, 0, 0, 0);
        for k in 0..n as u64 {
            let z = normal_pair(mix(k.wrapping_mul(GOLDEN) ^ 0xabc));
            for x in [z.re, z.im] {
                m += x;
                v += x * x;
                two += usize::from(x.abs() > 2.0);
                three += usize::from(x.abs() > 3.0);
                four += usize::from(x.abs() > 4.0);
            }
        }
        let n = 2.0 * n as f64;
        assert!((m / n).abs() < 0.003);
        assert!((v / n - 1.0).abs() < 0.005, "variance {}", v / n);
        assert!((two as f64 / n - 0.0455).abs() < 0.001, "P(|n| > 2) = {}", two as f64 / n);
        assert!((three as f64 / n - 0.0027).abs() < 0.0003, "P(|n| > 3) = {}", three as f64 / n);
        assert!((four as f64 / n - 6.33e-5).abs() < 2.5e-5, "P(|n| > 4) = {}", four as f64 / n);
    }

    /// The ring gives state `n - k` at step `n`, the start's before.
    #[test]
    fn the_ring_delays_by_k_states() {
        let mut ring = DelayRing::new(3, &[0.0], &[0.0]);
        for n in 0..10u64 {
            let seen = ring.seen(n).0[0];
            let want = if n < 3 { 0.0 } else { (n - 3) as f64 };
            assert_eq!(seen, want, "step {n}");
            ring.keep(n, &[n as f64], &[0.0]);
        }
    }

    /// The ring holds the states it has taken, never more than `k`
    /// positions per agent (the start's given up once full), and a delay
    /// far longer than the run keeps only the states taken.
    #[test]
    fn the_ring_holds_at_most_k_states() {
        for k in [1u64, 2, 3, 7] {
            let mut ring = DelayRing::new(k, &[0.0, 0.0], &[0.0, 0.0]);
            let mut agents = 2;
            for n in 0..20u64 {
                let seen = ring.seen(n).0[1];
                let want = n.checked_sub(k).map_or(0.0, |m| m as f64);
                assert_eq!(seen, want, "k {k}, step {n}");
                let mut x = vec![-1.0, n as f64, 5.0];
                x.truncate(agents);
                ring.keep(n, &x, &vec![0.0; agents]);
                assert!(ring.held() <= k as usize, "k {k}, step {n}: {} held", ring.held());
                if n == 5 {
                    // An agent added: seen where it is added until then.
                    ring.push(9.0, 9.0);
                    agents = 3;
                }
            }
            // The added agent: where it was added until its states are k old.
            let third = |n: u64| ring.seen(n).0[2];
            assert_eq!(third(19), if k <= 13 { 5.0 } else { 9.0 }, "k {k}");
            assert_eq!(ring.seen(20).0.len(), 3);
        }
        let mut long = DelayRing::new(1_000_000_000, &[0.0], &[0.0]);
        for n in 0..20u64 {
            assert_eq!(long.seen(n).0[0], 0.0);
            long.keep(n, &[n as f64], &[0.0]);
        }
        assert_eq!(long.held(), 21);
    }

    /// Every write gives the ring a version no ring had (what was built
    /// from its positions is kept only while the version is the same).
    #[test]
    fn every_write_changes_the_version() {
        let mut ring = DelayRing::new(2, &[0.0], &[0.0]);
        let other = DelayRing::new(2, &[0.0], &[0.0]);
        let mut seen = vec![ring.version(), other.version()];
        ring.keep(0, &[1.0], &[1.0]);
        seen.push(ring.version());
        ring.push(2.0, 2.0);
        seen.push(ring.version());
        let copy = ring.clone();
        assert_eq!(copy.version(), ring.version(), "a copy holds the same positions");
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), 4, "versions repeat: {seen:?}");
    }
}
