//! The in-process run of both sides ([`crate::side`]) and both channel directions
//! ([`crate::channel::Network`]), in the order [`exchange`] makes a step; `teleop sim`
//! runs it, and a distributed lockstep run produces the same bytes.
//!
//! One control step k (t_k = k·dt) goes, for the whole system:
//! 1. each side publishes its sample (seq k, t_k, q_k, q̇_k) into its outgoing channel;
//! 2. each channel delivers everything due at t_k; a side keeps the newest by sequence;
//! 3. each side measures τ_ext, runs its controller on the newest remote sample, logs the
//!    row and integrates its plant to t_{k+1}.
//!
//! With zero delay a sample is used in the same step it is sent. Before the first remote
//! sample the controller follows [`crate::scenario::BeforeFirstSample`] (default: e = ė = 0).

use crate::arm::Arm;
use crate::channel::{Delivery, Network, NetworkError};
use crate::metrics::{Columns, MetricsAcc};
use crate::model::{ArmDims, RobotModel};
use crate::msg::StateSample;
use crate::scenario::{Scenario, ScenarioError};
use crate::side::{Side, CHUNK_ROWS};
use crate::summary::{safe_end, RunFacts, Summary};
use crate::who::Role;
use nalgebra::DefaultAllocator;

/// Errors while running.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad channel configuration.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// Writing the run directory failed.
    #[error("writing {path}")]
    Io {
        /// File or directory.
        path: std::path::PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

pub use crate::side::Finished;

/// A finished in-process run.
#[derive(Debug)]
pub struct RunOutput {
    /// Master side (with its log).
    pub master: Finished,
    /// Slave side (with its log).
    pub slave: Finished,
    /// Summary for `summary.json`.
    pub summary: Summary,
}

/// One step of the whole system in time order, as the in-process run makes it: apply the
/// changes due at t_k, publish both samples at t_k, deliver what is due at t_k. The driver
/// then hands the sides [`Network::bound_updates`] before their deliveries. (A lockstep
/// run drives the same channel out of this order, provably to the same result:
/// [`crate::lookahead`].)
pub fn exchange(
    now_ns: u64,
    net: &mut Network,
    master: &StateSample,
    slave: &StateSample,
    to_slave: &mut Vec<Delivery<StateSample>>,
    to_master: &mut Vec<Delivery<StateSample>>,
) {
    net.apply_due(now_ns);
    net.to_slave.push(now_ns, master.seq, *master);
    net.to_master.push(now_ns, slave.seq, *slave);
    net.to_slave.poll(now_ns, to_slave);
    net.to_master.poll(now_ns, to_master);
}

/// Runs the whole scenario in this process and keeps both logs in memory.
pub fn run(scn: &Scenario) -> Result<RunOutput, SimError> {
    run_with(scn, true, |_, _| Ok(()))
}

/// Runs the scenario, calling `chunk(master_rows, slave_rows)` (row-major, the rows since
/// the last call) every [`CHUNK_ROWS`] steps and at the end. With `keep_logs` false the
/// logs are emptied after each chunk, so memory does not grow with the run's length. An
/// error from `chunk` ends the run with it.
pub fn run_with<F>(scn: &Scenario, keep_logs: bool, chunk: F) -> Result<RunOutput, SimError>
where
    F: FnMut(&[f64], &[f64]) -> Result<(), SimError>,
{
    run_with_arm(scn, scn.arm()?, keep_logs, chunk)
}

/// [`run_with`] on `arm`, the scenario's, already loaded ([`Scenario::arm`]).
pub fn run_with_arm<F>(
    scn: &Scenario,
    arm: Arm,
    keep_logs: bool,
    chunk: F,
) -> Result<RunOutput, SimError>
where
    F: FnMut(&[f64], &[f64]) -> Result<(), SimError>,
{
    match arm {
        Arm::Paper(m) => run_with_plants(scn, [m.clone(), m], keep_logs, chunk),
        Arm::Chain(m) => run_with_plants(scn, [m.clone(), m], keep_logs, chunk),
    }
}

/// [`run_with`] with `plants` (master, slave) as the arms' models (the scenario's arm, or
/// a model checked against it: [`crate::robot::planar`]).
pub fn run_with_plants<M, F>(
    scn: &Scenario,
    plants: [M; 2],
    keep_logs: bool,
    mut chunk: F,
) -> Result<RunOutput, SimError>
where
    M: RobotModel,
    DefaultAllocator: ArmDims<M::N, M::P>,
    F: FnMut(&[f64], &[f64]) -> Result<(), SimError>,
{
    let mut net = Network::new(scn)?;
    let [pm, ps] = plants;
    let mut master = Side::with_model(scn, Role::Master, pm);
    let mut slave = Side::with_model(scn, Role::Slave, ps);
    let columns = |s: &Side<M>| Columns::of(s.log.header(), "log").expect("a side's own columns");
    let mut acc = MetricsAcc::new(
        slave.theta(),
        columns(&master),
        columns(&slave),
        crate::metrics::MetricsSpec::of(scn),
    );
    let dt_ns = scn.dt_ns();
    let (mut to_s, mut to_m) = (Vec::new(), Vec::new());
    let mut sent = 0usize;
    let mut flush = |master: &mut Side<M>, slave: &mut Side<M>, sent: &mut usize| {
        chunk(master.log.values_from(*sent), slave.log.values_from(*sent))?;
        if keep_logs {
            *sent = master.log.rows();
        } else {
            master.log.clear();
            slave.log.clear();
        }
        Ok::<(), SimError>(())
    };
    // The metrics as they stood when each side last entered the safe behaviour: a run
    // that ends in it counts only the rows before (as the distributed runs do).
    let mut at_entry: [Option<(f64, MetricsAcc)>; 2] = [None, None];
    for k in 0..scn.steps() {
        to_s.clear();
        to_m.clear();
        let now_ns = k * dt_ns;
        exchange(
            now_ns,
            &mut net,
            &master.sample(),
            &slave.sample(),
            &mut to_s,
            &mut to_m,
        );
        let t = master.time();
        let [for_slave, for_master] = net.bound_updates(now_ns);
        if let Some((b, _)) = for_slave {
            slave.incoming_bound(t, b);
        }
        if let Some((b, _)) = for_master {
            master.incoming_bound(t, b);
        }
        for d in &to_s {
            slave.receive(&d.payload);
        }
        for d in &to_m {
            master.receive(&d.payload);
        }
        // Only a step enters the safe behaviour (a sample received ends it).
        let before = [master.in_safe(), slave.in_safe()];
        master.step();
        slave.step();
        for (i, side) in [&master, &slave].into_iter().enumerate() {
            if side.in_safe() && !before[i] {
                at_entry[i] = Some((t, acc.clone()));
            }
        }
        if let (Some(m), Some(s)) = (master.log.last_row(), slave.log.last_row()) {
            acc.push(m, s);
        }
        if (k + 1) % CHUNK_ROWS == 0 {
            flush(&mut master, &mut slave, &mut sent)?;
        }
    }
    flush(&mut master, &mut slave, &mut sent)?;
    let mut why: Vec<String> = Vec::new();
    let mut cut: Option<(f64, MetricsAcc)> = None;
    for (i, side) in [&master, &slave].into_iter().enumerate() {
        if let (true, Some((since, snap))) = (side.in_safe(), at_entry[i].take()) {
            // The snapshot taken at the entry holds exactly the rule's valid rows.
            let (reason, _) = safe_end(side.role, since, scn.dt_s);
            why.push(reason);
            if cut.as_ref().is_none_or(|(c, _)| since < *c) {
                cut = Some((since, snap));
            }
        }
    }
    let acc = cut.map_or(acc, |(_, snap)| snap);
    let summary = Summary::new(
        scn,
        RunFacts {
            theta: slave.theta(),
            steps: slave.step_index(),
            metrics: acc.finish(),
            metrics_rows: acc.rows(),
            channel_to_slave: net.to_slave.stats(),
            channel_to_master: net.to_master.stats(),
            master_rx: master.rx,
            slave_rx: slave.rx,
            diverged_at_s: [master.diverged_at, slave.diverged_at],
            why_incomplete: (!why.is_empty()).then(|| why.join("; ")),
            safe: [master.safe(), slave.safe()],
            channel_changes: net.applied().to_vec(),
        },
    );
    Ok(RunOutput {
        master: master.into(),
        slave: slave.into(),
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::side::Reception;
    use crate::who::Direction;

    fn sample(seq: u64, t_s: f64, q: f64) -> StateSample {
        StateSample::state(seq, t_s, [q; 2], [0.0; 2])
    }

    fn slave() -> Side {
        let scn = Scenario::load(None, &[]).expect("the embedded scenario");
        Side::new(&scn, Role::Slave)
    }

    #[test]
    fn a_run_that_ends_in_the_safe_behaviour_keeps_the_valid_rows_of_the_one_rule() {
        // The link goes down at 2.5 s and stays down: both sides enter the safe behaviour
        // once the last sample is older than the bound plus the margin, and end in it; the
        // metrics cover the rows before the earlier entry.
        let scn = Scenario::load(
            None,
            &[
                "duration_s=6".into(),
                "channel.schedule=[{at_s=2.5, direction=\"both\", outage_s=10.0}]".into(),
            ],
        )
        .expect("scenario");
        let out = run(&scn).expect("run");
        let s = &out.summary;
        assert!(!s.complete);
        let since: Vec<(Role, f64)> = [&out.master, &out.slave]
            .iter()
            .filter_map(|side| side.safe.in_safe_at_end_since_s.map(|t| (side.role, t)))
            .collect();
        assert_eq!(since.len(), 2, "{since:?}");
        let why = s.why_incomplete.as_deref().expect("why");
        let mut valid = u64::MAX;
        for (role, t) in &since {
            let (reason, rows) = safe_end(*role, *t, scn.dt_s);
            assert!(why.contains(&reason), "{why}");
            valid = valid.min(rows);
        }
        assert!(valid > 2500 && valid < 6000, "{valid}");
        assert_eq!(s.metrics_until_s, valid as f64 * scn.dt_s);
    }

    #[test]
    fn a_forged_future_sample_neither_steers_nor_locks_out() {
        let mut side = slave();
        assert_eq!(
            side.receive_at(&sample(2000, 2.0, 0.3), 2.5),
            Reception::Accepted
        );
        // seq = current + 10000 with a plausible time, then a consistent one 10 s ahead.
        assert_eq!(
            side.receive_at(&sample(12_000, 2.0, 1.0), 2.5),
            Reception::Inconsistent
        );
        assert_eq!(
            side.receive_at(&sample(12_000, 12.0, 1.0), 2.5),
            Reception::FromTheFuture
        );
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.3));
        // The real stream goes on.
        assert_eq!(
            side.receive_at(&sample(2001, 2.001, 0.31), 2.501),
            Reception::Accepted
        );
        assert_eq!(side.rx.accepted, 2);
        assert_eq!((side.rx.inconsistent, side.rx.from_the_future), (1, 1));
    }

    #[test]
    fn the_newest_sample_mark_survives_the_safe_behaviour() {
        let scn = Scenario::load(None, &["safe.margin_ms=100".into()]).expect("scenario");
        let mut side = Side::new(&scn, Role::Slave);
        side.incoming_bound(0.0, 0.5);
        assert_eq!(side.receive(&sample(0, 0.0, 0.1)), Reception::Accepted);
        for _ in 0..700 {
            side.step();
        }
        // Older than 0.5 + 0.1 s since t = 0.601 s: dropped.
        assert!(side.in_safe() && side.remote().is_none());
        assert_eq!(side.safe().entries, 1);
        assert_eq!(side.safe().first_at_s, Some(0.601));
        assert_eq!(side.receive_at(&sample(0, 0.0, 0.2), 0.7), Reception::Stale);
        // Newer but older than the exit limit (0.5 + 0.05 s): not used, mark raised.
        assert_eq!(
            side.receive_at(&sample(100, 0.1, 0.2), 0.7),
            Reception::Accepted
        );
        assert!(side.in_safe() && side.remote().is_none());
        assert_eq!(side.safe().too_old_to_resume, 1);
        assert_eq!(
            side.receive_at(&sample(90, 0.09, 0.2), 0.7),
            Reception::Stale
        );
        // Fresh: back to normal.
        assert_eq!(
            side.receive_at(&sample(650, 0.65, 0.3), 0.7),
            Reception::Accepted
        );
        assert!(!side.in_safe());
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.3));
        assert_eq!(side.safe().last_resume_at_s, Some(0.7));
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// With a schedule, no sample is delivered earlier than the network's bound said
        /// when it was sent (the conservative lookahead's guarantee).
        #[test]
        fn scheduled_changes_never_deliver_before_the_bound(
            d0 in 0.0..50.0f64,
            ms in 0.0..20.0f64,
            kind in 0..4usize,
            changes in proptest::collection::vec((0u64..300, 0.0..60.0f64, 0.0..20.0f64, 0..4usize), 0..4),
        ) {
            let kinds = ["none", "uniform", "normal", "pareto"];
            let mut text = format!(
                "duration_s = 0.4\ndt_s = 0.001\nseed = 3\n[channel.to_slave]\ndelay_ms = {d0}\njitter = {{ kind = \"{}\", ms = {ms}, correlation = 0.5 }}\norder = \"reorder\"\n[channel.to_master]\ndelay_ms = {d0}\n",
                kinds[kind]
            );
            for (tick, d, m, k) in &changes {
                text.push_str(&format!(
                    "[[channel.schedule]]\nat_s = {}\ndirection = \"both\"\nset = {{ delay_ms = {d}, \"jitter.ms\" = {m}, \"jitter.kind\" = \"{}\" }}\n",
                    *tick as f64 / 1000.0,
                    kinds[*k]
                ));
            }
            let scn = Scenario::from_toml(&text, &[], "bound", None).expect("scenario");
            let mut net = Network::new(&scn).expect("network");
            let (mut to_s, mut to_m) = (Vec::new(), Vec::new());
            let mut bound = std::collections::HashMap::new();
            for k in 0..scn.steps() {
                let now = k * scn.dt_ns();
                bound.insert(k, Direction::BOTH.map(|d| net.earliest_delivery_ns(d, now)));
                let smp = sample(k, k as f64 * scn.dt_s, 0.0);
                exchange(now, &mut net, &smp, &smp, &mut to_s, &mut to_m);
                for d in to_s.drain(..) {
                    prop_assert!(d.deliver_ns >= bound[&d.seq][0], "to slave seq {}", d.seq);
                }
                for d in to_m.drain(..) {
                    prop_assert!(d.deliver_ns >= bound[&d.seq][1], "to master seq {}", d.seq);
                }
            }
        }
    }

    #[test]
    fn the_start_up_prior_is_replaced_by_the_real_sample_zero() {
        let mut side = slave();
        // paper-free: before_first_sample = initial_state, a prior stamped seq 0.
        assert!(side.remote().is_some());
        assert_eq!(side.receive(&sample(0, 0.0, 0.5)), Reception::Accepted);
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.5));
        assert_eq!(side.receive(&sample(0, 0.0, 0.6)), Reception::Stale);
    }
}
