//! `teleop paper`'s baseline comparison: the eight controllers of [`EIGHT`] (ACGT, AC,
//! CAC, P+d, wave variables, TDPA with and without drift compensation, MMT) and TDPA
//! without its passivity controllers, on the paper's two tasks (free motion at 0 and
//! 0.5 s each way, wall contact at 0, 0.5 and 2 s) and the wall pressed twice at 2 s
//! (`contact-twice.toml`), as figures and a table in
//! `docs/baselines/`. Every run uses the shipped gains (docs/controllers.md, "Controller gains").

use crate::output::figures::{series, RunData, TIME};
use crate::output::plot::{Dash, Figure, Formats, Legend, Line, LinePanel, Panel, YScale};
use crate::studies::jobs::par_map;
use crate::studies::rows::{Row, EIGHT, TDPA_BARE};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;
use teleop_common::metrics::MetricsSpec;
use teleop_common::scenario::Scenario;
use teleop_common::summary::Summary;

/// The controllers compared: the eight of [`EIGHT`], then TDPA with its passivity
/// controllers off (dashed).
const KINDS: [Row; 9] = [
    EIGHT[0], EIGHT[1], EIGHT[2], EIGHT[3], EIGHT[4], EIGHT[5], EIGHT[6], EIGHT[7], TDPA_BARE,
];

/// The six settings: (id, words, scenario text, file stem, overrides).
const TASKS: [(&str, &str, &str, &str, &[&str]); 6] = [
    (
        "free-0",
        "free motion, no delay",
        crate::studies::shipped::FREE,
        "paper-free",
        &["channel.delay_ms=0"],
    ),
    (
        "free-500",
        "free motion, 0.5 s each way",
        crate::studies::shipped::FREE,
        "paper-free",
        &[],
    ),
    (
        "contact-0",
        "wall contact, no delay",
        crate::studies::shipped::CONTACT,
        "paper-contact",
        &[],
    ),
    (
        "contact-500",
        "wall contact, 0.5 s each way",
        crate::studies::shipped::CONTACT_DELAY,
        "paper-contact-delay",
        &[],
    ),
    (
        "contact-2000",
        "wall contact, 2 s each way",
        crate::studies::shipped::CONTACT_DELAY,
        "paper-contact-delay",
        &["channel.delay_ms=2000"],
    ),
    (
        "twice-2000",
        "wall contact twice, 2 s each way",
        crate::studies::shipped::CONTACT_TWICE,
        "contact-twice",
        &[],
    ),
];

struct Run {
    task: usize,
    kind: usize,
    data: RunData,
    summary: Summary,
    /// Master → slave delay in rows (the tracking error's lag).
    lag: usize,
}

/// The scenario of one case.
fn scenario(task: usize, kind: usize) -> Result<Scenario> {
    let (_, _, text, stem, extra) = TASKS[task];
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let sets: Vec<String> = KINDS[kind]
        .overrides()
        .into_iter()
        .chain(extra.iter().map(|s| s.to_string()))
        .collect();
    Scenario::from_toml(text, &sets, stem, Some(base))
        .with_context(|| format!("embedded scenario {stem}.toml with {sets:?}"))
}

/// Runs the 54 simulations, writes the figures and `table.md` into `out`; returns the
/// table.
pub fn study(out: &Path, jobs: usize, formats: Formats) -> Result<String> {
    let mut cases = Vec::new();
    for ti in 0..TASKS.len() {
        for ki in 0..KINDS.len() {
            cases.push((ti, ki, scenario(ti, ki)?));
        }
    }
    let runs: Vec<Result<Run>> = par_map(
        &cases,
        jobs,
        |(ti, ki, scn)| {
            let o = teleop_common::sim::run(scn)
                .with_context(|| format!("running {} {}", TASKS[*ti].0, KINDS[*ki].id))?;
            let name = format!("{} ({})", TASKS[*ti].1, KINDS[*ki].label);
            Ok(Run {
                task: *ti,
                kind: *ki,
                data: RunData::from_output(name, scn, &o)?,
                summary: o.summary,
                lag: MetricsSpec::of(scn).lag_rows,
            })
        },
        || {},
    );
    let runs: Vec<Run> = runs.into_iter().collect::<Result<_>>()?;
    let table = table(&runs);
    crate::output::plot::save_study(out, &figures(&runs), &table, formats)?;
    Ok(table)
}

/// max_j |q_m,j(t − lag) − q_s,j(t)| in degrees, per row (NaN for the first `lag` rows):
/// the sync error for `lag` 0, the delay-compensated tracking error otherwise.
fn error(d: &RunData, lag: usize) -> Vec<f64> {
    let n = d.master.t.len().min(d.slave.t.len());
    (0..n)
        .map(|i| match i.checked_sub(lag) {
            Some(k) => (0..2)
                .map(|j| (d.master.q[j][k] - d.slave.q[j][i]).abs().to_degrees())
                .fold(
                    0.0,
                    |a: f64, b| if b.is_nan() { f64::NAN } else { a.max(b) },
                ),
            None => f64::NAN,
        })
        .collect()
}

fn figures(runs: &[Run]) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    for (ti, (id, words, ..)) in TASKS.iter().enumerate() {
        let panel = |title: &str, y: &str, lag: &dyn Fn(&Run) -> usize| {
            let lines = runs
                .iter()
                .filter(|r| r.task == ti)
                .map(|r| {
                    let Row { label, color, .. } = KINDS[r.kind];
                    let e = error(&r.data, lag(r));
                    let n = e.len();
                    let dash = if r.kind == KINDS.len() - 1 {
                        Dash::Dashed
                    } else {
                        Dash::Solid
                    };
                    Line::new(label, color, dash, series(&r.data.slave.t[..n], &e, |v| v))
                })
                .collect();
            Panel::Lines(LinePanel {
                title: title.into(),
                x_label: TIME.into(),
                y_label: y.into(),
                lines,
                y_scale: YScale::Log { floor: 1e-3 },
                legend: Legend::UpperRight,
            })
        };
        out.push((
            format!("baselines_{id}"),
            Figure::row(
                Some(format!("Eight controllers, {words}")),
                vec![
                    panel(
                        "(a) sync error max_j |q_m,j(t) − q_s,j(t)|",
                        "sync error [°] (log)",
                        &|_| 0,
                    ),
                    panel(
                        "(b) tracking error max_j |q_m,j(t − T) − q_s,j(t)|",
                        "tracking error [°] (log)",
                        &|r: &Run| r.lag,
                    ),
                ],
            ),
        ));
    }
    out
}

fn f(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        Some(_) => "NaN".into(),
        None => "—".into(),
    }
}

fn table(runs: &[Run]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Eight controllers on the paper's tasks\n\n\
         Written by `teleop paper` (in-process `teleop sim` of each case; the same runs by \
         hand: `teleop sim --scenario deploy/scenarios/<file> --set controller.kind=<kind>`). \
         Every controller runs with its shipped gains, chosen by one rule (docs/controllers.md, \
         \"Controller gains\"). `wave` is wave variables with wave integrals; \
         `TDPA, controllers off` is the same position–force coupling with \
         `controller.tdpa.passivity_control=false`.\n\n\
         `TDPA, drift compensation` adds `controller.tdpa.drift_compensation=true`; `MMT` is \
         model-mediated teleoperation.\n\n\
         Columns: settle(2°) and settle(0.2°) of the sync error q_m(t) − q_s(t) (— never); \
         the delay-compensated tracking error q_m(t − T) − q_s(t), RMS and at the end (the \
         position drift); the force tracking error |F_h(t) + F_e(t − T)| RMS in contact \
         (MMT: |F_h(t − T) + F_e(t)|, its slave applies what the operator felt); \
         the energy the channel generated through both ports (positive: active); the energy \
         the passivity controllers dissipated; the peak contact force; the first time the \
         slave touched the wall; MMT's model error at the end, offset |d̂ − d| and \
         stiffness |k̂ − k|/k. DIV: a plant state went non-finite at that time.\n"
    );
    for (ti, (id, words, _, stem, extra)) in TASKS.iter().enumerate() {
        let sets: String = extra.iter().map(|s| format!(" --set {s}")).collect();
        let _ = writeln!(
            t,
            "## {words} (`{id}`: `{stem}.toml`{sets})\n\n\
             | controller | settle(2°) s | settle(0.2°) s | tracking RMS ° | drift at end ° | force RMS N | channel energy J | PC dissipated J | peak force N | wall reached s | model error d mm, k % |\n\
             |---|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in runs.iter().filter(|r| r.task == ti) {
            let m = &r.summary.metrics;
            let label = KINDS[r.kind].label;
            if let Some(at) = r.summary.diverged_at_s {
                let _ = writeln!(
                    t,
                    "| {label} | DIV at {at:.3} s | | | | | {} | {} | | | |",
                    f(m.channel_energy_j, 1),
                    f(m.pc_dissipated_j, 2)
                );
                continue;
            }
            let _ = writeln!(
                t,
                "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                f(m.settle_2deg_s, 3),
                f(m.settle_0_2deg_s, 3),
                f(m.tracking_rms_deg, 3),
                f(m.drift_end_deg, 4),
                f(m.force_tracking_rms_n, 2),
                f(m.channel_energy_j, 2),
                f(m.pc_dissipated_j, 2),
                f(Some(m.peak_contact_force_n), 1),
                f(m.wall_reached_s, 3),
                match (m.model_position_error_m, m.model_stiffness_error) {
                    (Some(d), Some(k)) => format!("{:.2e}, {:.2e}", 1e3 * d, 1e2 * k),
                    _ => "—".into(),
                },
            );
        }
        let _ = writeln!(t, "\n![{words}](baselines_{id}.png)\n");
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_baseline_case_loads_with_its_overrides() {
        for ti in 0..TASKS.len() {
            for (ki, row) in KINDS.iter().enumerate() {
                let s = scenario(ti, ki).expect("loads");
                let id = row.id;
                let kind = id.trim_end_matches("-bare").trim_end_matches("-drift");
                assert_eq!(s.controller.kind.name(), kind);
                assert_eq!(s.controller.tdpa.passivity_control, id != "tdpa-bare");
                assert_eq!(s.controller.tdpa.drift_compensation, id == "tdpa-drift");
            }
        }
        // Eight distinct rows, and the diagnostic one last.
        let mut ids: Vec<&str> = KINDS.iter().map(|r| r.id).collect();
        assert_eq!(ids.pop(), Some("tdpa-bare"));
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 8);
    }
}
