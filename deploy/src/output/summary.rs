//! The console's one-line summaries of a run (`teleop sim`, `teleop up`, `teleop report`).

/// One-line human summary of a run's metrics.
pub fn describe(s: &teleop_common::summary::Summary) -> String {
    let m = &s.metrics;
    let f = |v: Option<f64>| v.map_or("never".to_string(), |x| format!("{x:.3}"));
    let p = |v: Option<f64>| match v {
        None => "-".to_string(),
        // A diverged estimate: a percentage with 15 digits says nothing.
        Some(x) if x.is_nan() || x.abs() >= 100.0 => format!("{:.1e}%", 100.0 * x),
        Some(x) => format!("{:.2}%", 100.0 * x),
    };
    let mut line = String::new();
    if !s.complete {
        line.push_str(&format!(
            "INCOMPLETE: {}. Figures below cover only t < {:.3} s and are not the run's result.\n",
            s.why_incomplete.as_deref().unwrap_or("unknown"),
            s.metrics_until_s
        ));
    }
    use teleop_common::control::ControllerKind;
    if matches!(
        s.controller,
        ControllerKind::Wave | ControllerKind::Tdpa | ControllerKind::Mmt
    ) {
        // No estimate and no regressor: the passivity-based controllers.
        line += &format!(
            "{} [{:?}] settle(2°)={} s settle(0.2°)={} s",
            s.scenario,
            s.controller,
            f(m.settle_2deg_s),
            f(m.settle_0_2deg_s),
        );
    } else {
        let regressor = s.regressor.map(|r| format!("/{r:?}")).unwrap_or_default();
        line += &format!(
            "{} [{:?}{regressor}] settle(2°)={} s settle(0.2°)={} s | param err @2s master={} slave={} | end master={} slave={}",
            s.scenario,
            s.controller,
            f(m.settle_2deg_s),
            f(m.settle_0_2deg_s),
            p(m.param_error_master_at_2s),
            p(m.param_error_slave_at_2s),
            p(m.param_error_master_end),
            p(m.param_error_slave_end),
        );
    }
    if m.peak_contact_force_n > 0.0 {
        line.push_str(&format!(
            " | contact {:.2} s, peak force {:.1} N",
            m.contact_time_s, m.peak_contact_force_n,
        ));
        if s.controller == ControllerKind::Mmt {
            // MMT estimates the wall, not the arm.
            match (
                m.model_at_s,
                m.model_position_error_m,
                m.model_stiffness_error,
            ) {
                (Some(at), Some(d), Some(k)) => line.push_str(&format!(
                    ", model from {at:.3} s (offset off {d:.1e} m, stiffness off {})",
                    p(Some(k))
                )),
                _ => line.push_str(", no model"),
            }
        } else {
            line.push_str(&format!(
                ", slave param err in contact ≤ {}",
                p(m.param_error_slave_max_in_contact)
            ));
        }
    }
    if let Some(t) = s.diverged_at_s {
        line.push_str(&format!(" | DIVERGED at t={t:.3} s"));
    }
    let passivity = passivity_text(m);
    if !passivity.is_empty() {
        line.push('\n');
        line.push_str(&passivity);
    }
    line
}

/// The delay-compensated tracking, force tracking and port-energy metrics in words.
pub fn passivity_text(m: &teleop_common::metrics::Metrics) -> String {
    let mut parts = Vec::new();
    if let (Some(rms), Some(max)) = (m.tracking_rms_deg, m.tracking_max_deg) {
        parts.push(format!(
            "tracking q_m(t−T)−q_s RMS {rms:.3}° (max {max:.3}°), drift at the end {:.4}°",
            m.drift_end_deg.unwrap_or(f64::NAN)
        ));
    }
    if let Some(f) = m.force_tracking_rms_n {
        parts.push(format!("force tracking RMS {f:.2} N in contact"));
    }
    if let (Some(c), Some(a), Some(b)) = (
        m.channel_energy_j,
        m.port_energy_master_j,
        m.port_energy_slave_j,
    ) {
        parts.push(format!(
            "channel generated {c:.3} J (master port {a:.3}, slave port {b:.3})"
        ));
    }
    if let Some(d) = m.pc_dissipated_j.filter(|d| *d != 0.0) {
        parts.push(format!("passivity controllers dissipated {d:.3} J"));
    }
    parts.join(" | ")
}
