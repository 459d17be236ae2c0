//! The seeded random generator every random draw in teleop comes from.
//!
//! Self-contained on purpose: a scenario's `seed` must reproduce a run bit for bit on
//! every platform and with every dependency version, so the algorithms are fixed here
//! rather than borrowed from a crate whose stream may change between releases.
//!
//! - Seeding: SplitMix64 (Steele, Lea, Flood 2014) expands one `u64` into the state.
//! - Stream: xoshiro256** 1.0 (Blackman, Vigna 2018).
//! - Floats: the top 53 bits of a draw for `[0, 1)`, the top 52 for `(0, 1)`; no
//!   rounding happens, so the values are exact and identical everywhere.
//!
//! Every method consumes a fixed number of raw draws (documented per method), never a
//! number that depends on the value drawn, so two consumers of one stream cannot
//! desynchronise by chance. Use [`Rng::derive`] to give each purpose (jitter, loss, each
//! direction, ...) its own stream instead of sharing one.

/// Increment of the SplitMix64 sequence (2⁶⁴ / φ, odd).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// 2⁻⁵³, the spacing of the floats [`Rng::uniform`] returns.
const INV_2_POW_53: f64 = 1.0 / (1u64 << 53) as f64;

/// 2⁻⁵², the spacing of the floats [`Rng::uniform_open`] returns.
const INV_2_POW_52: f64 = 1.0 / (1u64 << 52) as f64;

/// Maps a raw draw to `(k + ½) · 2⁻⁵²`, `k` its top 52 bits.
fn open_from_bits(x: u64) -> f64 {
    ((x >> 12) as f64 + 0.5) * INV_2_POW_52
}

/// The SplitMix64 output function: a bijection on `u64` with good avalanche.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One step of SplitMix64: advances `state` and returns the next output.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(GOLDEN_GAMMA);
    mix64(*state)
}

/// A deterministic xoshiro256** generator. Not cryptographic.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator whose state is the first four SplitMix64 outputs from `seed`.
    ///
    /// The state is never all zero (SplitMix64's output function is a bijection, so at
    /// most one of four distinct inputs maps to zero), so every seed is valid.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self { s }
    }

    /// An independent stream number `stream` of the run seeded with `seed`.
    ///
    /// Distinct `(seed, stream)` pairs with the same `seed` give distinct generators, and
    /// the stream does not depend on how much any other stream has been used. Use one per
    /// purpose (for example jitter and loss, per direction) so that changing one setting
    /// does not shift the draws of another.
    pub fn derive(seed: u64, stream: u64) -> Self {
        let mut sm = seed;
        let base = splitmix64(&mut sm);
        // Both maps are bijections in `stream`, so streams of one seed never coincide.
        let tag = mix64(stream.wrapping_mul(GOLDEN_GAMMA) ^ 0x5EED_57A3_D0C0_FFEE);
        Self::new(base ^ tag)
    }

    /// The next raw 64-bit output (one draw).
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

    /// Uniform on `[0, 1)`: `k · 2⁻⁵³` for a uniform 53-bit `k` (one draw).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * INV_2_POW_53
    }

    /// Uniform on the open interval `(0, 1)`: `(k + ½) · 2⁻⁵²` for a uniform 52-bit `k`
    /// (one draw).
    ///
    /// Never 0 and never 1 (the values run from 2⁻⁵³ to 1 − 2⁻⁵³, all exact; with 53
    /// bits the largest would round up to 1), so `ln` of it and of `1 − it` are finite.
    pub fn uniform_open(&mut self) -> f64 {
        open_from_bits(self.next_u64())
    }

    /// Standard normal by the Box–Muller transform (two draws).
    ///
    /// Only the cosine branch is used and nothing is cached: every call consumes exactly
    /// two draws and the value depends on nothing but the stream position, which keeps
    /// cloned generators and interleaved consumers trivially reproducible.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform_open();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Zero-mean Laplace with scale `b` (standard deviation `b·√2`), by inversion (one
    /// draw). `b ≤ 0` gives 0.
    pub fn laplace(&mut self, b: f64) -> f64 {
        // u in (−½, ½), so 1 − 2|u| ≥ 2⁻⁵² and the logarithm is finite.
        let u = self.uniform_open() - 0.5;
        if b <= 0.0 {
            return 0.0;
        }
        -b * u.signum() * (1.0 - 2.0 * u.abs()).ln()
    }

    /// Pareto type I shifted to start at zero: `scale · (U^(−1/shape) − 1)` with `U`
    /// uniform on `(0, 1)` (one draw).
    ///
    /// Always `≥ 0`; the mean is `scale / (shape − 1)` for `shape > 1`, the variance is
    /// finite for `shape > 2`. `scale ≤ 0` or `shape ≤ 0` gives 0.
    pub fn pareto(&mut self, scale: f64, shape: f64) -> f64 {
        let u = self.uniform_open();
        if scale <= 0.0 || shape <= 0.0 {
            return 0.0;
        }
        // U < 1, so U^(−1/shape) ≥ 1 up to rounding; the max keeps the promise exact.
        (scale * (u.powf(-1.0 / shape) - 1.0)).max(0.0)
    }

    /// `true` with probability `p` (one draw, whatever `p` is). `p ≤ 0` is never true,
    /// `p ≥ 1` always.
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 100_000;

    fn mean_var(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    }

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // First outputs of the reference implementation seeded with 0.
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(&mut s), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(splitmix64(&mut s), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn xoshiro256starstar_matches_the_reference_sequence() {
        // Reference implementation started from the state {1, 2, 3, 4}.
        let mut r = Rng { s: [1, 2, 3, 4] };
        assert_eq!(r.next_u64(), 11_520);
        assert_eq!(r.next_u64(), 0);
        assert_eq!(r.next_u64(), 1_509_978_240);
        assert_eq!(r.next_u64(), 1_215_971_899_390_074_240);
    }

    #[test]
    fn the_stream_of_a_seed_is_pinned() {
        // Regression pin: changing these values breaks the reproducibility of every
        // recorded run, so it must be a deliberate, announced change.
        let mut r = Rng::new(42);
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(got, PINNED_SEED_42);
    }

    // Cross-checked against an independent Python transcription of the two algorithms.
    const PINNED_SEED_42: [u64; 3] = [
        1_546_998_764_402_558_742,
        6_990_951_692_964_543_102,
        12_544_586_762_248_559_009,
    ];

    #[test]
    fn same_seed_same_sequence() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        for _ in 0..1000 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        let mut a = Rng::derive(7, 3);
        let mut b = Rng::derive(7, 3);
        for _ in 0..1000 {
            assert_eq!(a.normal().to_bits(), b.normal().to_bits());
        }
    }

    #[test]
    fn different_seeds_and_streams_differ() {
        let first = |mut r: Rng| (0..4).map(|_| r.next_u64()).collect::<Vec<_>>();
        assert_ne!(first(Rng::new(1)), first(Rng::new(2)));
        assert_ne!(first(Rng::derive(1, 0)), first(Rng::derive(1, 1)));
        assert_ne!(first(Rng::derive(1, 0)), first(Rng::derive(2, 0)));
        assert_ne!(first(Rng::derive(1, 0)), first(Rng::new(1)));
    }

    #[test]
    fn uniform_is_in_range_with_mean_half_and_variance_twelfth() {
        let mut r = Rng::new(1);
        let xs: Vec<f64> = (0..N).map(|_| r.uniform()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        let (mean, var) = mean_var(&xs);
        let n = N as f64;
        // 5σ of the sample mean (σ² = 1/12) and of the sample variance
        // (Var[(U − ½)²] = 1/80 − 1/144 = 1/180).
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n).sqrt(),
            "mean {mean}"
        );
        assert!(
            (var - 1.0 / 12.0).abs() < 5.0 * (1.0 / 180.0 / n).sqrt(),
            "var {var}"
        );
    }

    #[test]
    fn uniform_open_never_hits_the_ends() {
        let mut r = Rng::new(2);
        assert!((0..N).all(|_| {
            let u = r.uniform_open();
            u > 0.0 && u < 1.0
        }));
        // The extreme raw draws map strictly inside (0, 1).
        assert_eq!(open_from_bits(0), 0.5 * INV_2_POW_52);
        assert!(open_from_bits(u64::MAX) < 1.0);
        assert_eq!(1.0 - open_from_bits(u64::MAX), 0.5 * INV_2_POW_52);
    }

    #[test]
    fn normal_has_mean_zero_and_sd_one() {
        let mut r = Rng::new(3);
        let xs: Vec<f64> = (0..N).map(|_| r.normal()).collect();
        assert!(xs.iter().all(|x| x.is_finite()));
        let (mean, var) = mean_var(&xs);
        let n = N as f64;
        // 5σ: Var(mean) = 1/n, Var(sample variance) ≈ 2/n for a normal.
        assert!(mean.abs() < 5.0 / n.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "var {var}");
    }

    #[test]
    fn laplace_has_mean_zero_and_variance_two_b_squared() {
        let mut r = Rng::new(4);
        let b = 2.0;
        let xs: Vec<f64> = (0..N).map(|_| r.laplace(b)).collect();
        let (mean, var) = mean_var(&xs);
        let n = N as f64;
        let v = 2.0 * b * b;
        // Laplace: E[X⁴] = 24 b⁴, so Var(sample variance) ≈ (24 − 4) b⁴ / n.
        assert!(mean.abs() < 5.0 * (v / n).sqrt(), "mean {mean}");
        assert!(
            (var - v).abs() < 5.0 * (20.0 * b.powi(4) / n).sqrt(),
            "var {var}"
        );
        assert_eq!(r.laplace(0.0), 0.0);
    }

    #[test]
    fn pareto_is_non_negative_with_the_expected_mean() {
        let mut r = Rng::new(5);
        let (xm, a) = (1.5, 5.0);
        let xs: Vec<f64> = (0..N).map(|_| r.pareto(xm, a)).collect();
        assert!(xs.iter().all(|&x| x >= 0.0));
        let (mean, _) = mean_var(&xs);
        // Shifted Pareto I: mean xm/(a−1), variance xm² a / ((a−1)² (a−2)).
        let m = xm / (a - 1.0);
        let v = xm * xm * a / ((a - 1.0).powi(2) * (a - 2.0));
        assert!(
            (mean - m).abs() < 5.0 * (v / N as f64).sqrt(),
            "mean {mean}"
        );
    }

    #[test]
    fn bernoulli_rate_and_edges() {
        let mut r = Rng::new(6);
        let p = 0.3;
        let hits = (0..N).filter(|_| r.bernoulli(p)).count() as f64;
        let n = N as f64;
        assert!(
            (hits - n * p).abs() < 5.0 * (n * p * (1.0 - p)).sqrt(),
            "hits {hits}"
        );
        assert!((0..1000).all(|_| !r.bernoulli(0.0)));
        assert!((0..1000).all(|_| r.bernoulli(1.0)));
    }
}
