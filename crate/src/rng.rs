//! Every random draw of the crate, in one place: seedable, platform-independent generators
//! with no dependency, so the same seed gives the same corpus, Binaural Set, training data and
//! batch order on every machine, natively and in wasm, whatever the crate versions.
//!
//! - [`mix64`]: the SplitMix64 output function, the hash every key below is built from.
//! - [`key`]: a key from several words under a domain constant (which file, which purpose).
//! - [`SplitMix64`]: the SplitMix64 sequence, for keyed draws (synthesis, fresh training data,
//!   batch order, mirror coins).
//! - [`Rng`]: xoshiro256** seeded through SplitMix64, for the corpus builder's long streams.
//! - [`lcg`]: Knuth's MMIX linear congruential step, for test and benchmark noise only.

/// SplitMix64's increment (2^64 / φ).
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finalizer (Stafford's variant 13).
fn finalize(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Mixes a 64-bit value: the first output of a SplitMix64 sequence seeded with `z`.
pub fn mix64(z: u64) -> u64 {
    finalize(z.wrapping_add(GAMMA))
}

/// A key from several words: `h ← mix64(h ^ mix64(w))` over the words, from `domain` (a
/// constant per user, so two users with the same words draw unrelated streams).
pub fn key(domain: u64, words: &[u64]) -> u64 {
    words.iter().fold(domain, |h, &w| mix64(h ^ mix64(w)))
}

/// A stable 64-bit hash of a string (FNV-1a, then mixed), for seeds derived from names.
pub fn hash_str(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    mix64(h)
}

/// One step of Knuth's MMIX LCG (test signals and benchmark inputs; not for data the
/// network trains on: its low bits are weak).
pub fn lcg(s: u64) -> u64 {
    s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407)
}

/// The SplitMix64 sequence: the state advances by [`GAMMA`], each output is its finalizer.
/// `SplitMix64(k).next_u64() == mix64(k)`.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GAMMA);
        finalize(self.0)
    }

    /// Uniform in [0, 1) (53 bits).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform integer in [0, n), n > 0 (Lemire's multiply, negligible bias for our n).
    pub fn below(&mut self, n: u64) -> u64 {
        ((u128::from(self.next_u64()) * u128::from(n)) >> 64) as u64
    }
}

/// xoshiro256** generator.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut s = [0u64; 4];
        for v in &mut s {
            z = z.wrapping_add(GAMMA);
            *v = mix64(z);
        }
        if s == [0; 4] {
            s[0] = 1;
        }
        Self { s }
    }

    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// Log-uniform in [lo, hi) (lo, hi > 0).
    pub fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.f64()).exp()
    }

    /// Uniform integer in [lo, hi] (inclusive).
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        if hi <= lo {
            return lo;
        }
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.f64().max(1e-300);
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Uniform white noise sample in [-1, 1).
    pub fn noise(&mut self) -> f32 {
        (self.f64() * 2.0 - 1.0) as f32
    }

    /// True with probability p.
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_different_seed_differs() {
        let a: Vec<u64> = {
            let mut r = Rng::new(7);
            (0..5).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::new(7);
            (0..5).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::new(8);
            (0..5).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn uniform_is_in_range_with_sane_mean() {
        let mut r = Rng::new(1);
        let xs: Vec<f64> = (0..20_000).map(|_| r.f64()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        let n: Vec<f64> = (0..20_000).map(|_| r.normal()).collect();
        let var = n.iter().map(|x| x * x).sum::<f64>() / n.len() as f64;
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }

    const SYNTH_123: u64 = 0xa94b_2863_627e_db71;
    const FRESH_123: u64 = 0x6b0a_d09c_aa43_c763;
    const SPLITMIX_7: [u64; 2] = [0x63cb_e1e4_5932_0dd7, 0x044c_3cd7_f43c_661c];
    const SYNTH_RNG_5: u64 = 0xc097_314d_9397_36f8;

    /// The streams the corpus, the Binaural Set and the training campaign were drawn with
    /// before the generators moved here (values from an independent Python transcription
    /// of the old functions: `synth::key`, `fresh::key`, `model::train::SplitMix`).
    #[test]
    fn the_streams_are_the_ones_the_data_were_drawn_with() {
        assert_eq!(key(0x5851_f42d_4c95_7f2d, &[1, 2, 3]), SYNTH_123);
        assert_eq!(key(0x4652_4553_4831, &[1, 2, 3]), FRESH_123);
        let mut r = SplitMix64(7);
        assert_eq!([r.next_u64(), r.next_u64()], SPLITMIX_7);
        assert_eq!(SplitMix64(42).next_u64(), mix64(42));
        // synth's own generator started one step later: its stream for key k is SplitMix64(k + GAMMA).
        assert_eq!(SplitMix64(5u64.wrapping_add(GAMMA)).next_u64(), SYNTH_RNG_5);
    }

    #[test]
    fn below_stays_below_and_unit_in_range() {
        let mut r = SplitMix64(3);
        let mut hist = [0usize; 12];
        for _ in 0..12_000 {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
            hist[r.below(12) as usize] += 1;
        }
        assert!(hist.iter().all(|&h| (800..1200).contains(&h)), "{hist:?}");
    }

    #[test]
    fn string_hash_is_stable_and_spreads() {
        assert_eq!(hash_str("dog"), hash_str("dog"));
        assert_ne!(hash_str("dog"), hash_str("dog2"));
    }
}
