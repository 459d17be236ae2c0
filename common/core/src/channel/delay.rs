//! Stage 3 of the pipeline ([`super::pipeline`]): the delay of each message leaving the
//! rate limiter (`DelayModel`): `delay_ms` plus an AR(1) jitter
//! ([`JitterConfig`](super::JitterConfig)), or a [`DelayTrace`]. It is drawn once per
//! departing message, lost or not, so that changing the loss settings does not shift the
//! delays of the messages that get through.
//!
//! Also the bounds on that delay the receivers and the lookahead work with: the largest
//! delay ([`bound_ns_of`], with one rate-limit period) and the smallest
//! ([`delay_lower_bound_ns`], [`delay_lower_bound_carrying_ns`]).

use super::config::{ms_to_ns, ChannelConfig, ChannelError, JitterKind};
use super::rate::rate_period_ns;
use super::trace::DelayTrace;
use crate::rng::Rng;

/// Quantile of the fresh jitter draw the delay bound allows for
/// ([`Impairment::bound_ns`](super::Impairment::bound_ns)).
pub const BOUND_QUANTILE_TAIL: f64 = 1e-6;

#[derive(Debug)]
pub(super) enum DelayModel {
    Jitter {
        base_ms: f64,
        kind: JitterKind,
        ms: f64,
        correlation: f64,
        innovation_gain: f64,
        shape: f64,
    },
    Trace(DelayTrace),
}

impl DelayModel {
    pub(super) fn new(
        cfg: &ChannelConfig,
        trace: Option<DelayTrace>,
    ) -> Result<Self, ChannelError> {
        Ok(match (trace, cfg.trace_path()) {
            (Some(t), _) => DelayModel::Trace(t),
            (None, Some(path)) => {
                return Err(ChannelError::TraceNotLoaded {
                    path: path.to_string(),
                })
            }
            (None, None) => {
                let c = cfg.jitter.correlation;
                DelayModel::Jitter {
                    base_ms: cfg.delay_ms,
                    kind: cfg.jitter.kind,
                    ms: cfg.jitter.ms,
                    correlation: c,
                    innovation_gain: (1.0 - c * c).sqrt(),
                    shape: cfg.jitter.shape,
                }
            }
        })
    }

    /// The trace, if the delay comes from one.
    pub(super) fn trace(&self) -> Option<&DelayTrace> {
        match self {
            DelayModel::Trace(t) => Some(t),
            DelayModel::Jitter { .. } => None,
        }
    }

    /// The delay, ns, of departure number `index` at `at_ns`. The jitter draws from `rng`
    /// and goes on from `previous`, its AR(1) state, which it updates; a constant delay
    /// draws nothing.
    pub(super) fn draw_ns(
        &self,
        index: u64,
        at_ns: u64,
        rng: &mut Rng,
        previous: &mut Option<f64>,
    ) -> u64 {
        match self {
            DelayModel::Trace(trace) => trace.delay_ns(index, at_ns),
            DelayModel::Jitter {
                base_ms,
                kind,
                ms,
                correlation,
                innovation_gain,
                shape,
            } => {
                let fresh = match kind {
                    JitterKind::None => return ms_to_ns(*base_ms),
                    JitterKind::Uniform => (2.0 * rng.uniform() - 1.0) * *ms,
                    JitterKind::Normal => rng.normal() * *ms,
                    JitterKind::Laplace => rng.laplace(*ms / std::f64::consts::SQRT_2),
                    JitterKind::Pareto => rng.pareto(*ms, *shape),
                };
                let j = match *previous {
                    Some(prev) => *correlation * prev + *innovation_gain * fresh,
                    None => fresh,
                };
                *previous = Some(j);
                // ms_to_ns maps negative totals to 0: a delay is never negative.
                ms_to_ns(*base_ms + j)
            }
        }
    }
}

/// The largest delay, ns, a message departing at `at_ns` under `cfg` (with `trace` if it
/// names one) gets, allowing for the jitter up to its `1 − BOUND_QUANTILE_TAIL` quantile
/// (an AR(1) correlation keeps the spread of the normal and Laplace kinds; correlated
/// uniform jitter reaches further than one draw, up to [`uniform_reach_ms`]; for `pareto`
/// the quantile of one fresh draw is used).
fn delay_upper_bound_ns(cfg: &ChannelConfig, trace: Option<&DelayTrace>, at_ns: u64) -> u64 {
    if let Some(t) = trace {
        return t.bound_ns(at_ns);
    }
    let (ms, shape) = (cfg.jitter.ms, cfg.jitter.shape);
    let tail = BOUND_QUANTILE_TAIL;
    let extra = match cfg.jitter.kind {
        JitterKind::None => 0.0,
        // ms·√((1+c)/(1−c)): exactly ms without correlation.
        JitterKind::Uniform => uniform_reach_ms(cfg),
        // Φ⁻¹(1 − 1e-6) = 4.753.
        JitterKind::Normal => 4.753 * ms,
        // P(X > x) = ½·exp(−x√2/σ).
        JitterKind::Laplace => ms / std::f64::consts::SQRT_2 * (0.5 / tail).ln(),
        JitterKind::Pareto => ms * (tail.powf(-1.0 / shape) - 1.0),
    };
    ms_to_ns(cfg.delay_ms + extra)
}

/// [`Impairment::bound_ns`](super::Impairment::bound_ns) of a direction whose settings
/// in force at `at_ns` are `cfg` (with `trace` if it names one): what a driver that runs
/// ahead of the channel's own state computes the bound of a later tick with.
pub fn bound_ns_of(cfg: &ChannelConfig, trace: Option<&DelayTrace>, at_ns: u64) -> u64 {
    delay_upper_bound_ns(cfg, trace, at_ns).saturating_add(rate_period_ns(cfg))
}

/// The smallest delay, ns, `cfg` (with `trace` if it names one) can give a message
/// departing at `from_ns` or later: a hard lower bound, never above what the model draws
/// (tested against it). Constant delay: the delay; uniform jitter: the delay minus the
/// largest the AR(1) jitter can reach, `ms·√((1+c)/(1−c))`, floored at 0; normal and
/// Laplace: 0 (unbounded below); Pareto: the delay (it only adds); a trace: its smallest
/// value from `from_ns` on.
pub fn delay_lower_bound_ns(cfg: &ChannelConfig, trace: Option<&DelayTrace>, from_ns: u64) -> u64 {
    delay_lower_bound_carrying_ns(cfg, trace, from_ns, 0.0)
}

/// The largest |jitter| the AR(1) uniform jitter of `cfg` reaches from a fresh start,
/// `ms·√((1+c)/(1−c))`, ms (0 for the other kinds).
pub fn uniform_reach_ms(cfg: &ChannelConfig) -> f64 {
    let j = &cfg.jitter;
    match j.kind {
        JitterKind::Uniform => j.ms * ((1.0 + j.correlation) / (1.0 - j.correlation)).sqrt(),
        _ => 0.0,
    }
}

/// [`delay_lower_bound_ns`] when the AR(1) jitter goes on from a value as large as
/// `carry_ms` in magnitude, left by earlier settings of the same kind (a change keeps the
/// jitter's state): |jitter| then stays within max(`carry_ms`, the reach of `cfg`).
pub fn delay_lower_bound_carrying_ns(
    cfg: &ChannelConfig,
    trace: Option<&DelayTrace>,
    from_ns: u64,
    carry_ms: f64,
) -> u64 {
    if let Some(t) = trace {
        return t.lower_bound_ns(from_ns);
    }
    let base = cfg.delay_ms;
    match cfg.jitter.kind {
        JitterKind::None | JitterKind::Pareto => ms_to_ns(base),
        JitterKind::Normal | JitterKind::Laplace => 0,
        JitterKind::Uniform => {
            let reach = uniform_reach_ms(cfg).max(carry_ms);
            // One ns below, for the rounding of the AR(1) arithmetic.
            ms_to_ns(base - reach).saturating_sub(1)
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    const MS: u64 = 1_000_000;
    const N: usize = 100_000;

    fn cfg(toml_text: &str) -> ChannelConfig {
        let c: ChannelConfig = toml::from_str(toml_text).expect("valid channel TOML");
        c.validate().expect("valid settings");
        c
    }

    fn model(c: &ChannelConfig) -> DelayModel {
        DelayModel::new(c, None).expect("no trace named")
    }

    /// `n` successive draws, ns, of the model of `c` from a fresh AR(1) state, one
    /// departure per ms.
    fn draws(c: &ChannelConfig, seed: u64, n: usize) -> Vec<u64> {
        draws_from(c, seed, n, None)
    }

    fn draws_from(c: &ChannelConfig, seed: u64, n: usize, start: Option<f64>) -> Vec<u64> {
        let m = model(c);
        let mut rng = Rng::new(seed);
        let mut previous = start;
        (0..n as u64)
            .map(|k| m.draw_ns(k, k * MS, &mut rng, &mut previous))
            .collect()
    }

    fn ms(xs: &[u64]) -> Vec<f64> {
        xs.iter().map(|&x| x as f64 / MS as f64).collect()
    }

    /// Sample mean, sample variance (n − 1) and lag-one autocorrelation.
    fn moments(xs: &[f64]) -> (f64, f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        let cov = xs.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (n - 1.0);
        (m, var, cov / var)
    }

    #[test]
    fn a_constant_delay_is_exact_and_draws_nothing() {
        for (text, want) in [
            ("delay_ms = 0", 0),
            ("delay_ms = 20", 20 * MS),
            ("delay_ms = 500.25", 500_250_000),
            // `ms` is ignored by the kind `none`.
            (
                "delay_ms = 7\njitter = { kind = \"none\", ms = 30 }",
                7 * MS,
            ),
        ] {
            let m = model(&cfg(text));
            let mut rng = Rng::new(1);
            let untouched = rng.clone();
            let mut previous = None;
            for k in 0..1000 {
                assert_eq!(
                    m.draw_ns(k, k * MS, &mut rng, &mut previous),
                    want,
                    "{text}"
                );
            }
            assert_eq!(previous, None, "{text}");
            // No draw was taken from the stream.
            assert_eq!(rng.next_u64(), untouched.clone().next_u64(), "{text}");
        }
    }

    /// The JitterConfig recursion, written out: j_0 = fresh_0,
    /// j_k = c·j_{k−1} + √(1 − c²)·fresh_k, delay = max(0, delay_ms + j_k).
    #[test]
    fn the_jitter_follows_the_documented_ar1_recursion() {
        let (base, size, c, shape) = (50.0, 6.0, 0.6, 2.5);
        for kind in ["uniform", "normal", "laplace", "pareto"] {
            let conf = cfg(&format!(
                "delay_ms = {base}\njitter = {{ kind = \"{kind}\", ms = {size}, correlation = {c}, shape = {shape} }}"
            ));
            let m = model(&conf);
            let mut rng = Rng::new(11);
            let mut replica = rng.clone();
            let mut previous = None;
            let mut j: Option<f64> = None;
            for k in 0..2000 {
                let fresh = match kind {
                    "uniform" => (2.0 * replica.uniform() - 1.0) * size,
                    "normal" => replica.normal() * size,
                    "laplace" => replica.laplace(size / std::f64::consts::SQRT_2),
                    _ => replica.pareto(size, shape),
                };
                let next = match j {
                    Some(prev) => c * prev + (1.0 - c * c).sqrt() * fresh,
                    None => fresh,
                };
                j = Some(next);
                let got = m.draw_ns(k, k * MS, &mut rng, &mut previous);
                assert_eq!(got, ms_to_ns(base + next), "{kind} draw {k}");
                assert_eq!(previous, j, "{kind} state {k}");
            }
        }
    }

    #[test]
    fn uniform_jitter_stays_within_its_half_width() {
        let d = ms(&draws(
            &cfg("delay_ms = 100\njitter = { kind = \"uniform\", ms = 20 }"),
            2,
            N,
        ));
        assert!(d.iter().all(|&x| (80.0..=120.0).contains(&x)));
        // It fills the range: the chance that no draw of 100 000 lands within 0.1 ms of
        // an end is (1 − 0.1/40)^100000 ≈ e^−250.
        let lo = d.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < 80.1 && hi > 119.9, "range [{lo}, {hi}]");
    }

    /// The delay is max(0, delay_ms + j): the draws that would be negative are 0.
    #[test]
    fn a_negative_total_delay_is_clamped_to_zero() {
        // P(5 + 20·Z ≤ 0) = Φ(−0.25) = 0.401294; P(5 + U[−20, 20] ≤ 0) = 15/40.
        for (kind, p) in [("normal", 0.401_294), ("uniform", 0.375)] {
            let d = draws(
                &cfg(&format!(
                    "delay_ms = 5\njitter = {{ kind = \"{kind}\", ms = 20 }}"
                )),
                3,
                N,
            );
            let zeros = d.iter().filter(|&&x| x == 0).count() as f64 / N as f64;
            // 4 standard deviations of a binomial fraction.
            let tol = 4.0 * (p * (1.0 - p) / N as f64).sqrt();
            assert!(
                (zeros - p).abs() < tol,
                "{kind}: {zeros} at 0, expected {p} ± {tol}"
            );
        }
    }

    #[test]
    fn pareto_jitter_only_adds_and_has_the_documented_mean() {
        // Fresh draws: mean ms/(a − 1) = 1 ms, variance ms²·a/((a − 1)²(a − 2)) = 5/3 ms².
        // With correlation c the mean of j is √((1 + c)/(1 − c)) times that, and the
        // sample mean of an AR(1) series has variance ≈ σ²/n · (1 + c)/(1 − c), where σ²
        // (the variance of j) equals that of the fresh draws.
        let (size, a): (f64, f64) = (4.0, 5.0);
        let mean_fresh = size / (a - 1.0);
        let var_fresh = size * size * a / ((a - 1.0).powi(2) * (a - 2.0));
        for c in [0.0_f64, 0.5] {
            let d = draws(
                &cfg(&format!(
                    "delay_ms = 10\njitter = {{ kind = \"pareto\", ms = {size}, shape = {a}, correlation = {c} }}"
                )),
                4,
                N,
            );
            assert!(d.iter().all(|&x| x >= 10 * MS), "c = {c}: below delay_ms");
            let grow = ((1.0 + c) / (1.0 - c)).sqrt();
            let (mean, _, _) = moments(&ms(&d));
            let want = 10.0 + mean_fresh * grow;
            let tol = 5.0 * (var_fresh / N as f64 * grow * grow).sqrt();
            assert!(
                (mean - want).abs() < tol,
                "c = {c}: mean {mean}, expected {want} ± {tol}"
            );
        }
    }

    #[test]
    fn zero_mean_jitter_has_standard_deviation_ms() {
        // Var(s²) ≈ (κ − 1)σ⁴/n for independent draws of kurtosis κ (normal 3, Laplace
        // 6); for a normal AR(1) series ≈ 2σ⁴/n · (1 + c²)/(1 − c²). The mean's variance
        // is σ²/n · (1 + c)/(1 − c); the lag-one autocorrelation is c with variance
        // ≈ (1 − c²)/n. All checked to 4 standard deviations.
        let n = N as f64;
        for (kind, c, var_s2) in [
            ("normal", 0.0, 2.0 / n),
            ("normal", 0.8, 2.0 / n * (1.0 + 0.64) / (1.0 - 0.64)),
            ("laplace", 0.0, 5.0 / n),
        ] {
            let d = ms(&draws(
                &cfg(&format!(
                    "delay_ms = 100\njitter = {{ kind = \"{kind}\", ms = 4, correlation = {c} }}"
                )),
                5,
                N,
            ));
            let (mean, var, rho) = moments(&d);
            let mean_tol = 4.0 * (16.0 / n * (1.0 + c) / (1.0 - c)).sqrt();
            assert!((mean - 100.0).abs() < mean_tol, "{kind} c {c}: mean {mean}");
            let rel = var / 16.0 - 1.0;
            assert!(
                rel.abs() < 4.0 * var_s2.sqrt(),
                "{kind} c {c}: sd {}",
                var.sqrt()
            );
            let rho_tol = 4.0 * ((1.0 - c * c) / n).sqrt();
            assert!((rho - c).abs() < rho_tol, "{kind} c {c}: lag-one {rho}");
        }
    }

    /// P(Z > z) for a standard normal, by Simpson's rule on [z, z + 12].
    fn normal_tail(z: f64) -> f64 {
        let steps = 20_000;
        let h = 12.0 / steps as f64;
        let f = |x: f64| (-x * x / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let inner: f64 = (1..steps)
            .map(|i| {
                let w = if i % 2 == 1 { 4.0 } else { 2.0 };
                w * f(z + i as f64 * h)
            })
            .sum();
        h / 3.0 * (f(z) + inner + f(z + 12.0))
    }

    /// The upper bound is delay_ms plus the 1 − BOUND_QUANTILE_TAIL quantile of a fresh
    /// jitter draw: the tail probability above it, from each distribution's closed form,
    /// is BOUND_QUANTILE_TAIL.
    #[test]
    fn the_upper_bound_is_the_documented_quantile() {
        let extra = |text: &str| {
            let c = cfg(&format!("delay_ms = 100\n{text}"));
            (delay_upper_bound_ns(&c, None, 0) as f64 - 100.0 * MS as f64) / MS as f64
        };
        assert_eq!(extra(""), 0.0);
        // Uniform: the largest fresh draw, ms (nothing lies above it).
        assert_eq!(extra("jitter = { kind = \"uniform\", ms = 20 }"), 20.0);
        let tail = BOUND_QUANTILE_TAIL;
        // Normal: P(Z > x/σ). The code's Φ⁻¹ is given to 4 digits, so 1 %.
        let x = extra("jitter = { kind = \"normal\", ms = 10 }");
        let t = normal_tail(x / 10.0);
        assert!((t / tail - 1.0).abs() < 0.01, "normal tail {t}");
        // Laplace of sd σ: P(X > x) = ½·exp(−x√2/σ).
        let x = extra("jitter = { kind = \"laplace\", ms = 10 }");
        let t = 0.5 * (-x * std::f64::consts::SQRT_2 / 10.0).exp();
        assert!((t / tail - 1.0).abs() < 1e-3, "laplace tail {t}");
        // Shifted Pareto: P(X > x) = (1 + x/ms)^(−shape).
        for shape in [1.5, 3.0, 5.0] {
            let x = extra(&format!(
                "jitter = {{ kind = \"pareto\", ms = 10, shape = {shape} }}"
            ));
            let t = (1.0 + x / 10.0).powf(-shape);
            assert!((t / tail - 1.0).abs() < 1e-3, "pareto {shape} tail {t}");
        }
        // bound_ns_of adds one rate-limit period (none without a limit).
        let c = cfg("delay_ms = 100\njitter = { kind = \"normal\", ms = 10 }");
        assert_eq!(bound_ns_of(&c, None, 0), delay_upper_bound_ns(&c, None, 0));
        let c = cfg("delay_ms = 100\nrate_hz = 10\njitter = { kind = \"normal\", ms = 10 }");
        assert_eq!(
            bound_ns_of(&c, None, 0),
            delay_upper_bound_ns(&c, None, 0) + 100 * MS
        );
    }

    /// Over 100 000 draws `bound_ns_of` is exceeded never where the jitter is bounded, and
    /// at most twice where the bound is the 1 − 1e-6 quantile (expected 0.1 exceedances;
    /// P(Poisson(0.1) ≥ 3) ≈ 1.5e-4).
    #[test]
    fn no_draw_exceeds_the_upper_bound_beyond_its_tail() {
        for (text, allowed) in [
            ("delay_ms = 100", 0),
            (
                "delay_ms = 100\njitter = { kind = \"uniform\", ms = 20 }",
                0,
            ),
            (
                "delay_ms = 100\nrate_hz = 50\njitter = { kind = \"uniform\", ms = 20 }",
                0,
            ),
            ("delay_ms = 100\njitter = { kind = \"normal\", ms = 10 }", 2),
            (
                "delay_ms = 100\njitter = { kind = \"normal\", ms = 10, correlation = 0.8 }",
                2,
            ),
            (
                "delay_ms = 100\njitter = { kind = \"laplace\", ms = 10 }",
                2,
            ),
            (
                "delay_ms = 100\njitter = { kind = \"laplace\", ms = 10, correlation = 0.5 }",
                2,
            ),
            (
                "delay_ms = 100\njitter = { kind = \"pareto\", ms = 10, shape = 3 }",
                2,
            ),
            (
                "delay_ms = 100\njitter = { kind = \"pareto\", ms = 10, shape = 1.2 }",
                2,
            ),
        ] {
            let c = cfg(text);
            let bound = bound_ns_of(&c, None, 0);
            let over = draws(&c, 6, N).iter().filter(|&&d| d > bound).count();
            assert!(over <= allowed, "{text}: {over} draws above {bound}");
        }
    }

    /// Correlated uniform jitter reaches ms·√((1+c)/(1−c)) (`uniform_reach_ms`), beyond
    /// one draw's ms: the bound allows for it (it once allowed only ms, and 3.7 % of these
    /// draws exceeded it).
    #[test]
    fn correlated_uniform_jitter_stays_under_the_upper_bound() {
        let c = cfg("delay_ms = 100\njitter = { kind = \"uniform\", ms = 20, correlation = 0.5 }");
        let bound = bound_ns_of(&c, None, 0);
        let over = draws(&c, 6, N).iter().filter(|&&d| d > bound).count();
        assert!(over <= 2, "{over} of {N} draws above {bound}");
    }

    #[test]
    fn uniform_reach_is_the_largest_ar1_jitter() {
        let reach = |text: &str| uniform_reach_ms(&cfg(text));
        assert_eq!(reach("jitter = { kind = \"uniform\", ms = 20 }"), 20.0);
        assert!(
            (reach("jitter = { kind = \"uniform\", ms = 20, correlation = 0.5 }")
                - 20.0 * 3f64.sqrt())
            .abs()
                < 1e-12
        );
        assert!(
            (reach("jitter = { kind = \"uniform\", ms = 20, correlation = 0.8 }") - 60.0).abs()
                < 1e-12
        );
        for kind in ["none", "normal", "laplace", "pareto"] {
            assert_eq!(
                reach(&format!(
                    "jitter = {{ kind = \"{kind}\", ms = 20, correlation = 0.5 }}"
                )),
                0.0
            );
        }
        // From a fresh start |j| never exceeds the reach (1 ns of rounding allowed), and a
        // strong correlation gets well past ms.
        let c = cfg("delay_ms = 500\njitter = { kind = \"uniform\", ms = 20, correlation = 0.9 }");
        let r = uniform_reach_ms(&c);
        let j: Vec<f64> = draws(&c, 7, N)
            .iter()
            .map(|&d| (d as f64 - 500.0 * MS as f64) / MS as f64)
            .collect();
        assert!(j.iter().all(|x| x.abs() <= r + 1e-6), "reach {r}");
        assert!(j.iter().any(|x| x.abs() > 30.0));
    }

    /// `delay_lower_bound_ns` is never above a draw, and has the documented value.
    #[test]
    fn the_lower_bound_is_at_most_every_draw() {
        for text in [
            "delay_ms = 500",
            "delay_ms = 500\njitter = { kind = \"uniform\", ms = 20 }",
            "delay_ms = 500\njitter = { kind = \"uniform\", ms = 20, correlation = 0.5 }",
            "delay_ms = 500\njitter = { kind = \"uniform\", ms = 20, correlation = 0.95 }",
            "delay_ms = 5\njitter = { kind = \"uniform\", ms = 20 }",
            "delay_ms = 500\njitter = { kind = \"normal\", ms = 20 }",
            "delay_ms = 50\njitter = { kind = \"laplace\", ms = 20, correlation = 0.3 }",
            "delay_ms = 500\njitter = { kind = \"pareto\", ms = 20, shape = 1.5 }",
            "delay_ms = 500\njitter = { kind = \"pareto\", ms = 20, correlation = 0.7 }",
        ] {
            let c = cfg(text);
            let lb = delay_lower_bound_ns(&c, None, 0);
            let base = c.delay_ms;
            // The documented values (uniform: one ns lower, for rounding).
            let want = match c.jitter.kind {
                JitterKind::None | JitterKind::Pareto => ms_to_ns(base),
                JitterKind::Normal | JitterKind::Laplace => 0,
                JitterKind::Uniform => ms_to_ns(base - uniform_reach_ms(&c)).saturating_sub(1),
            };
            assert_eq!(lb, want, "{text}");
            let d = draws(&c, 8, N);
            let min = d.iter().copied().min().unwrap();
            assert!(min >= lb, "{text}: draw {min} below {lb}");
        }
        // Without correlation the uniform bound is sharp: some draw within 0.1 ms of it.
        let c = cfg("delay_ms = 500\njitter = { kind = \"uniform\", ms = 20 }");
        let min = draws(&c, 8, N).into_iter().min().unwrap();
        assert!(min - delay_lower_bound_ns(&c, None, 0) < MS / 10);
    }

    /// A jitter that goes on from a state as large as `carry_ms` stays within
    /// max(carry, reach), so the carrying bound holds from such a state.
    #[test]
    fn the_carrying_lower_bound_covers_a_carried_jitter_state() {
        let c = cfg("delay_ms = 500\njitter = { kind = \"uniform\", ms = 20, correlation = 0.8 }");
        let reach = uniform_reach_ms(&c); // 60 ms
        for carry in [10.0, 60.0, 200.0, 450.0] {
            let lb = delay_lower_bound_carrying_ns(&c, None, 0, carry);
            assert_eq!(lb, ms_to_ns(500.0 - reach.max(carry)) - 1, "carry {carry}");
            for start in [carry, -carry] {
                let d = draws_from(&c, 9, 20_000, Some(start));
                let min = d.iter().copied().min().unwrap();
                let max = d.iter().copied().max().unwrap();
                assert!(min >= lb, "carry {start}: draw {min} below {lb}");
                // |j| ≤ max(carry, reach) on the other side too.
                assert!(
                    max <= ms_to_ns(500.0 + reach.max(carry)) + 1,
                    "carry {start}"
                );
            }
        }
        // The other kinds do not depend on the carry.
        for text in [
            "delay_ms = 500",
            "delay_ms = 500\njitter = { kind = \"normal\", ms = 20 }",
            "delay_ms = 500\njitter = { kind = \"pareto\", ms = 20 }",
        ] {
            let c = cfg(text);
            assert_eq!(
                delay_lower_bound_carrying_ns(&c, None, 0, 300.0),
                delay_lower_bound_ns(&c, None, 0),
                "{text}"
            );
        }
    }

    #[test]
    fn a_trace_sets_the_delay_and_its_bounds() {
        // Jitter settings are ignored when a trace is given.
        let c = cfg("delay_ms = 9\nrate_hz = 10\njitter = { kind = \"normal\", ms = 30 }");
        let per = DelayTrace::parse("500\n2500\n100").unwrap();
        let m = DelayModel::new(&c, Some(per.clone())).unwrap();
        assert_eq!(m.trace(), Some(&per));
        let mut rng = Rng::new(10);
        let untouched = rng.clone();
        let mut previous = None;
        // Per message: row k mod 3, whatever the time.
        for k in 0..30u64 {
            let got = m.draw_ns(k, 7 * k * MS, &mut rng, &mut previous);
            assert_eq!(got, [500, 2500, 100][(k % 3) as usize] * MS, "message {k}");
        }
        assert_eq!(previous, None);
        assert_eq!(rng.next_u64(), untouched.clone().next_u64());
        assert_eq!(bound_ns_of(&c, Some(&per), 0), 2600 * MS);
        assert_eq!(delay_upper_bound_ns(&c, Some(&per), 12345), 2500 * MS);
        assert_eq!(delay_lower_bound_ns(&c, Some(&per), 12345), 100 * MS);

        // Over time: the value of the last row with t_s <= departure, the first before.
        let c = cfg("");
        let by_time = DelayTrace::parse("t_s,delay_ms\n1,500\n3,2500\n6,1000").unwrap();
        let m = DelayModel::new(&c, Some(by_time.clone())).unwrap();
        let at = |t_ms: u64| m.draw_ns(0, t_ms * MS, &mut Rng::new(0), &mut None) / MS;
        assert_eq!(
            [0, 1000, 2999, 3000, 5999, 6000, 60_000].map(at),
            [500, 500, 500, 2500, 2500, 1000, 1000]
        );
        // Bounds: the value in force above; the smallest from then on below.
        for t_ms in (0..8000).step_by(250) {
            let t = t_ms * MS;
            assert_eq!(bound_ns_of(&c, Some(&by_time), t), at(t_ms) * MS);
            let lb = delay_lower_bound_ns(&c, Some(&by_time), t);
            assert!((t_ms..9000).step_by(100).all(|later| at(later) * MS >= lb));
        }
        assert_eq!(delay_lower_bound_ns(&c, Some(&by_time), 0), 500 * MS);
        assert_eq!(
            delay_lower_bound_ns(&c, Some(&by_time), 4000 * MS),
            1000 * MS
        );
    }

    #[test]
    fn a_named_trace_must_be_passed() {
        let c = cfg("delay_trace = \"traces/x.csv\"");
        assert_eq!(
            DelayModel::new(&c, None).unwrap_err(),
            ChannelError::TraceNotLoaded {
                path: "traces/x.csv".into()
            }
        );
        // The empty path is no trace.
        let m = DelayModel::new(&cfg("delay_trace = \"\"\ndelay_ms = 3"), None).unwrap();
        assert!(m.trace().is_none());
        assert_eq!(m.draw_ns(0, 0, &mut Rng::new(0), &mut None), 3 * MS);
        let t = DelayTrace::parse("4").unwrap();
        let m = DelayModel::new(&c, Some(t)).unwrap();
        assert_eq!(m.draw_ns(0, 0, &mut Rng::new(0), &mut None), 4 * MS);
    }
}
