//! Live control: the emulator's answers to `channel/config` (the settings in force) and
//! `channel/set` (`KEY=VALUE` lines queued for a tick). The loop that owns the channel
//! answers the queries between ticks; what it answers is [`config_reply`] and
//! [`apply_set`], pure functions of the channel, unit-tested without Zenoh.

use super::*;
use teleop_common::channel::schedule::Applied;
use teleop_common::keys::RunId;

/// The `channel/config` reply: the settings in force at `tick`, as scenario tables.
pub(crate) fn config_reply(run_id: &RunId, tick: u64, net: &Network) -> String {
    format!(
        "# the channel in force at tick {tick} of run {run_id}\n{}",
        net.config_toml()
    )
}

/// Queues a `channel/set` query's lines for `tick`: the changes and the reply's body
/// (`{"tick", "t_s", "changes"}`), or why they are refused (`key: message`).
pub(crate) fn apply_set(
    net: &mut Network,
    text: &str,
    tick: u64,
    dt_s: f64,
) -> Result<(Vec<Applied>, String), String> {
    let result =
        schedule::parse_live(text, tick, &schedule::ChangeSource::live()).and_then(|changes| {
            let applied: Vec<_> = changes.iter().map(|c| c.applied(dt_s)).collect();
            net.queue_live(changes).map(|()| applied)
        });
    match result {
        Ok(applied) => {
            let body = serde_json::json!({
                "tick": tick,
                "t_s": schedule::tick_time(tick, dt_s),
                "changes": applied,
            });
            Ok((applied, body.to_string()))
        }
        Err(e) if e.key.is_empty() => Err(e.message),
        Err(e) => Err(format!("{}: {}", e.key, e.message)),
    }
}

impl Emulator {
    /// Answers the live-control queries waiting: `channel/config` with the settings in
    /// force, `channel/set` by queueing its `KEY=VALUE` lines for `tick` (or refusing them
    /// with the key at fault).
    pub(crate) fn serve_queries(&mut self, tick: u64) {
        while let Some(q) = self.queries.pop() {
            let key = q.key_expr().clone();
            if key.as_str() == self.cfg.run.run_id.channel_config() {
                let body = config_reply(&self.cfg.run.run_id, tick, &self.la.net);
                if let Err(e) = q.reply(key, body).wait() {
                    tracing::warn!(error = %e, "cannot answer a channel query");
                }
                continue;
            }
            let text = q
                .payload()
                .map(|p| String::from_utf8_lossy(&p.to_bytes()).into_owned())
                .unwrap_or_default();
            match apply_set(&mut self.la.net, &text, tick, self.cfg.run.scenario.dt_s) {
                Ok((applied, body)) => {
                    tracing::info!(tick, changes = ?applied, "live change");
                    if let Err(e) = q.reply(key, body).wait() {
                        tracing::warn!(error = %e, "cannot answer a channel change");
                    }
                }
                Err(why) => {
                    tracing::warn!(%why, "live change refused");
                    if self.live_refused.len() < 64 {
                        self.live_refused.push(format!("{:?}: {why}", text.trim()));
                    }
                    if let Err(e) = q.reply_err(why).wait() {
                        tracing::warn!(error = %e, "cannot answer a channel change");
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::scenario::Scenario;

    pub(crate) fn net() -> (Scenario, Network) {
        let scn = Scenario::load(None, &["duration_s=1".into()]).expect("scenario");
        let net = Network::new(&scn).expect("network");
        (scn, net)
    }

    #[test]
    pub(crate) fn the_config_reply_is_the_settings_in_force() {
        let (_, net) = net();
        let run = RunId::new("r1").expect("run id");
        let text = config_reply(&run, 7, &net);
        assert!(
            text.starts_with("# the channel in force at tick 7 of run r1\n"),
            "{text}"
        );
        // The tables of a scenario: a scenario made of them has this channel.
        let whole = format!("duration_s = 1.0\ndt_s = 0.001\nseed = 1\n{text}");
        let back = Scenario::from_toml(&whole, &[], "reply", None).expect("scenario tables");
        assert_eq!(back.channel.to_slave, net.to_slave.config().clone());
        assert_eq!(back.channel.to_master.delay_ms, 500.0);
    }

    #[test]
    pub(crate) fn a_change_is_queued_for_its_tick_and_answered() {
        let (scn, mut net) = net();
        let (applied, body) =
            apply_set(&mut net, "channel.to_slave.delay_ms=700", 300, scn.dt_s).expect("set");
        assert_eq!(applied.len(), 1);
        let v: serde_json::Value = serde_json::from_str(&body).expect("json");
        assert_eq!(v["tick"], 300);
        assert_eq!(v["t_s"], 0.3);
        assert_eq!(v["changes"][0]["set"]["delay_ms"], 700.0);
        assert_eq!(v["changes"][0]["direction"], "to_slave");
        assert_eq!(v["changes"][0]["source"], "live");
        // Queued, not applied: it applies at its tick.
        assert!(net.applied().is_empty());
        net.apply_due(299 * scn.dt_ns());
        assert!(net.applied().is_empty());
        net.apply_due(300 * scn.dt_ns());
        assert_eq!(net.applied().len(), 1);
        assert!(config_reply(&RunId::new("r").expect("id"), 300, &net).contains("delay_ms = 700.0"));
    }

    #[test]
    pub(crate) fn a_bad_change_is_refused_with_the_key_at_fault_and_changes_nothing() {
        let (scn, mut net) = net();
        let before = net.config_toml();
        let why = apply_set(&mut net, "channel.to_slave.delay_ms=-5", 10, scn.dt_s)
            .expect_err("a negative delay");
        assert!(why.starts_with("channel.to_slave.delay_ms: "), "{why}");
        let why = apply_set(&mut net, "channel.to_slave.nonsense=1", 10, scn.dt_s)
            .expect_err("an unknown key");
        assert!(why.contains("nonsense"), "{why}");
        let why = apply_set(&mut net, "no equals sign", 10, scn.dt_s).expect_err("not KEY=VALUE");
        assert!(!why.is_empty());
        net.apply_due(20 * scn.dt_ns());
        assert!(net.applied().is_empty());
        assert_eq!(net.config_toml(), before);
    }
}
