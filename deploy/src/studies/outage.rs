//! `teleop paper`'s outage study: the eight controllers of [`EIGHT`] through the same
//! delay step and link outage (`deploy/scenarios/outage.toml`, free motion, and `outage-contact.toml`,
//! wall contact), as figures and a table in `docs/outage/`.

use crate::output::figures::RunData;
use crate::output::plot::{Dash, Figure, Formats, Legend, Line, LinePanel, Panel, YScale};
use crate::studies::jobs::par_map;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;
use teleop_common::scenario::Scenario;
use teleop_common::summary::Summary;

use crate::studies::shipped::{OUTAGE as FREE, OUTAGE_CONTACT as CONTACT};

use crate::studies::rows::{Row, EIGHT};
use plotters::style::RGBColor;
use teleop_common::control::ControllerKind;

/// The controllers compared.
const KINDS: [Row; 8] = EIGHT;

/// The two tasks: (id, scenario text, file stem, words, first change at).
const TASKS: [(&str, &str, &str, &str, f64); 2] = [
    (
        "free",
        FREE,
        "outage",
        "free motion: delay 0.5 → 1.5 s at 3 s, master → slave outage 6–8 s",
        3.0,
    ),
    (
        "contact",
        CONTACT,
        "outage-contact",
        "wall contact: delay 0.5 → 1.0 s at 1.5 s, outage both ways 2.5–4.5 s",
        1.5,
    ),
];

struct Run {
    task: usize,
    kind: usize,
    data: RunData,
    summary: Summary,
}

/// Runs the 16 simulations, writes the figures and `table.md` into `out`; returns the table.
pub fn study(out: &Path, jobs: usize, formats: Formats) -> Result<String> {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut cases = Vec::new();
    for (ti, (_, text, stem, _, _)) in TASKS.iter().enumerate() {
        for (ki, row) in KINDS.iter().enumerate() {
            let scn = Scenario::from_toml(text, &row.overrides(), stem, Some(base.clone()))
                .with_context(|| format!("embedded scenario {stem}.toml"))?;
            cases.push((ti, ki, scn));
        }
    }
    let runs: Vec<Result<Run>> = par_map(
        &cases,
        jobs,
        |(ti, ki, scn)| {
            let o = teleop_common::sim::run(scn)
                .with_context(|| format!("running {} {}", TASKS[*ti].0, KINDS[*ki].id))?;
            let name = format!("{} ({})", TASKS[*ti].0, KINDS[*ki].label);
            Ok(Run {
                task: *ti,
                kind: *ki,
                data: RunData::from_output(name, scn, &o)?,
                summary: o.summary,
            })
        },
        || {},
    );
    let runs: Vec<Run> = runs.into_iter().collect::<Result<_>>()?;
    let table = table(&runs);
    crate::output::plot::save_study(out, &figures(&runs), &table, formats)?;
    Ok(table)
}

/// max_j |q_m,j − q_s,j| in degrees, per row.
fn sync_error(d: &RunData) -> Vec<f64> {
    let n = d.master.t.len().min(d.slave.t.len());
    (0..n)
        .map(|i| {
            (0..2)
                .map(|j| (d.master.q[j][i] - d.slave.q[j][i]).abs().to_degrees())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// max_k |θ̂_k − θ_k| / min_k θ_k of the slave, percent, per row.
fn param_error(d: &RunData) -> Vec<f64> {
    let min = d.theta.iter().copied().fold(f64::INFINITY, f64::min);
    (0..d.slave.t.len())
        .map(|i| {
            100.0
                * (0..3)
                    .map(|k| (d.slave.theta[k][i] - d.theta[k]).abs())
                    .fold(0.0, f64::max)
                / min
        })
        .collect()
}

fn line(label: &str, color: RGBColor, t: &[f64], v: &[f64]) -> Line {
    let pts: Vec<(f64, f64)> = t.iter().zip(v).map(|(&t, &v)| (t, v)).collect();
    Line::new(
        label,
        color,
        Dash::Solid,
        crate::output::plot::decimate(&pts, 800),
    )
}

fn figures(runs: &[Run]) -> Vec<(String, Figure)> {
    let of = |task: usize| runs.iter().filter(move |r| r.task == task);
    let panel =
        |task: usize, title: String, y: &str, scale: YScale, f: &dyn Fn(&RunData) -> Vec<f64>| {
            Panel::Lines(LinePanel {
                title,
                x_label: "time t [s]".into(),
                y_label: y.into(),
                lines: of(task)
                    .map(|r| {
                        let v = f(&r.data);
                        line(
                            KINDS[r.kind].label,
                            KINDS[r.kind].color,
                            &r.data.slave.t[..v.len()],
                            &v,
                        )
                    })
                    .collect(),
                y_scale: scale,
                legend: Legend::UpperRight,
            })
        };
    // One panel per task, both tasks in a row.
    let both = |title: &str, y: &str, scale: YScale, f: &dyn Fn(&RunData) -> Vec<f64>| {
        Figure::row(
            Some(title.into()),
            (0..TASKS.len())
                .map(|t| panel(t, TASKS[t].3.into(), y, scale, f))
                .collect(),
        )
    };
    let sync = both(
        "Synchronization error through a delay step and an outage",
        "max |q_m − q_s| [°] (log)",
        YScale::Log { floor: 1e-4 },
        &sync_error,
    );
    let params = both(
        "Slave parameter error through a delay step and an outage (P+d, wave, TDPA and MMT do not adapt)",
        "slave max |θ̂ − θ| / min θ [%] (log)",
        YScale::Log { floor: 1e-3 },
        &param_error,
    );
    let force = Figure::single(panel(
        1,
        format!("Contact force on the slave, {}", TASKS[1].3),
        "|F| [N]",
        YScale::Linear,
        &|d: &RunData| {
            d.force[0]
                .iter()
                .zip(&d.force[1])
                .map(|(x, y)| x.hypot(*y))
                .collect()
        },
    ));
    vec![
        ("outage_sync_error".into(), sync),
        ("outage_param_error".into(), params),
        ("outage_contact_force".into(), force),
    ]
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("—".into(), f)
}

fn table(runs: &[Run]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Through a delay step and an outage: eight controllers\n\nWritten by `teleop paper` (`deploy/src/studies/outage.rs`) from `teleop sim` runs of\n`deploy/scenarios/outage.toml` and `outage-contact.toml` with `--set controller.kind=K`\n(TDPA, drift compensation: and `--set controller.tdpa.drift_compensation=true`); each with its\nshipped gains (the position–position family's contact runs: λ = 5), the same seeded channel.\nSync error after = max over t ≥ the first change; RMS over the same rows. The safe\nbehaviour (`safe.margin_ms`: 1000 free, 200 contact) drops the held sample once it is\nolder than the bound in force plus the margin. Parameter errors: — for wave variables,\nTDPA and MMT, which hold no estimate (P+d's is its frozen θ̂0).\n"
    );
    for (ti, (_, _, stem, words, from)) in TASKS.iter().enumerate() {
        let _ = writeln!(s, "## {stem}.toml — {words}\n");
        let _ = writeln!(
            s,
            "| controller | settle(0.2°) s | sync error max after {from} s ° | RMS after ° | end ° | slave param error end | master param error end | peak contact force N | contact s | safe entries m/s | safe steps m/s |\n|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in runs.iter().filter(|r| r.task == ti) {
            let e = sync_error(&r.data);
            let after: Vec<f64> = r
                .data
                .slave
                .t
                .iter()
                .zip(&e)
                .filter(|(t, _)| **t >= *from)
                .map(|(_, e)| *e)
                .collect();
            let max = after.iter().copied().fold(0.0, f64::max);
            let rms = (after.iter().map(|v| v * v).sum::<f64>() / after.len().max(1) as f64).sqrt();
            let m = &r.summary.metrics;
            // Wave variables, TDPA and MMT hold no parameter estimate at all.
            let estimates = !matches!(
                KINDS[r.kind].kind,
                ControllerKind::Wave | ControllerKind::Tdpa | ControllerKind::Mmt
            );
            let pct = |v: Option<f64>| match estimates {
                true => opt(v, |x| format!("{:.2} %", 100.0 * x)),
                false => "—".into(),
            };
            let _ = writeln!(
                s,
                "| {} | {} | {max:.3} | {rms:.3} | {} | {} | {} | {:.1} | {:.2} | {}/{} | {}/{} |",
                KINDS[r.kind].label,
                opt(m.settle_0_2deg_s, |x| format!("{x:.3}")),
                opt(m.sync_error_end_deg, |x| format!("{x:.4}")),
                pct(m.param_error_slave_end),
                pct(m.param_error_master_end),
                m.peak_contact_force_n,
                m.contact_time_s,
                r.summary.master_safe.entries,
                r.summary.slave_safe.entries,
                r.summary.master_safe.steps,
                r.summary.slave_safe.steps,
            );
        }
        let _ = writeln!(s);
    }
    s
}
