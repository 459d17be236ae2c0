//! Live control of the proxy's routes: the queries on `PREFIX/ROUTE/channel/config` and
//! `.../channel/set` that the control session takes, answered by the forwarding thread,
//! which owns the lanes.

use super::forward::{Forwarder, Lane};
use super::AppliedChange;
use zenoh::query::Query;
use zenoh::Wait;

impl Forwarder<'_> {
    /// A live-control query: `PREFIX/ROUTE/channel/config` answers the route's settings in
    /// force (TOML); `.../channel/set` applies `KEY=VALUE` lines (keys of the channel
    /// table, `outage_s`) to every lane of the route at once, recorded among its changes,
    /// and answers the new settings, or an error naming the key (nothing changed).
    pub(super) fn control(
        &self,
        q: &Query,
        lanes: &mut [Lane],
        applied: &mut [Vec<AppliedChange>],
    ) {
        let prefix = self.control_prefix.as_deref().unwrap_or_default();
        let key = q.key_expr().as_str();
        let rest = key.strip_prefix(prefix).and_then(|r| r.strip_prefix('/'));
        let parts: Vec<&str> = rest.map(|r| r.split('/').collect()).unwrap_or_default();
        let err = |m: String| {
            let _ = q.reply_err(m).wait();
        };
        let [route, "channel", action] = parts[..] else {
            return err(format!(
                "{key}: expected {prefix}/ROUTE/channel/config or .../set"
            ));
        };
        let Some(ri) = self.proxy.routes.iter().position(|r| r.name == route) else {
            let names: Vec<&str> = self.proxy.routes.iter().map(|r| r.name.as_str()).collect();
            return err(format!(
                "no route {route:?}; the routes: {}",
                names.join(", ")
            ));
        };
        let mine: Vec<usize> = (0..lanes.len()).filter(|&i| lanes[i].route == ri).collect();
        let Some(&first) = mine.first() else {
            return err(format!("route {route} carries nothing"));
        };
        let settings = |l: &Lane| toml::to_string(l.imp.config()).unwrap_or_default();
        match action {
            "config" => {
                let _ = q
                    .reply(q.key_expr().clone(), settings(&lanes[first]))
                    .wait();
            }
            "set" => {
                let text = q
                    .payload()
                    .map(|p| String::from_utf8_lossy(&p.to_bytes()).into_owned())
                    .unwrap_or_default();
                let mut set = Vec::new();
                let mut outage = None;
                for line in text
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                {
                    let Some((k, v)) = line.split_once('=') else {
                        return err(format!("{line:?}: expected KEY=VALUE"));
                    };
                    let (k, v) = (k.trim(), v.trim());
                    if k == "outage_s" {
                        match v.parse::<f64>() {
                            Ok(o) if o.is_finite() && o > 0.0 => outage = Some(o),
                            _ => return err(format!("outage_s: expected seconds > 0, got {v:?}")),
                        }
                    } else {
                        set.push((
                            k.to_string(),
                            teleop_common::channel::schedule::parse_value(v),
                        ));
                    }
                }
                if set.is_empty() && outage.is_none() {
                    return err("nothing to change: give KEY=VALUE lines".into());
                }
                let cfg = if set.is_empty() {
                    None
                } else {
                    match teleop_common::channel::schedule::apply(lanes[first].imp.config(), &set) {
                        Ok(c) => Some(c),
                        Err(e) => return err(format!("{}: {}", e.key, e.message)),
                    }
                };
                let trace = match cfg
                    .as_ref()
                    .and_then(|c| c.delay_trace.clone())
                    .filter(|p| !p.is_empty())
                {
                    Some(p) => {
                        match teleop_common::channel::network::load_trace(Some(&self.proxy.dir), &p)
                        {
                            Ok(t) => Some(t),
                            Err(e) => return err(format!("delay_trace: {e}")),
                        }
                    }
                    None => None,
                };
                let now = self.now_ns();
                for &li in &mine {
                    let l = &mut lanes[li];
                    if let Some(c) = &cfg {
                        for imp in [&mut l.imp, &mut l.back] {
                            if let Err(e) = imp.reconfigure(now, c, trace.clone()) {
                                return err(e.to_string());
                            }
                        }
                    }
                    if let Some(o) = outage {
                        let d = (o * 1e9).round() as u64;
                        l.imp.outage(now, d);
                        l.back.outage(now, d);
                    }
                    applied[li].push(AppliedChange {
                        at_s: now as f64 / 1e9,
                        change: format!("live: {}", text.trim().replace('\n', "; ")),
                    });
                }
                let _ = q
                    .reply(q.key_expr().clone(), settings(&lanes[first]))
                    .wait();
            }
            other => err(format!("{other:?}: expected config or set")),
        }
    }
}
