//! `teleop bench --what controllers`: one side's control step for each of the seven controllers
//! against ACGT.

use super::*;

/// One side's step for each controller: both sides of paper-free (free arms) and of
/// paper-contact (the hand and the wall), 10 000 steps each, exchanging their samples
/// directly (the channel is not part of a side's step), interleaved over `runs` rounds.
pub(super) fn bench_controllers(runs: usize) -> Result<()> {
    use teleop_common::control::ControllerKind;
    use teleop_common::side::Side;
    use teleop_common::who::Role;
    let runs = runs.max(1);
    let tasks = [
        ("paper-free", crate::studies::shipped::FREE),
        ("paper-contact", crate::studies::shipped::CONTACT),
    ];
    println!(
        "one side's control step (measure, control, log row, RK4 integrate), 10 000 steps × 2 sides, {runs} rounds:"
    );
    for (name, text) in tasks {
        let scns = ControllerKind::ALL
            .iter()
            .map(|k| {
                let set = k.set();
                teleop_common::scenario::Scenario::from_toml(text, &[set], name, None)
                    .with_context(|| format!("{name} with {}", k.name()))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut times: Vec<Vec<Duration>> = vec![Vec::with_capacity(runs); scns.len()];
        for _ in 0..runs {
            for (i, scn) in scns.iter().enumerate() {
                let (m, s) = (Side::new(scn, Role::Master), Side::new(scn, Role::Slave));
                times[i].push(side_steps(m, s, scn.steps().min(10_000)));
            }
        }
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        let med: Vec<(f64, f64)> = times
            .into_iter()
            .map(|mut v| {
                v.sort();
                (us(v[0]), us(v[v.len() / 2]))
            })
            .collect();
        let base = med[0].1;
        for (k, (min, m)) in ControllerKind::ALL.iter().zip(&med) {
            println!(
                "  {name} {:>4}: min {min:.3} µs, median {m:.3} µs per side step ({:.2}× ACGT's median)",
                k.name(),
                m / base
            );
        }
    }
    Ok(())
}
