//! `teleop proxy --record FILE.mcap`: what passed, for inspection in Foxglove. One topic
//! per lane, `/proxy/<route>/<direction>`, one JSON message per put, delete, query or reply
//! the proxy released (the ones its model dropped never passed), logged at its release
//! time: `key`, `kind`, `size` (payload bytes), `arrived_s`, `due_s` (the model's delivery
//! time) and `released_s` (s since the proxy started).

use anyhow::{Context as _, Result};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema};
use serde_json::json;
use std::path::Path;
use std::sync::Arc;

pub(super) struct Recorder {
    _ctx: Arc<Context>,
    writer: Option<foxglove::McapWriterHandle<std::io::BufWriter<std::fs::File>>>,
    lanes: Vec<Arc<RawChannel>>,
    start_unix_ns: u64,
    pub recorded: u64,
}

const SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"teleop.ProxyPassage","type":"object","properties":{"key":{"type":"string"},"kind":{"type":"string","enum":["put","delete","query","reply"]},"size":{"type":"integer"},"arrived_s":{"type":"number"},"due_s":{"type":"number"},"released_s":{"type":"number"}}}"#;

impl Recorder {
    /// A recording into `path`, one topic per lane (`topics`).
    pub(super) fn new(path: &Path, topics: &[String], start_unix_ns: u64) -> Result<Self> {
        let ctx = Context::new();
        let writer = crate::output::mcap::live_writer(&ctx, path)?;
        let lanes = topics
            .iter()
            .map(|t| {
                ChannelBuilder::new(t)
                    .context(&ctx)
                    .message_encoding("json")
                    .schema(Schema::new(
                        "teleop.ProxyPassage",
                        "jsonschema",
                        SCHEMA.as_bytes().to_vec(),
                    ))
                    .build_raw()
                    .with_context(|| format!("declaring the topic {t}"))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            _ctx: ctx,
            writer: Some(writer),
            lanes,
            start_unix_ns,
            recorded: 0,
        })
    }

    /// One passage on lane `li`; times in ns since the proxy started.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn log(
        &mut self,
        li: usize,
        key: &str,
        kind: &str,
        size: usize,
        arrived: u64,
        due: u64,
        released: u64,
    ) {
        let m = json!({
            "key": key, "kind": kind, "size": size,
            "arrived_s": arrived as f64 / 1e9, "due_s": due as f64 / 1e9, "released_s": released as f64 / 1e9,
        });
        if let Ok(b) = serde_json::to_vec(&m) {
            self.lanes[li].log_with_meta(
                &b,
                PartialMetadata::with_log_time(self.start_unix_ns + released),
            );
            self.recorded += 1;
        }
    }

    /// Ends the file.
    pub(super) fn finish(&mut self) -> Result<()> {
        if let Some(w) = self.writer.take() {
            w.close().context("closing the recording")?;
        }
        Ok(())
    }
}
