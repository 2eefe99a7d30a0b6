//! Live view in Foxglove: a WebSocket server (the `foxglove` crate, Foxglove's own SDK)
//! that serves the estimates and status with exactly the topics, JSON encoding and JSON
//! schemas of the MCAP recordings ([`ESTIMATE_TOPIC`], [`STATUS_TOPIC`]), so a layout built
//! on a recording works live. `rtob-log --foxglove PORT` runs it, off the real-time path:
//! the bridge is one more shared-memory reader in its own process.
//!
//! A sample is serialised only while a Foxglove client subscribes to its topic. A slow
//! client loses its own oldest messages in the server's per-client queue; the reader never
//! waits for it.

use super::record::{
    estimate_json, estimate_json_schema, status_json, status_json_schema, ESTIMATE_TOPIC,
    STATUS_TOPIC,
};
use super::{EstimateSample, StatusSample};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::sync::Arc;

/// The running server and its two channels.
pub struct FoxgloveBridge {
    server: Option<foxglove::WebSocketServerHandle>,
    estimate: Arc<RawChannel>,
    status: Arc<RawChannel>,
    json: Vec<u8>,
    _context: Arc<Context>,
}

fn channel(
    ctx: &Arc<Context>,
    topic: &str,
    schema_name: &str,
    schema: String,
) -> anyhow::Result<Arc<RawChannel>> {
    Ok(ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(schema_name, "jsonschema", schema.into_bytes()))
        .build_raw()?)
}

impl FoxgloveBridge {
    /// Starts the server on `host:port` (port 0: any free port, see [`Self::port`]).
    pub fn start(host: &str, port: u16) -> anyhow::Result<Self> {
        // Its own context: nothing else in the process logs to these channels.
        let ctx = Context::new();
        let estimate = channel(
            &ctx,
            ESTIMATE_TOPIC,
            "rtobd.EstimateSample",
            estimate_json_schema(),
        )?;
        let status = channel(
            &ctx,
            STATUS_TOPIC,
            "rtobd.StatusSample",
            status_json_schema(),
        )?;
        let server = WebSocketServer::new()
            .name("rtobd")
            .bind(host, port)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("Foxglove WebSocket server on {host}:{port}: {e}"))?;
        Ok(Self {
            server: Some(server),
            estimate,
            status,
            json: Vec::with_capacity(4096),
            _context: ctx,
        })
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.server.as_ref().map_or(0, |s| s.port())
    }

    /// Sends an estimate stamped `log_time_ns` (ns since the epoch) to subscribed clients.
    pub fn estimate(&mut self, s: &EstimateSample, log_time_ns: u64) {
        let channel = Arc::clone(&self.estimate);
        self.send(&channel, log_time_ns, |out| estimate_json(out, s));
    }

    /// Sends a status sample stamped `log_time_ns` to subscribed clients.
    pub fn status(&mut self, s: &StatusSample, log_time_ns: u64) {
        let channel = Arc::clone(&self.status);
        self.send(&channel, log_time_ns, |out| status_json(out, s));
    }

    /// Serialises with `json` and logs, only while someone subscribes to `channel`.
    fn send(&mut self, channel: &RawChannel, log_time_ns: u64, json: impl FnOnce(&mut Vec<u8>)) {
        if channel.has_sinks() {
            self.json.clear();
            json(&mut self.json);
            let meta = PartialMetadata {
                log_time: Some(log_time_ns),
            };
            channel.log_with_meta(&self.json, meta);
        }
    }
}

impl Drop for FoxgloveBridge {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}
