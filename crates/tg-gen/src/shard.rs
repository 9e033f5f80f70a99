//! MCAP shards: writing one work unit's records, and reading shards back even when a
//! kill cut them off or bits flipped.
//!
//! **Layout of a shard** (the data-format contract, read by the official `mcap`
//! readers with protobuf support, no tgrasp code needed):
//! - four channels, protobuf-encoded, schemas embedded as a `FileDescriptorSet`:
//!   `/grasp` (`tgrasp.v1.Grasp`), `/use` (`tgrasp.v1.Use`), `/progress`
//!   (`tgrasp.v1.Progress`) and `/error` (`tgrasp.v1.SampleError`);
//! - a metadata record `tgrasp` (object, hand, tasks, resolved configuration,
//!   versions, unit and part);
//! - zstd chunks, one per commit. Every chunk opens and closes with a `Progress`
//!   marker, so the samples a chunk holds, and the balance counters around it, are
//!   known even when a neighbouring chunk is lost;
//! - `log_time` is the sample index (so log-time order is sample order) and
//!   `publish_time` the wall-clock time the sample was finished (ns since the epoch).
//!
//! The reader here parses the records itself instead of trusting the summary, so a
//! shard without a footer (a killed worker) is read up to its last complete chunk, a
//! chunk whose CRC or zstd stream is broken is reported as damaged and skipped, and
//! scanning resynchronises on the next valid chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::write::NoSeek;
use prost::Message as _;

use crate::record::{
    ERROR_SCHEMA, FILE_DESCRIPTOR_SET, GRASP_SCHEMA, PROGRESS_SCHEMA, USE_SCHEMA, pb,
};

/// The MCAP magic at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Topic of grasp records.
pub const GRASP_TOPIC: &str = "/grasp";
/// Topic of use records.
pub const USE_TOPIC: &str = "/use";
/// Topic of progress markers.
pub const PROGRESS_TOPIC: &str = "/progress";
/// Topic of failed samples.
pub const ERROR_TOPIC: &str = "/error";
/// Name of the metadata record every shard carries.
pub const METADATA_NAME: &str = "tgrasp";

/// The topics in the order [`ShardWriter::create`] adds their channels (ids 1..=4).
const WRITER_TOPICS: [&str; 4] = [GRASP_TOPIC, USE_TOPIC, PROGRESS_TOPIC, ERROR_TOPIC];

/// The largest chunk the reader inflates (a flipped size field must not allocate 2^60).
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// A shard that could not be written or opened.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// The file could not be created, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The shard.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The shard.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
}

/// Writes one work unit part's records as an MCAP shard.
pub struct ShardWriter {
    path: PathBuf,
    writer: mcap::Writer<NoSeek<BufWriter<File>>>,
    channels: [u16; 4],
    sequence: u32,
    open_marker: Option<pb::Progress>,
}

impl std::fmt::Debug for ShardWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShardWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

impl ShardWriter {
    /// Creates `path` with the `tgrasp` metadata and the state `start` the unit part
    /// resumes from (its opening progress marker; `None` for a merged file).
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        start: Option<&pb::Progress>,
    ) -> Result<Self, ShardError> {
        let mcap_err = |source| ShardError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(|source| ShardError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        // One zstd thread: a worker's rayon pool already uses its cores. No seeking: the
        // writer buffers each chunk and writes it whole, so a kill can cut off at most
        // the chunk being written, never leave a placeholder header behind.
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(None)
            .disable_seeking(true)
            .library(concat!("tgrasp ", env!("CARGO_PKG_VERSION")))
            .create(NoSeek::new(BufWriter::new(file)))
            .map_err(mcap_err)?;
        let mut channel = |schema: &str, topic: &str| -> Result<u16, mcap::McapError> {
            let id = writer.add_schema(schema, "protobuf", FILE_DESCRIPTOR_SET)?;
            writer.add_channel(id, topic, "protobuf", &BTreeMap::new())
        };
        let channels = [
            channel(GRASP_SCHEMA, GRASP_TOPIC).map_err(mcap_err)?,
            channel(USE_SCHEMA, USE_TOPIC).map_err(mcap_err)?,
            channel(PROGRESS_SCHEMA, PROGRESS_TOPIC).map_err(mcap_err)?,
            channel(ERROR_SCHEMA, ERROR_TOPIC).map_err(mcap_err)?,
        ];
        // The definitions get a chunk of their own, so damage to data cannot take them.
        writer.flush().map_err(mcap_err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: METADATA_NAME.to_string(),
                metadata: metadata.clone(),
            })
            .map_err(mcap_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels,
            sequence: 0,
            open_marker: start.cloned(),
        })
    }

    /// The shard's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, channel: usize, log_time: u64, data: &[u8]) -> Result<(), ShardError> {
        if let Some(marker) = self.open_marker.take() {
            self.raw(2, marker.next_index, &marker.encode_to_vec())?;
        }
        self.raw(channel, log_time, data)
    }

    fn raw(&mut self, channel: usize, log_time: u64, data: &[u8]) -> Result<(), ShardError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time,
            publish_time: now_ns(),
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| ShardError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Appends a grasp record.
    pub fn grasp(&mut self, g: &pb::Grasp) -> Result<(), ShardError> {
        self.write(0, g.sample_index, &g.encode_to_vec())
    }

    /// Appends a use record.
    pub fn use_record(&mut self, u: &pb::Use) -> Result<(), ShardError> {
        self.write(1, u.sample_index, &u.encode_to_vec())
    }

    /// Appends a failed sample.
    pub fn error(&mut self, e: &pb::SampleError) -> Result<(), ShardError> {
        self.write(3, e.sample_index, &e.encode_to_vec())
    }

    /// Closes the current chunk with the marker `p` and flushes it to the file: every
    /// sample below `p.next_index` now survives a kill.
    pub fn commit(&mut self, p: &pb::Progress) -> Result<(), ShardError> {
        self.write(2, p.next_index, &p.encode_to_vec())?;
        self.writer.flush().map_err(|source| ShardError::Mcap {
            path: self.path.clone(),
            source,
        })?;
        self.open_marker = Some(p.clone());
        Ok(())
    }

    /// Closes the current chunk without a marker (merged files).
    pub fn flush_chunk(&mut self) -> Result<(), ShardError> {
        self.writer.flush().map_err(|source| ShardError::Mcap {
            path: self.path.clone(),
            source,
        })
    }

    /// Writes the summary and footer (after the last [`ShardWriter::commit`]).
    pub fn finish(mut self) -> Result<(), ShardError> {
        let mcap_err = |source| ShardError::Mcap {
            path: self.path.clone(),
            source,
        };
        self.writer.finish().map_err(mcap_err)?;
        let file = self.writer.into_inner().into_inner();
        let file = file.into_inner().map_err(|e| ShardError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })?;
        file.sync_data().map_err(|source| ShardError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

/// A stretch of a shard that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Damage {
    /// First byte of the damaged stretch.
    pub start_byte: u64,
    /// One past its last byte.
    pub end_byte: u64,
    /// What was wrong.
    pub reason: String,
    /// The sample indices whose records were lost, `[first, end)`, where known.
    pub samples: Option<(u64, u64)>,
}

/// One intact chunk's opening and closing markers.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkSpan {
    /// The state the chunk starts from.
    pub open: Option<pb::Progress>,
    /// The state after its last sample.
    pub close: Option<pb::Progress>,
}

/// Everything readable in one shard.
#[derive(Debug, Clone, Default)]
pub struct ShardContents {
    /// The file.
    pub path: PathBuf,
    /// Its size in bytes.
    pub bytes: u64,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Schema names seen.
    pub schemas: Vec<String>,
    /// Grasp records, in file order.
    pub grasps: Vec<pb::Grasp>,
    /// Use records, in file order.
    pub uses: Vec<pb::Use>,
    /// Failed samples.
    pub errors: Vec<pb::SampleError>,
    /// The markers of every intact data chunk, in file order.
    pub chunks: Vec<ChunkSpan>,
    /// Unreadable stretches.
    pub damaged: Vec<Damage>,
    /// Whether the footer was reached (the writer finished the file).
    pub complete: bool,
    /// Earliest and latest publish time of a record (ns since the epoch).
    pub publish_span: Option<(u64, u64)>,
}

impl ShardContents {
    /// The `tgrasp` metadata value `key`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .get(METADATA_NAME)
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }

    /// The last closing marker of an intact chunk: how far the unit part got.
    pub fn last_progress(&self) -> Option<&pb::Progress> {
        self.chunks.iter().rev().find_map(|c| c.close.as_ref())
    }
}

/// Little-endian cursor over a record body; every read is bounds-checked.
struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn new(data: &'a [u8]) -> Self {
        Self { data, at: 0 }
    }

    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.data.get(self.at..end)?;
        self.at = end;
        Some(s)
    }

    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }

    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }

    fn u32(&mut self) -> Option<u32> {
        let b = self.take(4)?;
        Some(u32::from_le_bytes(b.try_into().ok()?))
    }

    fn u64(&mut self) -> Option<u64> {
        let b = self.take(8)?;
        Some(u64::from_le_bytes(b.try_into().ok()?))
    }

    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }

    fn map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()? as usize;
        let mut inner = Cursor::new(self.take(n)?);
        let mut out = BTreeMap::new();
        while inner.at < inner.data.len() {
            let k = inner.string()?;
            let v = inner.string()?;
            out.insert(k, v);
        }
        Some(out)
    }

    fn rest(&mut self) -> &'a [u8] {
        let s = &self.data[self.at.min(self.data.len())..];
        self.at = self.data.len();
        s
    }
}

/// A record's opcode and body starting at `at`, if it fits in `data`.
fn record_at(data: &[u8], at: usize) -> Option<(u8, &[u8], usize)> {
    let mut c = Cursor::new(data.get(at..)?);
    let op = c.u8()?;
    let len = usize::try_from(c.u64()?).ok()?;
    let body = c.take(len)?;
    Some((op, body, at + 9 + len))
}

/// A parsed chunk: its header's time range and its inner records.
struct Chunk {
    start_time: u64,
    end_time: u64,
    inner: Vec<u8>,
}

fn parse_chunk(body: &[u8]) -> Result<Chunk, String> {
    let mut c = Cursor::new(body);
    let bad = || "chunk header cut short".to_string();
    let start_time = c.u64().ok_or_else(bad)?;
    let end_time = c.u64().ok_or_else(bad)?;
    let size = c.u64().ok_or_else(bad)?;
    let crc = c.u32().ok_or_else(bad)?;
    let compression = c.string().ok_or_else(bad)?;
    let len = usize::try_from(c.u64().ok_or_else(bad)?).map_err(|_| bad())?;
    let records = c
        .take(len)
        .ok_or_else(|| "chunk records cut short".to_string())?;
    if size > MAX_CHUNK_BYTES {
        return Err(format!("chunk claims {size} uncompressed bytes"));
    }
    let inner = match compression.as_str() {
        "zstd" => {
            zstd::bulk::decompress(records, size as usize).map_err(|e| format!("zstd: {e}"))?
        }
        "" => records.to_vec(),
        other => return Err(format!("unsupported chunk compression `{other}`")),
    };
    if inner.len() as u64 != size {
        return Err(format!(
            "chunk inflates to {} bytes, header says {size}",
            inner.len()
        ));
    }
    if crc != 0 && crc32fast::hash(&inner) != crc {
        return Err("chunk CRC mismatch".to_string());
    }
    Ok(Chunk {
        start_time,
        end_time,
        inner,
    })
}

/// What the inner records of one chunk (or the top level) define and carry.
#[derive(Default)]
struct Decoded {
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, String>,
}

/// A message of a known topic, decoded.
enum Item {
    Grasp(Box<pb::Grasp>),
    Use(pb::Use),
    Progress(pb::Progress),
    Error(pb::SampleError),
}

/// Reads the records of `data` (a chunk's inflated records) into `items`.
fn parse_records(
    data: &[u8],
    defs: &mut Decoded,
    items: &mut Vec<(Item, u64)>,
) -> Result<(), String> {
    let mut at = 0;
    while at < data.len() {
        let (op, body, next) =
            record_at(data, at).ok_or_else(|| format!("record at {at} cut short"))?;
        let mut c = Cursor::new(body);
        let short = || format!("record at {at} malformed");
        match op {
            mcap::records::op::SCHEMA => {
                let id = c.u16().ok_or_else(short)?;
                let name = c.string().ok_or_else(short)?;
                defs.schemas.insert(id, name);
            }
            mcap::records::op::CHANNEL => {
                let id = c.u16().ok_or_else(short)?;
                let _schema = c.u16().ok_or_else(short)?;
                let topic = c.string().ok_or_else(short)?;
                defs.channels.insert(id, topic);
            }
            mcap::records::op::MESSAGE => {
                let channel = c.u16().ok_or_else(short)?;
                let _sequence = c.u32().ok_or_else(short)?;
                let _log_time = c.u64().ok_or_else(short)?;
                let publish = c.u64().ok_or_else(short)?;
                let payload = c.rest();
                // If the definitions chunk itself was lost, the writer's fixed channel
                // order still names the topics.
                let topic = match defs.channels.get(&channel) {
                    Some(t) => t.as_str(),
                    None if defs.channels.is_empty() => WRITER_TOPICS
                        .get(usize::from(channel).wrapping_sub(1))
                        .copied()
                        .ok_or_else(|| format!("message on undefined channel {channel}"))?,
                    None => return Err(format!("message on undefined channel {channel}")),
                };
                let decode = |e: prost::DecodeError| format!("{topic}: {e}");
                let item = match topic {
                    GRASP_TOPIC => {
                        Item::Grasp(Box::new(pb::Grasp::decode(payload).map_err(decode)?))
                    }
                    USE_TOPIC => Item::Use(pb::Use::decode(payload).map_err(decode)?),
                    PROGRESS_TOPIC => {
                        Item::Progress(pb::Progress::decode(payload).map_err(decode)?)
                    }
                    ERROR_TOPIC => Item::Error(pb::SampleError::decode(payload).map_err(decode)?),
                    _ => {
                        at = next;
                        continue;
                    }
                };
                items.push((item, publish));
            }
            _ => {}
        }
        at = next;
    }
    Ok(())
}

/// Reads everything intact in the shard at `path` (see the module docs).
pub fn read_shard(path: &Path) -> Result<ShardContents, ShardError> {
    let data = std::fs::read(path).map_err(|source| ShardError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(read_shard_bytes(path, &data))
}

/// [`read_shard`] on bytes already in memory; `path` only names them.
pub fn read_shard_bytes(path: &Path, data: &[u8]) -> ShardContents {
    let mut out = ShardContents {
        path: path.to_path_buf(),
        bytes: data.len() as u64,
        ..ShardContents::default()
    };
    let len = data.len() as u64;
    if data.len() < MAGIC.len() || &data[..MAGIC.len()] != MAGIC {
        out.damaged.push(Damage {
            start_byte: 0,
            end_byte: len,
            reason: "not an MCAP file (bad magic)".to_string(),
            samples: None,
        });
        return out;
    }
    let mut defs = Decoded::default();
    let mut at = MAGIC.len();
    // The last closing marker seen: where a lost chunk's samples begin.
    let mut last_close: Option<u64> = None;
    let mut pending: Option<Damage> = None;
    while at < data.len() {
        let Some((op, body, next)) = record_at(data, at) else {
            push_damage(
                &mut out,
                &mut pending,
                Damage {
                    start_byte: at as u64,
                    end_byte: len,
                    reason: "file ends inside a record (cut off)".to_string(),
                    samples: last_close.map(|s| (s, u64::MAX)),
                },
            );
            break;
        };
        match op {
            mcap::records::op::CHUNK => {
                let mut items = Vec::new();
                // Where the lost samples start is known from the last marker; where
                // they end, from the chunk's own header when it parses.
                let parsed = parse_chunk(body)
                    .map_err(|reason| (reason, last_close.map(|s| (s, u64::MAX))))
                    .and_then(|chunk| {
                        parse_records(&chunk.inner, &mut defs, &mut items)
                            .map_err(|reason| (reason, lost_range(last_close, &chunk)))
                    });
                match parsed {
                    Ok(()) => {
                        let span = absorb(&mut out, items);
                        if let Some(mut d) = pending.take() {
                            if let (Some((s, _)), Some(p)) = (d.samples, span.open.as_ref()) {
                                d.samples = Some((s, p.next_index));
                            }
                            out.damaged.push(d);
                        }
                        if let Some(c) = &span.close {
                            last_close = Some(c.next_index);
                        }
                        if span.open.is_some() || span.close.is_some() {
                            out.chunks.push(span);
                        }
                    }
                    Err((reason, samples)) => push_damage(
                        &mut out,
                        &mut pending,
                        Damage {
                            start_byte: at as u64,
                            end_byte: next as u64,
                            reason,
                            samples,
                        },
                    ),
                }
                at = next;
            }
            mcap::records::op::METADATA => {
                let mut c = Cursor::new(body);
                if let (Some(name), Some(map)) = (c.string(), c.map()) {
                    // Where the part starts: the lost range of a damaged first chunk.
                    if name == METADATA_NAME && last_close.is_none() {
                        last_close = map.get("resumed_at").and_then(|v| v.parse().ok());
                    }
                    out.metadata.insert(name, map);
                }
                at = next;
            }
            mcap::records::op::SCHEMA | mcap::records::op::CHANNEL => {
                let mut items = Vec::new();
                let _ = parse_records(&data[at..next], &mut defs, &mut items);
                at = next;
            }
            mcap::records::op::FOOTER => {
                out.complete = true;
                break;
            }
            0x01 | 0x07..=0x0F => at = next,
            other => {
                // A flipped opcode or length: find the next chunk that parses.
                let resume = resync(data, at + 1);
                let end = resume.unwrap_or(data.len());
                push_damage(
                    &mut out,
                    &mut pending,
                    Damage {
                        start_byte: at as u64,
                        end_byte: end as u64,
                        reason: format!("unknown record opcode 0x{other:02x}"),
                        samples: last_close.map(|s| (s, u64::MAX)),
                    },
                );
                match resume {
                    Some(r) => at = r,
                    None => break,
                }
            }
        }
    }
    if let Some(d) = pending.take() {
        out.damaged.push(d);
    }
    out.schemas = defs.schemas.into_values().collect();
    out.schemas.sort();
    out.schemas.dedup();
    out
}

/// Damage waits in `pending` until the next intact chunk tells where its samples end;
/// adjacent damage merges.
fn push_damage(out: &mut ShardContents, pending: &mut Option<Damage>, d: Damage) {
    match pending {
        Some(p) if p.end_byte == d.start_byte => {
            p.end_byte = d.end_byte;
            p.reason = format!("{}; {}", p.reason, d.reason);
        }
        Some(_) => {
            if let Some(p) = pending.take() {
                out.damaged.push(p);
            }
            *pending = Some(d);
        }
        None => *pending = Some(d),
    }
}

fn lost_range(last_close: Option<u64>, chunk: &Chunk) -> Option<(u64, u64)> {
    let start = last_close.unwrap_or(chunk.start_time);
    Some((start, chunk.end_time.saturating_add(1)))
}

/// Adds a chunk's items to `out` and returns its markers.
fn absorb(out: &mut ShardContents, items: Vec<(Item, u64)>) -> ChunkSpan {
    let mut span = ChunkSpan {
        open: None,
        close: None,
    };
    let n = items.len();
    for (k, (item, publish)) in items.into_iter().enumerate() {
        out.publish_span = Some(match out.publish_span {
            Some((a, b)) => (a.min(publish), b.max(publish)),
            None => (publish, publish),
        });
        match item {
            Item::Grasp(g) => out.grasps.push(*g),
            Item::Use(u) => out.uses.push(u),
            Item::Error(e) => out.errors.push(e),
            Item::Progress(p) => {
                if k == 0 && n > 1 {
                    span.open = Some(p);
                } else {
                    span.close = Some(p);
                }
            }
        }
    }
    span
}

/// The offset of the next chunk at or after `from` that parses completely.
fn resync(data: &[u8], from: usize) -> Option<usize> {
    (from..data.len()).find(|&p| {
        data[p] == mcap::records::op::CHUNK
            && record_at(data, p).is_some_and(|(_, body, _)| parse_chunk(body).is_ok())
    })
}
