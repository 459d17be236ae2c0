//! Stage 2 of the pipeline ([`super::pipeline`]): loss ([`LossConfig`]), drawn once per
//! message leaving the rate limiter, after its delay draw (so the loss settings do not
//! shift the delays). Bernoulli losses are independent; a Gilbert–Elliott chain makes
//! them come in bursts.

use super::config::{LossConfig, LossKind};
use crate::rng::Rng;

#[derive(Debug)]
pub(super) enum LossModel {
    None,
    Bernoulli {
        p: f64,
    },
    GilbertElliott {
        p: f64,
        r: f64,
        loss_good: f64,
        loss_bad: f64,
        bad: bool,
    },
}

impl LossModel {
    /// The model `cfg` asks for; a Gilbert–Elliott chain keeps its state `bad` when it
    /// stays one.
    pub(super) fn new(l: &LossConfig, bad: bool) -> Self {
        match l.kind {
            LossKind::None => LossModel::None,
            LossKind::Bernoulli => LossModel::Bernoulli { p: l.p },
            LossKind::GilbertElliott => LossModel::GilbertElliott {
                p: l.p,
                r: l.r,
                loss_good: 1.0 - l.k,
                loss_bad: 1.0 - l.h,
                bad,
            },
        }
    }

    pub(super) fn is_bad(&self) -> bool {
        matches!(self, LossModel::GilbertElliott { bad: true, .. })
    }

    pub(super) fn is_lost(&mut self, rng: &mut Rng) -> bool {
        match self {
            LossModel::None => false,
            LossModel::Bernoulli { p } => rng.bernoulli(*p),
            LossModel::GilbertElliott {
                p,
                r,
                loss_good,
                loss_bad,
                bad,
            } => {
                // Two draws per message whatever happens (see `Rng`), netem's order: the
                // loss depends on the state the message finds, then the chain moves.
                let lost = rng.bernoulli(if *bad { *loss_bad } else { *loss_good });
                let flip = rng.bernoulli(if *bad { *r } else { *p });
                if flip {
                    *bad = !*bad;
                }
                lost
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::channel::ChannelConfig;

    const N: usize = 100_000;

    /// The loss settings of a direction's TOML table.
    fn loss(toml_text: &str) -> LossConfig {
        let c: ChannelConfig = toml::from_str(toml_text).expect("valid channel TOML");
        c.validate().expect("valid settings");
        c.loss
    }

    fn gilbert_elliott(p: f64, r: f64, h: f64, k: f64) -> LossConfig {
        loss(&format!(
            "loss = {{ kind = \"gilbert_elliott\", p = {p}, r = {r}, h = {h}, k = {k} }}"
        ))
    }

    /// `n` loss draws of a fresh model (starting in Good unless `bad`).
    fn losses(l: &LossConfig, bad: bool, seed: u64, n: usize) -> Vec<bool> {
        let mut m = LossModel::new(l, bad);
        let mut rng = Rng::new(seed);
        (0..n).map(|_| m.is_lost(&mut rng)).collect()
    }

    fn rate(xs: &[bool]) -> f64 {
        xs.iter().filter(|&&x| x).count() as f64 / xs.len() as f64
    }

    /// Lengths of the maximal runs of `true`.
    fn runs(xs: &[bool]) -> Vec<usize> {
        let mut out = Vec::new();
        let mut run = 0;
        for &x in xs {
            if x {
                run += 1;
            } else if run > 0 {
                out.push(run);
                run = 0;
            }
        }
        if run > 0 {
            out.push(run);
        }
        out
    }

    fn mean(xs: &[usize]) -> f64 {
        xs.iter().sum::<usize>() as f64 / xs.len() as f64
    }

    #[test]
    fn no_loss_never_loses_and_draws_nothing() {
        let l = loss("");
        let mut m = LossModel::new(&l, true);
        assert!(!m.is_bad());
        let mut rng = Rng::new(1);
        let untouched = rng.clone();
        assert!((0..1000).all(|_| !m.is_lost(&mut rng)));
        assert_eq!(rng.next_u64(), untouched.clone().next_u64());
    }

    #[test]
    fn bernoulli_loses_a_fraction_p() {
        for (i, p) in [0.001, 0.05, 0.3, 0.5, 0.9].into_iter().enumerate() {
            let l = loss(&format!("loss = {{ kind = \"bernoulli\", p = {p} }}"));
            let got = rate(&losses(&l, false, 10 + i as u64, N));
            // 4 standard deviations of the binomial fraction.
            let tol = 4.0 * (p * (1.0 - p) / N as f64).sqrt();
            assert!((got - p).abs() < tol, "p {p}: lost {got} ± {tol}");
        }
    }

    #[test]
    fn bernoulli_zero_never_loses_and_one_always_does() {
        let never = loss("loss = { kind = \"bernoulli\", p = 0 }");
        assert!(losses(&never, false, 2, N).iter().all(|&x| !x));
        let always = loss("loss = { kind = \"bernoulli\", p = 1 }");
        assert!(losses(&always, false, 2, N).iter().all(|&x| x));
        // A Bernoulli model has no bad state, whatever it is built with.
        assert!(!LossModel::new(&always, true).is_bad());
    }

    /// Bernoulli takes one draw per message (`Rng::bernoulli`), Gilbert–Elliott two
    /// "whatever happens", so the stream position depends only on the message count.
    #[test]
    fn each_message_takes_a_fixed_number_of_draws() {
        for (l, per_message) in [
            (loss("loss = { kind = \"bernoulli\", p = 0.3 }"), 1),
            (gilbert_elliott(0.1, 0.3, 0.2, 0.9), 2),
            (gilbert_elliott(1.0, 1.0, 0.0, 1.0), 2),
        ] {
            let mut m = LossModel::new(&l, false);
            let mut rng = Rng::new(3);
            let mut replica = rng.clone();
            for _ in 0..1000 {
                m.is_lost(&mut rng);
                for _ in 0..per_message {
                    replica.next_u64();
                }
            }
            assert_eq!(rng.next_u64(), replica.next_u64(), "{l:?}");
        }
    }

    /// The long-run loss rate is π_B(1 − h) + π_G(1 − k), π_B = p/(p + r). Successive
    /// losses are correlated through the chain: with λ = 1 − p − r,
    /// n·Var(mean) → m(1 − m) + 2 π_B π_G (l_B − l_G)² λ/(1 − λ); checked to 4 standard
    /// deviations of that. (The start in Good biases the mean by about
    /// π_B (l_B − l_G)/((1 − λ) n), under 1e-4 here.)
    #[test]
    fn gilbert_elliott_loss_rate_is_the_stationary_mix() {
        for (i, (p, r, h, k)) in [
            (0.05, 0.3, 0.2, 0.99),
            (0.01, 0.1, 0.0, 1.0),
            (0.2, 0.5, 0.5, 0.9),
            (0.3, 0.3, 0.1, 0.7),
        ]
        .into_iter()
        .enumerate()
        {
            let got = rate(&losses(
                &gilbert_elliott(p, r, h, k),
                false,
                20 + i as u64,
                N,
            ));
            let pi_b = p / (p + r);
            let pi_g = 1.0 - pi_b;
            let (lb, lg) = (1.0 - h, 1.0 - k);
            let m = pi_b * lb + pi_g * lg;
            let lambda = 1.0 - p - r;
            let var1 =
                m * (1.0 - m) + 2.0 * pi_b * pi_g * (lb - lg).powi(2) * lambda / (1.0 - lambda);
            let tol = 4.0 * (var1 / N as f64).sqrt();
            assert!(
                (got - m).abs() < tol,
                "{:?}: rate {got}, expected {m} ± {tol}",
                (p, r, h, k)
            );
        }
    }

    /// Gilbert (defaults h = 0, k = 1): a loss run is a stay in Bad, geometric with mean
    /// 1/r (variance (1 − r)/r²), a gap a stay in Good, mean 1/p; independent losses at
    /// the same rate m would have runs of mean 1/(1 − m).
    #[test]
    fn gilbert_losses_come_in_bursts_of_mean_one_over_r() {
        let (p, r) = (0.02, 0.2);
        let lost = losses(
            &loss("loss = { kind = \"gilbert_elliott\", p = 0.02, r = 0.2 }"),
            false,
            30,
            N,
        );
        let loss_runs = runs(&lost);
        let gaps = runs(&lost.iter().map(|x| !x).collect::<Vec<_>>());
        // 4 standard errors of the mean of the observed number of geometric runs.
        let se = |q: f64, count: usize| ((1.0 - q) / (q * q) / count as f64).sqrt();
        let run = mean(&loss_runs);
        assert!(
            (run - 1.0 / r).abs() < 4.0 * se(r, loss_runs.len()),
            "mean loss run {run} of {}",
            loss_runs.len()
        );
        // The first gap is cut by the start and the last by the end: leave them out.
        let inner = &gaps[1..gaps.len() - 1];
        let gap = mean(inner);
        assert!(
            (gap - 1.0 / p).abs() < 4.0 * se(p, inner.len()),
            "mean gap {gap} of {}",
            inner.len()
        );
        let m = rate(&lost);
        assert!(
            run > 1.0 / (1.0 - m),
            "run {run}, independent {}",
            1.0 / (1.0 - m)
        );
    }

    /// With partial losses in each state the runs are still longer than independent
    /// losses at the same rate give. In the long run the mean run length is
    /// 1/(1 − q), q = P(lost | previous lost) = Σ π_s l_s Σ P(s→s') l_s' / m; about
    /// 7 000 runs here, so 10 % is many standard errors.
    #[test]
    fn gilbert_elliott_losses_come_in_bursts() {
        let (p, r, h, k) = (0.05, 0.25, 0.3, 0.98);
        let lost = losses(&gilbert_elliott(p, r, h, k), false, 31, N);
        let m = rate(&lost);
        let run = mean(&runs(&lost));
        let independent = 1.0 / (1.0 - m);
        assert!(run > independent, "run {run}, independent {independent}");
        let pi_b = p / (p + r);
        let pi_g = 1.0 - pi_b;
        let (lb, lg) = (1.0 - h, 1.0 - k);
        let both = pi_b * lb * ((1.0 - r) * lb + r * lg) + pi_g * lg * ((1.0 - p) * lg + p * lb);
        let q = both / (pi_b * lb + pi_g * lg);
        let want = 1.0 / (1.0 - q);
        assert!((run / want - 1.0).abs() < 0.1, "run {run}, expected {want}");
    }

    #[test]
    fn the_bad_starting_state_is_honoured() {
        let l = loss("loss = { kind = \"gilbert_elliott\", p = 0.01, r = 0.25 }");
        assert!(LossModel::new(&l, true).is_bad());
        assert!(!LossModel::new(&l, false).is_bad());
        // Gilbert: the first message is lost iff the chain starts in Bad, and the first
        // loss run from Bad is a stay in Bad, mean 1/r = 4 (variance (1 − r)/r² = 12;
        // 4 standard errors over 20 000 starts).
        let starts = 20_000;
        let mut first_runs = Vec::new();
        for seed in 0..starts {
            let from_bad = losses(&l, true, seed, 200);
            assert!(from_bad[0], "seed {seed}");
            first_runs.push(from_bad.iter().take_while(|&&x| x).count());
            assert!(!losses(&l, false, seed, 1)[0], "seed {seed}");
        }
        let got = mean(&first_runs);
        let tol = 4.0 * (12.0 / starts as f64).sqrt();
        assert!((got - 4.0).abs() < tol, "first run {got} ± {tol}");
    }

    /// "The loss depends on the state the message finds": with h = 0, k = 1 a message is
    /// lost exactly when the chain is in Bad as it departs.
    #[test]
    fn is_bad_is_the_state_each_message_finds() {
        let l = loss("loss = { kind = \"gilbert_elliott\", p = 0.05, r = 0.3 }");
        let mut m = LossModel::new(&l, false);
        let mut rng = Rng::new(40);
        let mut visited = [false; 2];
        for _ in 0..N {
            let bad = m.is_bad();
            visited[usize::from(bad)] = true;
            assert_eq!(m.is_lost(&mut rng), bad);
        }
        assert_eq!(visited, [true, true]);
    }
}
