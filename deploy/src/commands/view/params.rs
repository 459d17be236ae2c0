//! The channel's settings as Foxglove parameters: listed and changed only on a view with
//! control (`--operator-config`, or `--insecure --control`); a change goes to the emulator's
//! `channel/set` queryable. A read-only view refuses every change.

use super::*;

/// The channel's settings as Foxglove parameters, read from and written to the emulator
/// (each request on a thread of its own: the queries wait for the emulator, and the
/// WebSocket server's tasks must not).
#[derive(Clone)]
pub(super) struct Params {
    pub(super) session: zenoh::Session,
    pub(super) run: RunId,
    pub(super) server: Arc<OnceLock<WebSocketServerHandle>>,
    /// Whether clients may change the channel; without it nothing is asked of the emulator.
    pub(super) control: bool,
    pub(super) sets: Arc<AtomicU64>,
    pub(super) refusals: Arc<AtomicU64>,
    pub(super) read_only_refusals: Arc<AtomicU64>,
}

/// What a read-only view tells its clients (a status at connect, and at every request).
pub(super) const READ_ONLY: &str = "read-only view: the channel's settings are not listed and cannot be changed (start it with teleop up --view-control, or teleop view --operator-config OUT/zenoh/operator.json5)";

/// How long a parameter request waits for the emulator.
pub(super) const PARAM_TIMEOUT: Duration = Duration::from_secs(3);

impl std::fmt::Debug for Params {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Params").field("run", &self.run).finish()
    }
}

impl Params {
    /// The settings in force, flattened (`channel.to_slave.delay_ms`, ...).
    fn current(&self) -> Result<Vec<Parameter>, String> {
        let text = self.query(self.run.channel_config(), None)?;
        let doc: toml::Table = text
            .parse()
            .map_err(|e| format!("the emulator's channel settings do not parse: {e}"))?;
        let mut out = Vec::new();
        flatten("", &toml::Value::Table(doc), &mut out);
        Ok(out)
    }

    /// One query; the reply's text, or why there is none.
    fn query(&self, key: String, payload: Option<String>) -> Result<String, String> {
        let mut get = self.session.get(key.clone()).timeout(PARAM_TIMEOUT);
        if let Some(p) = payload {
            get = get.payload(p);
        }
        let replies = get.wait().map_err(|e| format!("querying {key}: {e}"))?;
        if let Ok(r) = replies.recv() {
            return match r.result() {
                Ok(s) => Ok(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned()),
                Err(e) => Err(format!(
                    "the emulator refused: {}",
                    String::from_utf8_lossy(&e.payload().to_bytes())
                )),
            };
        }
        Err(format!(
            "no answer on {key}: only the operator identity may read or change the channel (start teleop view with OUT/zenoh/operator.json5), and the run must be going"
        ))
    }

    fn status(&self, s: Status) {
        if let Some(h) = self.server.get() {
            h.publish_status(s);
        }
    }
}

impl Params {
    fn get_now(&self, names: Vec<String>, responder: GetParametersResponder) {
        if !self.control {
            self.status(Status::warning(READ_ONLY));
            return responder.respond(Vec::new());
        }
        match self.current() {
            Ok(all) => responder.respond(filter(all, &names)),
            Err(e) => {
                self.status(Status::warning(e));
                responder.respond(Vec::new());
            }
        }
    }

    fn set_now(&self, parameters: Vec<Parameter>, responder: SetParametersResponder) {
        let names: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        let lines: Vec<String> = parameters.iter().filter_map(line_of).collect();
        self.sets.fetch_add(1, Ordering::Relaxed);
        if !self.control {
            self.refusals.fetch_add(1, Ordering::Relaxed);
            self.read_only_refusals.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                parameters = parameters.len(),
                "a client asked a read-only view to change the channel"
            );
            self.status(Status::error(READ_ONLY));
            return responder.respond(Vec::new());
        }
        match self.query(self.run.channel_set(), Some(lines.join("\n"))) {
            Ok(reply) => {
                tracing::info!(%reply, "channel changed from Foxglove");
                self.status(Status::info(format!("channel changed: {reply}")));
            }
            Err(e) => {
                self.refusals.fetch_add(1, Ordering::Relaxed);
                self.status(Status::error(e));
            }
        }
        // The change applies at the emulator's next tick: read back what is in force.
        std::thread::sleep(Duration::from_millis(5));
        match self.current() {
            Ok(all) => {
                if let Some(h) = self.server.get() {
                    h.publish_parameter_values(all.clone());
                }
                responder.respond(filter(all, &names));
            }
            Err(_) => responder.respond(Vec::new()),
        }
    }
}

impl ServerListener for Params {
    fn on_client_connect(&self) {
        if !self.control {
            self.status(Status::info(READ_ONLY));
        }
    }
}

impl ParameterHandler for Params {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        let me = self.clone();
        // Without a thread the responder is dropped: the client gets an error status.
        let _ = std::thread::Builder::new()
            .name("parameters".into())
            .spawn(move || me.get_now(names, responder));
    }

    fn set(
        &self,
        _client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let me = self.clone();
        let _ = std::thread::Builder::new()
            .name("parameters".into())
            .spawn(move || me.set_now(parameters, responder));
    }
}

pub(super) fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<Parameter>) {
    let name = prefix.to_string();
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&p, v, out);
            }
        }
        toml::Value::Float(x) => out.push(Parameter::float64(name, *x)),
        toml::Value::Integer(i) => out.push(Parameter::integer(name, *i)),
        toml::Value::Boolean(b) => out.push(Parameter {
            name,
            r#type: None,
            value: Some(ParameterValue::Bool(*b)),
        }),
        toml::Value::String(s) => out.push(Parameter {
            name,
            r#type: None,
            value: Some(ParameterValue::String(s.clone())),
        }),
        // Traces and other arrays are not settable from a panel.
        toml::Value::Array(_) | toml::Value::Datetime(_) => {}
    }
}

/// A parameter as a `KEY=VALUE` line of the live-change syntax (the value as TOML).
pub(super) fn line_of(p: &Parameter) -> Option<String> {
    let v = match p.value.as_ref()? {
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Float64(x) if x.is_finite() => {
            let s = x.to_string();
            if s.contains(['.', 'e', 'E']) {
                s
            } else {
                format!("{s}.0")
            }
        }
        ParameterValue::Bool(b) => b.to_string(),
        ParameterValue::String(s) => toml::Value::String(s.clone()).to_string(),
        _ => return None,
    };
    Some(format!("{}={v}", p.name))
}

pub(super) fn filter(all: Vec<Parameter>, names: &[String]) -> Vec<Parameter> {
    if names.is_empty() {
        return all;
    }
    all.into_iter()
        .filter(|p| names.contains(&p.name))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_flatten_to_dotted_names_and_back_to_lines() {
        let doc: toml::Table = "[channel.to_slave]\ndelay_ms = 500.0\nrate_hz = 10.0\n[channel.to_slave.jitter]\nkind = \"none\"\n[channel.to_slave.loss]\np = 0.0\nn = 3\n"
            .parse()
            .expect("toml");
        let mut out = Vec::new();
        flatten("", &toml::Value::Table(doc), &mut out);
        let lines: Vec<String> = out.iter().filter_map(line_of).collect();
        assert_eq!(
            lines,
            [
                "channel.to_slave.delay_ms=500.0",
                "channel.to_slave.jitter.kind=\"none\"",
                "channel.to_slave.loss.n=3",
                "channel.to_slave.loss.p=0.0",
                "channel.to_slave.rate_hz=10.0",
            ]
        );
        // Whole-valued floats from the panel stay floats.
        assert_eq!(
            line_of(&Parameter::float64("channel.delay_ms", 800.0)).as_deref(),
            Some("channel.delay_ms=800.0")
        );
    }
}
