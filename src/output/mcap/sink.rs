//! Where a run's messages go: the [`Sink`] trait, and `run.mcap` as one ([`McapFile`]).
//!
//! [`super::McapWriter`] builds every message once (the one definition of what each topic
//! carries) and hands the encoded bytes to each sink: the file, and the live view
//! ([`crate::output::live`]) when the run serves one.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::output::OutputError;

/// One channel of a run's recording, as every sink registers it.
#[derive(Debug, Clone, Copy)]
pub struct ChannelSpec<'a> {
    /// The topic, e.g. `/tf`.
    pub topic: &'a str,
    /// The schema's name, e.g. `foxglove.FrameTransforms`.
    pub schema_name: &'a str,
    /// The schema's encoding (`protobuf` or `jsonschema`).
    pub schema_encoding: &'a str,
    /// The schema itself (a protobuf file descriptor set, or a JSON schema).
    pub schema: &'a [u8],
    /// The messages' encoding (`protobuf` or `json`).
    pub message_encoding: &'a str,
    /// A channel written once at the start whose message a late listener needs too (`/scene`):
    /// a live sink sends its last message to each new subscriber.
    pub latched: bool,
}

/// A destination of a run's messages. Channels are numbered by the order in which they are
/// added (0, 1, ...); every sink sees the same channels in the same order.
pub trait Sink {
    /// Registers the next channel.
    fn add_channel(&mut self, spec: &ChannelSpec<'_>) -> Result<(), OutputError>;

    /// Whether a message on `channel` would go anywhere now (a live view with no subscriber
    /// to the channel says no, so the writer skips building it).
    fn wants(&self, _channel: usize) -> bool {
        true
    }

    /// Writes one message: its per-channel `sequence` number and simulated time `ns`
    /// (nanoseconds since the start of the run).
    fn write(
        &mut self,
        channel: usize,
        sequence: u32,
        ns: u64,
        data: &[u8],
    ) -> Result<(), OutputError>;

    /// Called once a simulated second: the file closes its chunk so a killed run leaves it
    /// readable.
    fn flush(&mut self) -> Result<(), OutputError> {
        Ok(())
    }
}

/// The `library` string of the file's header (no wall clock, no host).
pub const LIBRARY: &str = concat!("pixytrack ", env!("CARGO_PKG_VERSION"));

/// Target size of a chunk before compression, bytes; chunks are also closed every simulated
/// second.
pub const CHUNK_SIZE: u64 = 8 << 20;

pub(super) fn write_err(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// `run.mcap` as a sink: zstd chunks (one compression worker, so the bytes are the same on
/// every machine), the metadata record first.
pub struct McapFile {
    path: PathBuf,
    w: ::mcap::Writer<BufWriter<File>>,
    /// The file's channel id of each channel.
    ids: Vec<u16>,
}

impl McapFile {
    /// Creates `path` and writes the header and the `pixytrack` metadata record (`meta`).
    pub fn create(path: &Path, meta: BTreeMap<String, String>) -> Result<Self, OutputError> {
        let file = File::create(path).map_err(|e| OutputError::io(path, e))?;
        let err = |e: ::mcap::McapError| write_err(path, e);
        let mut w = ::mcap::WriteOptions::new()
            .compression(Some(::mcap::Compression::Zstd))
            .compression_threads(1)
            .chunk_size(Some(CHUNK_SIZE))
            .library(LIBRARY)
            .profile("")
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(err)?;
        // The metadata first: it is written outside chunks, and written later it would close
        // a chunk that holds only the schemas and channels.
        w.write_metadata(&::mcap::records::Metadata {
            name: "pixytrack".to_string(),
            metadata: meta,
        })
        .map_err(err)?;
        Ok(Self {
            path: path.to_path_buf(),
            w,
            ids: Vec::new(),
        })
    }

    /// Where the file is being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the summary section and index; returns the file's size, bytes.
    pub fn finish(mut self) -> Result<u64, OutputError> {
        self.w.finish().map_err(|e| write_err(&self.path, e))?;
        drop(self.w);
        std::fs::metadata(&self.path)
            .map(|m| m.len())
            .map_err(|e| OutputError::io(&self.path, e))
    }
}

impl Sink for McapFile {
    fn add_channel(&mut self, spec: &ChannelSpec<'_>) -> Result<(), OutputError> {
        let err = |e: ::mcap::McapError| write_err(&self.path, e);
        let schema = self
            .w
            .add_schema(spec.schema_name, spec.schema_encoding, spec.schema)
            .map_err(err)?;
        let id = self
            .w
            .add_channel(schema, spec.topic, spec.message_encoding, &BTreeMap::new())
            .map_err(err)?;
        self.ids.push(id);
        Ok(())
    }

    fn write(
        &mut self,
        channel: usize,
        sequence: u32,
        ns: u64,
        data: &[u8],
    ) -> Result<(), OutputError> {
        let Some(&channel_id) = self.ids.get(channel) else {
            return Err(write_err(&self.path, format!("no channel {channel}")));
        };
        let header = ::mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| write_err(&self.path, e))
    }

    fn flush(&mut self) -> Result<(), OutputError> {
        self.w.flush().map_err(|e| write_err(&self.path, e))
    }
}
