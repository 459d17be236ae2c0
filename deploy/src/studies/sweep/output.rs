//! What a sweep writes: `results.csv`, `results.md` and the heat maps.

use super::*;

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

/// A CSV field: quoted when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

const CSV_METRICS: [&str; 32] = [
    "scenario",
    "controller",
    "settle_2deg_s",
    "settle_0_2deg_s",
    "sync_error_at_1_8s_deg",
    "sync_error_end_deg",
    "sync_error_max_deg",
    "param_error_master_at_2s",
    "param_error_slave_at_2s",
    "param_error_master_end",
    "param_error_slave_end",
    "peak_contact_force_n",
    "contact_time_s",
    "tracking_rms_deg",
    "tracking_max_deg",
    "drift_end_deg",
    "force_tracking_rms_n",
    "port_energy_master_j",
    "port_energy_slave_j",
    "channel_energy_j",
    "pc_dissipated_j",
    "wall_reached_s",
    "model_position_error_m",
    "model_stiffness_error",
    "lost_to_slave",
    "lost_to_master",
    "did_not_settle",
    "diverged",
    "diverged_at_s",
    "run_s",
    "error",
    "point_dir",
];

/// `dirs`: whether point directories were written (their path goes in `point_dir`).
pub(super) fn results_csv(
    axes: &[Axis],
    rows: &[(&Point, &std::result::Result<Outcome, String>)],
    dirs: bool,
) -> String {
    let dir_of = |p: &Point| {
        if dirs {
            format!("points/{:04}", p.index)
        } else {
            String::new()
        }
    };
    let mut out = String::from("point");
    for a in axes {
        out.push(',');
        out.push_str(&csv_field(&a.key));
    }
    for m in CSV_METRICS {
        out.push(',');
        out.push_str(m);
    }
    out.push('\n');
    for (p, o) in rows {
        let mut f: Vec<String> = vec![p.index.to_string()];
        f.extend(
            axes.iter()
                .zip(&p.coords)
                .map(|(a, &c)| a.values[c].clone()),
        );
        match o {
            Ok(o) => {
                let s = &o.summary;
                let m = &s.metrics;
                let kind = serde_json::to_value(s.controller)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default();
                f.extend([
                    s.scenario.clone(),
                    kind,
                    opt(m.settle_2deg_s),
                    opt(m.settle_0_2deg_s),
                    opt(m.sync_error_at_1_8s_deg),
                    opt(m.sync_error_end_deg),
                    format!("{}", m.sync_error_max_deg),
                    opt(m.param_error_master_at_2s),
                    opt(m.param_error_slave_at_2s),
                    opt(m.param_error_master_end),
                    opt(m.param_error_slave_end),
                    format!("{}", m.peak_contact_force_n),
                    format!("{}", m.contact_time_s),
                    opt(m.tracking_rms_deg),
                    opt(m.tracking_max_deg),
                    opt(m.drift_end_deg),
                    opt(m.force_tracking_rms_n),
                    opt(m.port_energy_master_j),
                    opt(m.port_energy_slave_j),
                    opt(m.channel_energy_j),
                    opt(m.pc_dissipated_j),
                    opt(m.wall_reached_s),
                    opt(m.model_position_error_m),
                    opt(m.model_stiffness_error),
                    s.channel_to_slave.lost.to_string(),
                    s.channel_to_master.lost.to_string(),
                    (m.settle_0_2deg_s.is_none()).to_string(),
                    diverged(s).to_string(),
                    opt(s.diverged_at_s),
                    format!("{:.3}", o.seconds),
                    String::new(),
                    dir_of(p),
                ]);
            }
            Err(e) => {
                f.extend(std::iter::repeat_n(String::new(), CSV_METRICS.len() - 2));
                f.push(e.replace('\n', " | "));
                f.push(dir_of(p));
            }
        }
        let line: Vec<String> = f.iter().map(|s| csv_field(s)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// Heat-map figures and the matching markdown pivot tables.
pub(crate) struct HeatOutput {
    pub(super) figures: Vec<(String, Figure)>,
    pub(super) tables: Vec<String>,
}

fn cell_text(c: &Cell, decimals: usize) -> String {
    match c {
        Cell::Value(v) => format!("{v:.decimals$}"),
        Cell::Missing(why) => why.clone(),
    }
}

/// A file-name-safe version of a key or value.
fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || ".-_=".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// For every pair of axes, one heat map per combination of the other axes' values (all
/// on one colour scale, in one figure, so controllers compare at a glance). With three
/// or more axes `controller.kind` is never a map axis: it is what the maps are per.
pub(super) fn heat_maps(
    axes: &[Axis],
    rows: &[(&Point, &std::result::Result<Outcome, String>)],
    metric: Metric,
) -> HeatOutput {
    let mut out = HeatOutput {
        figures: Vec::new(),
        tables: Vec::new(),
    };
    let decimals = match metric {
        Metric::ParamEnd => 1,
        _ => 2,
    };
    let n = axes.len();
    let faceted = |k: usize| n >= 3 && axes[k].key == "controller.kind";
    let mapped: Vec<usize> = (0..n).filter(|&k| !faceted(k)).collect();
    let mut pairs: Vec<(usize, Option<usize>)> = Vec::new();
    if mapped.len() == 1 {
        pairs.push((mapped[0], None));
    }
    for (i, &a) in mapped.iter().enumerate() {
        for &b in &mapped[i + 1..] {
            pairs.push((a, Some(b)));
        }
    }
    let by_coords = |coords: &[usize]| {
        rows.iter()
            .find(|(p, _)| p.coords == coords)
            .map(|(_, o)| *o)
    };
    for (ya, xb) in pairs {
        // The other axes: one panel per combination of their values.
        let others: Vec<usize> = (0..n).filter(|&k| k != ya && Some(k) != xb).collect();
        let combos: usize = others.iter().map(|&k| axes[k].values.len()).product();
        let (x_ticks, x_label) = match xb {
            Some(b) => (axes[b].values.clone(), axes[b].key.clone()),
            None => (vec![String::new()], String::new()),
        };
        let mut panels = Vec::new();
        for combo in 0..combos {
            let mut rest = combo;
            let mut fixed = vec![0usize; n];
            for &k in others.iter().rev() {
                fixed[k] = rest % axes[k].values.len();
                rest /= axes[k].values.len();
            }
            let facet: Vec<String> = others
                .iter()
                .map(|&k| format!("{}={}", axes[k].key, axes[k].values[fixed[k]]))
                .collect();
            let mut cells = Vec::new();
            for yi in 0..axes[ya].values.len() {
                let mut row = Vec::new();
                for xi in 0..x_ticks.len() {
                    let mut c = fixed.clone();
                    c[ya] = yi;
                    if let Some(b) = xb {
                        c[b] = xi;
                    }
                    row.push(by_coords(&c).map_or(Cell::Missing("ERR".into()), |o| metric.cell(o)));
                }
                cells.push(row);
            }
            // Markdown pivot: rows = first axis, columns = second.
            let mut t = String::new();
            let head = if facet.is_empty() {
                String::new()
            } else {
                format!(" — {}", facet.join(", "))
            };
            let _ = writeln!(t, "#### {} [{}]{head}\n", metric.title(), metric.unit());
            let _ = writeln!(
                t,
                "| {} \\ {} | {} |",
                axes[ya].key,
                if x_label.is_empty() {
                    "value"
                } else {
                    &x_label
                },
                x_ticks
                    .iter()
                    .map(|v| if v.is_empty() {
                        metric.slug().to_string()
                    } else {
                        v.clone()
                    })
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
            let _ = writeln!(t, "|---|{}", "---|".repeat(x_ticks.len()));
            for (yi, row) in cells.iter().enumerate() {
                let vals: Vec<String> = row.iter().map(|c| cell_text(c, decimals)).collect();
                let _ = writeln!(t, "| {} | {} |", axes[ya].values[yi], vals.join(" | "));
            }
            out.tables.push(t);
            panels.push(HeatPanel {
                title: if facet.is_empty() {
                    metric.title().to_string()
                } else {
                    facet.join(", ")
                },
                x_label: x_label.clone(),
                y_label: axes[ya].key.clone(),
                x_ticks: x_ticks.clone(),
                y_ticks: axes[ya].values.clone(),
                cells,
                unit: format!("{} [{}]", metric.title(), metric.unit()),
                decimals,
                range: None,
            });
        }
        // One colour scale across the panels of a figure.
        let vals = panels
            .iter()
            .flat_map(|p| p.cells.iter().flatten())
            .filter_map(|c| match c {
                Cell::Value(v) if v.is_finite() => Some(*v),
                _ => None,
            });
        let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let range = (lo.is_finite() && hi.is_finite()).then_some((lo, hi));
        for p in &mut panels {
            p.range = range;
        }
        let stem_base = match xb {
            Some(b) => format!(
                "heatmap_{}_{}_x_{}",
                metric.slug(),
                slug(&axes[ya].key),
                slug(&axes[b].key)
            ),
            None => format!("heatmap_{}_{}", metric.slug(), slug(&axes[ya].key)),
        };
        // At most 16 panels a figure; more spill into numbered files.
        let chunks: Vec<Vec<HeatPanel>> = panels.chunks(16).map(<[HeatPanel]>::to_vec).collect();
        let many = chunks.len() > 1;
        for (ci, chunk) in chunks.into_iter().enumerate() {
            let cols = if chunk.len() >= 4 {
                2
            } else {
                chunk.len().max(1)
            }
            .min(4);
            let cols = if chunk.len() > 8 { 4 } else { cols };
            let rows_n = chunk.len().div_ceil(cols);
            let w_cell = 110 * x_ticks.len() as u32 + 300;
            let h_cell = 48 * axes[ya].values.len() as u32 + 200;
            let size = (
                w_cell.clamp(600, 1100) * cols as u32,
                h_cell.clamp(400, 800) * rows_n as u32,
            );
            let note = "DNS: did not settle within the run · DIV: diverged · ERR: point failed";
            let title = format!("{} [{}] — {note}", metric.title(), metric.unit());
            let fig = Figure {
                title: Some(title),
                cols,
                panels: chunk.into_iter().map(Panel::Heat).collect(),
                size: (size.0, size.1 + 40),
            };
            let stem = if many {
                format!("{stem_base}_{ci}")
            } else {
                stem_base.clone()
            };
            out.figures.push((stem, fig));
        }
    }
    out
}

pub(super) fn results_md(
    a: &SweepArgs,
    axes: &[Axis],
    rows: &[(&Point, &std::result::Result<Outcome, String>)],
    tables: &[String],
    jobs: usize,
    wall: f64,
    merged: Option<&[f64]>,
) -> String {
    let mut md = String::new();
    let mut cmd = "teleop sweep".to_string();
    if let Some(p) = &a.scn.scenario {
        let _ = write!(cmd, " --scenario {}", p.display());
    }
    for s in &a.scn.sets {
        let _ = write!(cmd, " --set {s}");
    }
    for g in &a.grid {
        let _ = write!(cmd, " --grid {g}");
    }
    if a.metric != Metric::Settle02 {
        let _ = write!(cmd, " --metric {}", a.metric.slug());
    }
    if a.distributed {
        cmd.push_str(" --distributed");
    }
    if let Some(s) = a.shard {
        let _ = write!(cmd, " --shard {}/{}", s.k, s.n);
    }
    let _ = writeln!(md, "# Sweep results\n");
    let _ = writeln!(md, "`{cmd}`\n");
    let _ =
        writeln!(
        md,
        "{} points, {}, {jobs} jobs, wall time {wall:.2} s. DNS: did not settle within the run; \
         DIV: a plant state became non-finite; ERR: the point failed (see results.csv).\n",
        rows.len(),
        if a.distributed { "distributed (teleop up --clock sim)" } else { "in-process" }
    );
    if let Some(w) = merged {
        let list: Vec<String> = w.iter().map(|x| format!("{x:.2}")).collect();
        let _ = writeln!(
            md,
            "Joined by `teleop sweep merge` from {} shards (`--shard K/{}`); the wall time above is the longest shard's, each shard's: {} s.\n",
            w.len(),
            w.len(),
            list.join(", ")
        );
    }
    if a.shard.is_some() {
        let _ = writeln!(
            md,
            "One slice of the grid: its heat maps and tables by grid point come from `teleop sweep merge`.\n"
        );
    }
    let _ = writeln!(md, "## {} by grid point\n", a.metric.title());
    for t in tables {
        md.push_str(t);
        md.push('\n');
    }
    let _ = writeln!(md, "## All points\n");
    let keys: Vec<&str> = axes.iter().map(|x| x.key.as_str()).collect();
    let _ = writeln!(
        md,
        "| # | {} | settle(2°) [s] | settle(0.2°) [s] | error at 1.8 s [°] | final error [°] | param error end master / slave [%] | peak force [N] | flags |",
        keys.join(" | ")
    );
    let _ = writeln!(
        md,
        "|---|{}---|---|---|---|---|---|---|",
        "---|".repeat(keys.len())
    );
    let f = |v: Option<f64>, d: usize| v.map_or("—".to_string(), |x| format!("{x:.d$}"));
    let pct = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{:.1}", 100.0 * x));
    for (p, o) in rows {
        let vals: Vec<&str> = axes
            .iter()
            .zip(&p.coords)
            .map(|(x, &c)| x.values[c].as_str())
            .collect();
        let line = match o {
            Ok(o) => {
                let s = &o.summary;
                let m = &s.metrics;
                let mut flags = Vec::new();
                if diverged(s) {
                    flags.push("diverged".to_string());
                }
                if m.settle_0_2deg_s.is_none() {
                    flags.push("did not settle".to_string());
                }
                format!(
                    "{} | {} | {} | {} | {} / {} | {:.1} | {}",
                    f(m.settle_2deg_s, 3),
                    f(m.settle_0_2deg_s, 3),
                    f(m.sync_error_at_1_8s_deg, 2),
                    f(m.sync_error_end_deg, 4),
                    pct(m.param_error_master_end),
                    pct(m.param_error_slave_end),
                    m.peak_contact_force_n,
                    flags.join(", ")
                )
            }
            Err(e) => format!(
                "— | — | — | — | — | — | error: {}",
                e.lines().next().unwrap_or("")
            ),
        };
        let _ = writeln!(md, "| {} | {} | {line} |", p.index, vals.join(" | "));
    }
    md
}
