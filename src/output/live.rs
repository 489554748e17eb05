//! The live view: a run served over the Foxglove WebSocket protocol (the `foxglove` crate's
//! server; subprotocol `foxglove.sdk.v1` or `.v1.1`, as the crate names the protocol once
//! called `foxglove.websocket.v1`, which it no longer accepts) as it happens, with the topics,
//! schemas and messages of `run.mcap` (one [`McapWriter`](super::mcap::McapWriter) builds
//! both; see [`super::mcap`] for the channels). Message times are the simulated time in ns
//! since the start of the run, as in the file. In the Foxglove app: "Open connection",
//! "Foxglove WebSocket", `ws://127.0.0.1:8765`.
//!
//! Nothing here waits for a client: with no client a message is not even built (the writer
//! asks [`Sink::wants`]), and a message for a client goes into that client's queue of at most
//! [`BACKLOG`] messages, from which the server's own threads send it. A client that reads
//! slower than the run writes (or not at all, or that vanished) loses the oldest queued
//! messages, so memory stays bounded and the run never blocks on the network. The `foxglove`
//! crate drops them without counting them (0.30 exposes no count); see
//! [`LiveServer::client_count`] for who is connected.
//!
//! `/scene` is written once at t = 0; a client that subscribes to it later gets that message
//! when it subscribes (the server keeps it), so a viewer that connects mid-run sees the scene.
//!
//! The stream is not authenticated and not encrypted: [`unauthenticated_warning`] is the
//! warning to print when the server listens on anything but loopback.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};

use super::mcap::{ChannelSpec, Sink};
use super::OutputError;

/// The address `--live` listens on when none is given.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages queued per client before the oldest are dropped (a quarter of a simulated second
/// or so at the default rates: each 60 Hz tick writes 4 messages and each camera frame 12).
pub const BACKLOG: usize = 256;

/// How long the server's shutdown waits for its tasks (sending the queued messages and the
/// close) before it aborts them, s.
pub const SHUTDOWN_WAIT: f64 = 2.0;

/// The warning for a server on `addr` that is reachable from other machines (`None` on a
/// loopback address).
pub fn unauthenticated_warning(addr: SocketAddr) -> Option<String> {
    (!addr.ip().is_loopback()).then(|| {
        format!(
            "the live view on {addr} is not loopback: anyone who can reach this address sees \
             the run; the stream is unauthenticated and unencrypted"
        )
    })
}

/// Parses a `--live` address: `HOST:PORT` with an IP address or `localhost` as host
/// (`127.0.0.1:8765`, `0.0.0.0:9000`, `[::1]:8765`, `localhost:8765`) or a port alone (on
/// 127.0.0.1). Port 0 lets the system pick a free port ([`LiveServer::addr`] says which).
pub fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    let s = s.trim();
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    if let Some(port) = s
        .strip_prefix("localhost:")
        .and_then(|p| p.parse::<u16>().ok())
    {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    s.parse::<SocketAddr>().map_err(|_| {
        format!(
            "{s:?} is not a live view address: give HOST:PORT with an IP address as host \
             (e.g. {DEFAULT_ADDR}, 0.0.0.0:8765 or [::1]:8765) or a port alone"
        )
    })
}

/// The message each latched channel last carried: (channel, bytes, log time in ns).
type LatchedMessages = Mutex<HashMap<ChannelId, (Arc<RawChannel>, Vec<u8>, u64)>>;

/// Sends a latched channel's message to each client that subscribes to it.
struct Listener {
    latched: Arc<LatchedMessages>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let entry = match self.latched.lock() {
            Ok(m) => m.get(&channel.id()).cloned(),
            Err(p) => p.into_inner().get(&channel.id()).cloned(),
        };
        if let Some((ch, data, ns)) = entry {
            ch.log_with_meta_to_sink(&data, PartialMetadata::with_log_time(ns), client.sink_id());
        }
    }
}

/// A Foxglove WebSocket server for one or more runs, on a runtime of its own (one worker
/// thread). Stopped by [`LiveServer::shutdown`] or when dropped.
pub struct LiveServer {
    runtime: Option<tokio::runtime::Runtime>,
    handle: Option<WebSocketServerHandle>,
    ctx: Arc<Context>,
    addr: SocketAddr,
    latched: Arc<LatchedMessages>,
}

fn live_err(addr: SocketAddr, e: impl std::error::Error + Send + Sync + 'static) -> OutputError {
    OutputError::Live {
        addr: addr.to_string(),
        source: Box::new(e),
    }
}

impl LiveServer {
    /// Starts listening on `addr` (port 0: a free port the system picks).
    pub fn start(addr: SocketAddr) -> Result<Self, OutputError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("pixytrack-live")
            .enable_all()
            .build()
            .map_err(|e| live_err(addr, e))?;
        let ctx = Context::new();
        let latched = Arc::new(LatchedMessages::default());
        let server = foxglove::WebSocketServer::new()
            .name(concat!("pixytrack ", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .message_backlog_size(BACKLOG)
            .listener(Arc::new(Listener {
                latched: latched.clone(),
            }));
        let handle = runtime
            .block_on(server.start())
            .map_err(|e| live_err(addr, e))?;
        let bound = SocketAddr::new(addr.ip(), handle.port());
        Ok(Self {
            runtime: Some(runtime),
            handle: Some(handle),
            ctx,
            addr: bound,
            latched,
        })
    }

    /// The address the server listens on (with the port the system picked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a Foxglove client opens: `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// Clients connected now.
    pub fn client_count(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    /// A sink for one run: its channels are advertised to clients as the run registers them,
    /// and withdrawn when the sink is dropped (the run's end).
    pub fn sink(&self) -> LiveSink {
        LiveSink {
            ctx: self.ctx.clone(),
            channels: Vec::new(),
            latch: Vec::new(),
            latched: self.latched.clone(),
        }
    }

    /// Stops the server: clients are disconnected, its tasks get [`SHUTDOWN_WAIT`] to end and
    /// are then aborted (a client that never reads cannot hold the process).
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        let wait = Duration::from_secs_f64(SHUTDOWN_WAIT);
        if let (Some(h), Some(rt)) = (self.handle.take(), self.runtime.as_ref()) {
            let done = h.stop();
            rt.block_on(async {
                // On a timeout the handle is dropped, which aborts the remaining tasks.
                let _ = tokio::time::timeout(wait, done.wait()).await;
            });
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(wait);
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// One run's channels on a [`LiveServer`].
pub struct LiveSink {
    ctx: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    /// Whether each channel is latched.
    latch: Vec<bool>,
    latched: Arc<LatchedMessages>,
}

impl Sink for LiveSink {
    fn add_channel(&mut self, spec: &ChannelSpec<'_>) -> Result<(), OutputError> {
        let schema = Schema::new(spec.schema_name, spec.schema_encoding, spec.schema.to_vec());
        let ch = self
            .ctx
            .channel_builder(spec.topic)
            .message_encoding(spec.message_encoding)
            .schema(schema)
            .build_raw()
            .map_err(|e| OutputError::Live {
                addr: spec.topic.to_string(),
                source: Box::new(e),
            })?;
        self.channels.push(ch);
        self.latch.push(spec.latched);
        Ok(())
    }

    fn wants(&self, channel: usize) -> bool {
        self.latch.get(channel) == Some(&true)
            || self.channels.get(channel).is_some_and(|c| c.has_sinks())
    }

    fn write(
        &mut self,
        channel: usize,
        _sequence: u32,
        ns: u64,
        data: &[u8],
    ) -> Result<(), OutputError> {
        let Some(ch) = self.channels.get(channel) else {
            return Ok(());
        };
        if self.latch[channel] {
            let mut m = match self.latched.lock() {
                Ok(m) => m,
                Err(p) => p.into_inner(),
            };
            m.insert(ch.id(), (ch.clone(), data.to_vec(), ns));
        }
        ch.log_with_meta(data, PartialMetadata::with_log_time(ns));
        Ok(())
    }
}

impl Drop for LiveSink {
    fn drop(&mut self) {
        let mut m = match self.latched.lock() {
            Ok(m) => m,
            Err(p) => p.into_inner(),
        };
        for ch in &self.channels {
            m.remove(&ch.id());
            ch.close();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_say_what_is_allowed() {
        let a = |s: &str| parse_addr(s).unwrap().to_string();
        assert_eq!(a(DEFAULT_ADDR), "127.0.0.1:8765");
        assert_eq!(a("9000"), "127.0.0.1:9000");
        assert_eq!(a("localhost:0"), "127.0.0.1:0");
        assert_eq!(a("0.0.0.0:8765"), "0.0.0.0:8765");
        assert_eq!(a("[::1]:8765"), "[::1]:8765");
        for bad in [
            "",
            "example.org:80",
            "127.0.0.1",
            "1.2.3.4:70000",
            "localhost:x",
        ] {
            let e = parse_addr(bad).unwrap_err();
            assert!(e.contains("HOST:PORT") && e.contains(DEFAULT_ADDR), "{e}");
        }
    }

    #[test]
    fn only_loopback_is_quiet() {
        let w = |s: &str| unauthenticated_warning(parse_addr(s).unwrap());
        assert_eq!(w("127.0.0.1:8765"), None);
        assert_eq!(w("[::1]:8765"), None);
        let e = w("0.0.0.0:8765").unwrap();
        assert!(
            e.contains("0.0.0.0:8765") && e.contains("unauthenticated"),
            "{e}"
        );
        assert!(w("192.168.1.5:1").is_some());
    }
}
