//! The MCAP file layer of the recorder: records, chunks, summary and footer
//! (<https://mcap.dev/spec>), for a writer that knows its schemas and channels up front.
//!
//! Why not `mcap::Writer`: the crate's writer streams every message into the chunk compressor
//! in seven small writes (opcode, length, four header fields, payload), and the per-call cost
//! of the zstd and lz4 streaming APIs (plus lz4's per-call content checksum) is about as large
//! as the compression itself: `cargo bench --bench recorder` measures the same messages through
//! `mcap::Writer` at roughly 1.6 to 2 times the CPU per tick of this layer, which would spend
//! more than half of the 5 s budget of a simulated hour at 1 kHz on recording. This layer
//! appends each message record to a reused in-memory chunk and compresses the full chunk in
//! one call, as the MCAP C++ writer does. Record layouts other than messages are serialised
//! with the `mcap` crate's own record types, so both sides agree by construction; the tests
//! read every file back with the `mcap` crate (and tests/recording_interop.rs with the
//! official Python reader).
//!
//! What it writes: magic, header; chunks (schemas and channels go into the first one); metadata
//! records (each closes the open chunk first); at [`McapFileWriter::finish`]: data end with the
//! data-section CRC, a summary section (schemas, channels, statistics, chunk indexes, metadata
//! indexes), summary offsets, footer with the summary CRC, magic. No message indexes: readers
//! locate messages through the chunk indexes or by reading linearly.
//!
//! Every chunk reaches the underlying writer in whole as soon as it closes, and nothing else is
//! buffered, so a file cut short by a crash ends in complete chunks plus at most one partial
//! record.
//!
//! Must not: know what the messages mean, allocate per message once the chunk buffer has grown
//! to its size, or panic on an I/O error.

use std::collections::BTreeMap;
use std::io::{self, Cursor, Write};

use binrw::BinWrite;
use mcap::records::{
    self, ChunkHeader, ChunkIndex, DataEnd, Header, MetadataIndex, SchemaHeader, Statistics,
    SummaryOffset, op,
};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd (level chosen by the caller).
    Zstd,
    /// lz4 frames (fast mode).
    Lz4,
    /// Uncompressed chunks.
    None,
}

impl Compression {
    /// The value of `telemetry.compression` for this setting.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "none",
        }
    }

    /// Parse a `telemetry.compression` value.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "zstd" => Some(Compression::Zstd),
            "lz4" => Some(Compression::Lz4),
            "none" => Some(Compression::None),
            _ => None,
        }
    }

    /// The chunk header's `compression` string (MCAP well-known values).
    fn mcap_name(self) -> &'static str {
        match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "",
        }
    }
}

/// How chunks are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkOptions {
    /// Compression of every chunk.
    pub compression: Compression,
    /// zstd level (ignored otherwise); negative levels are zstd's fast modes.
    pub zstd_level: i32,
    /// A chunk closes once its uncompressed records reach this size [bytes].
    pub chunk_bytes: usize,
    /// … or once its messages span this much log time [ns] (0: no time bound), so that a
    /// crash loses at most about this much of the recording at any message rate.
    pub chunk_max_ns: u64,
}

/// Bytes of a message record besides its payload: opcode 1, record length 8, channel id 2,
/// sequence 4, log time 8, publish time 8.
pub const MESSAGE_RECORD_OVERHEAD: usize = 31;

/// Slack over `chunk_bytes` reserved for the chunk buffer: the chunk closes after the message
/// that crosses the limit, so it can exceed it by one message (state messages are < 256 B).
const CHUNK_SLACK_BYTES: usize = 64 * 1024;

/// Counts and checksums every byte on its way to the file.
struct Sink<W: Write> {
    inner: W,
    pos: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Sink<W> {
    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.inner.write_all(bytes)?;
        self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }
}

struct SchemaEntry {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// The chunk being filled.
struct OpenChunk {
    records: Vec<u8>,
    /// (first, last) message log time; `None` while the chunk holds no message.
    bounds: Option<(u64, u64)>,
}

/// A chunked MCAP writer over `W` (see the module doc).
pub struct McapFileWriter<W: Write> {
    out: Sink<W>,
    opts: ChunkOptions,
    chunk: OpenChunk,
    compressed: Vec<u8>,
    scratch: Vec<u8>,
    zstd: Option<zstd::bulk::Compressor<'static>>,
    schemas: Vec<SchemaEntry>,
    channels: Vec<records::Channel>,
    message_counts: Vec<u64>,
    message_bounds: Option<(u64, u64)>,
    chunk_indexes: Vec<ChunkIndex>,
    metadata_indexes: Vec<MetadataIndex>,
}

fn binrw_error(e: binrw::Error) -> io::Error {
    io::Error::other(e.to_string())
}

/// Serialise `value` (a record body) as a whole record `[op][len][body]` appended to `buf`.
fn append_record<T>(buf: &mut Vec<u8>, opcode: u8, value: &T) -> io::Result<()>
where
    T: for<'a> BinWrite<Args<'a> = ()>,
{
    let start = buf.len();
    buf.push(opcode);
    buf.extend_from_slice(&[0; 8]);
    let body_start = buf.len();
    let mut cur = Cursor::new(&mut *buf);
    cur.set_position(body_start as u64);
    value.write_le(&mut cur).map_err(binrw_error)?;
    let body_len = (buf.len() - body_start) as u64;
    buf[start + 1..body_start].copy_from_slice(&body_len.to_le_bytes());
    Ok(())
}

fn append_schema(buf: &mut Vec<u8>, s: &SchemaEntry) -> io::Result<()> {
    let header = SchemaHeader {
        id: s.id,
        name: s.name.clone(),
        encoding: s.encoding.clone(),
    };
    let start = buf.len();
    append_record(buf, op::SCHEMA, &header)?;
    buf.extend_from_slice(&(s.data.len() as u32).to_le_bytes());
    buf.extend_from_slice(&s.data);
    let body_len = (buf.len() - start - 9) as u64;
    buf[start + 1..start + 9].copy_from_slice(&body_len.to_le_bytes());
    Ok(())
}

impl<W: Write> McapFileWriter<W> {
    /// Start a file on `out`: magic and header (`library` names the writer).
    pub fn new(out: W, library: &str, opts: ChunkOptions) -> io::Result<Self> {
        let zstd = match opts.compression {
            Compression::Zstd => Some(zstd::bulk::Compressor::new(opts.zstd_level)?),
            _ => None,
        };
        let chunk_capacity = opts.chunk_bytes + CHUNK_SLACK_BYTES;
        let mut w = Self {
            out: Sink {
                inner: out,
                pos: 0,
                crc: crc32fast::Hasher::new(),
            },
            opts,
            chunk: OpenChunk {
                records: Vec::with_capacity(chunk_capacity),
                bounds: None,
            },
            compressed: Vec::with_capacity(zstd::zstd_safe::compress_bound(chunk_capacity)),
            scratch: Vec::with_capacity(256),
            zstd,
            schemas: Vec::new(),
            channels: Vec::new(),
            message_counts: vec![0],
            message_bounds: None,
            chunk_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
        };
        let mut head = Vec::new();
        head.extend_from_slice(mcap::MAGIC);
        append_record(
            &mut head,
            op::HEADER,
            &Header {
                profile: String::new(),
                library: library.to_string(),
            },
        )?;
        w.out.put(&head)?;
        Ok(w)
    }

    /// Add a schema (into the open chunk); returns its id (1, 2, ...).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        let id = u16::try_from(self.schemas.len() + 1)
            .map_err(|_| io::Error::other("too many schemas"))?;
        let s = SchemaEntry {
            id,
            name: name.to_string(),
            encoding: encoding.to_string(),
            data: data.to_vec(),
        };
        append_schema(&mut self.chunk.records, &s)?;
        self.schemas.push(s);
        Ok(id)
    }

    /// Add a channel (into the open chunk); returns its id (1, 2, ...).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> io::Result<u16> {
        let id = u16::try_from(self.channels.len() + 1)
            .map_err(|_| io::Error::other("too many channels"))?;
        let c = records::Channel {
            id,
            schema_id,
            topic: topic.to_string(),
            message_encoding: message_encoding.to_string(),
            metadata: BTreeMap::new(),
        };
        append_record(&mut self.chunk.records, op::CHANNEL, &c)?;
        self.channels.push(c);
        self.message_counts.push(0);
        Ok(id)
    }

    /// Append one message (log time = publish time); closes the chunk once it is full.
    #[inline]
    pub fn message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        data: &[u8],
    ) -> io::Result<()> {
        let known = channel_id != 0 && usize::from(channel_id) < self.message_counts.len();
        if !known {
            return Err(io::Error::other(format!("unknown channel id {channel_id}")));
        }
        self.message_counts[usize::from(channel_id)] += 1;
        let r = &mut self.chunk.records;
        let body_len = (MESSAGE_RECORD_OVERHEAD - 9 + data.len()) as u64;
        r.push(op::MESSAGE);
        r.extend_from_slice(&body_len.to_le_bytes());
        r.extend_from_slice(&channel_id.to_le_bytes());
        r.extend_from_slice(&sequence.to_le_bytes());
        r.extend_from_slice(&log_time.to_le_bytes());
        r.extend_from_slice(&log_time.to_le_bytes());
        r.extend_from_slice(data);
        self.chunk.bounds = Some(match self.chunk.bounds {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        let span_ns = self.chunk.bounds.map_or(0, |(a, b)| b - a);
        if self.chunk.records.len() >= self.opts.chunk_bytes
            || (self.opts.chunk_max_ns > 0 && span_ns >= self.opts.chunk_max_ns)
        {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Close the open chunk (if it holds anything) and write it out.
    pub fn close_chunk(&mut self) -> io::Result<()> {
        if self.chunk.records.is_empty() {
            return Ok(());
        }
        let records = &self.chunk.records;
        let uncompressed_crc = crc32fast::hash(records);
        let data: &[u8] = match self.opts.compression {
            Compression::None => records,
            Compression::Zstd => {
                self.compressed.clear();
                self.compressed
                    .reserve(zstd::zstd_safe::compress_bound(records.len()));
                let z = self
                    .zstd
                    .as_mut()
                    .ok_or_else(|| io::Error::other("zstd compressor missing"))?;
                z.compress_to_buffer(records, &mut self.compressed)?;
                &self.compressed
            }
            Compression::Lz4 => {
                self.compressed.clear();
                let mut enc = lz4::EncoderBuilder::new()
                    .level(0)
                    // 256 KiB blocks (one per default chunk): in `cargo bench --bench
                    // recorder` about a fifth less CPU than lz4's 64 KiB default. Every block
                    // size of the LZ4 frame format (64 KiB to 4 MiB) is valid for a conforming
                    // decoder; tests/recording_interop.rs reads these files with Python's.
                    .block_size(lz4::BlockSize::Max256KB)
                    .block_mode(lz4::BlockMode::Linked)
                    // MCAP has its own CRC of the uncompressed chunk; the frame's checksums
                    // would only repeat it (the mcap crate also drops the block checksum).
                    .checksum(lz4::ContentChecksum::NoChecksum)
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(&mut self.compressed)?;
                enc.write_all(records)?;
                let (_, result) = enc.finish();
                result?;
                &self.compressed
            }
        };
        let (start, end) = self.chunk.bounds.unwrap_or((0, 0));
        let header = ChunkHeader {
            message_start_time: start,
            message_end_time: end,
            uncompressed_size: records.len() as u64,
            uncompressed_crc,
            compression: self.opts.compression.mcap_name().to_string(),
            compressed_size: data.len() as u64,
        };
        self.scratch.clear();
        append_record(&mut self.scratch, op::CHUNK, &header)?;
        let record_len = (self.scratch.len() - 9 + data.len()) as u64;
        self.scratch[1..9].copy_from_slice(&record_len.to_le_bytes());
        let chunk_start_offset = self.out.pos;
        self.out.put(&self.scratch)?;
        self.out.put(data)?;
        self.chunk_indexes.push(ChunkIndex {
            message_start_time: start,
            message_end_time: end,
            chunk_start_offset,
            chunk_length: 9 + record_len,
            message_index_offsets: BTreeMap::new(),
            message_index_length: 0,
            compression: header.compression,
            compressed_size: header.compressed_size,
            uncompressed_size: header.uncompressed_size,
        });
        if let Some((a, b)) = self.chunk.bounds {
            self.message_bounds = Some(match self.message_bounds {
                None => (a, b),
                Some((x, y)) => (x.min(a), y.max(b)),
            });
        }
        self.chunk.records.clear();
        self.chunk.bounds = None;
        self.out.inner.flush()
    }

    /// Write a metadata record (closing the open chunk first).
    pub fn metadata(&mut self, name: &str, map: BTreeMap<String, String>) -> io::Result<()> {
        self.close_chunk()?;
        let md = records::Metadata {
            name: name.to_string(),
            metadata: map,
        };
        let mut buf = Vec::new();
        append_record(&mut buf, op::METADATA, &md)?;
        let offset = self.out.pos;
        self.out.put(&buf)?;
        self.metadata_indexes.push(MetadataIndex {
            offset,
            length: buf.len() as u64,
            name: md.name,
        });
        self.out.inner.flush()
    }

    /// Messages written so far on channel `id`.
    #[must_use]
    pub fn message_count(&self, id: u16) -> u64 {
        self.message_counts
            .get(usize::from(id))
            .copied()
            .unwrap_or(0)
    }

    /// Close the file: last chunk, data end, summary, footer, magic. Returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.close_chunk()?;
        let data_section_crc = self.out.crc.clone().finalize();
        let mut end = Vec::new();
        append_record(&mut end, op::DATA_END, &DataEnd { data_section_crc })?;
        self.out.put(&end)?;

        let summary_start = self.out.pos;
        let mut s = Vec::new();
        let mut offsets = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, start: usize| {
            if s.len() > start {
                offsets.push(SummaryOffset {
                    group_opcode: opcode,
                    group_start: summary_start + start as u64,
                    group_length: (s.len() - start) as u64,
                });
            }
        };
        let at = s.len();
        for schema in &self.schemas {
            append_schema(&mut s, schema)?;
        }
        group(&mut s, op::SCHEMA, at);
        let at = s.len();
        for c in &self.channels {
            append_record(&mut s, op::CHANNEL, c)?;
        }
        group(&mut s, op::CHANNEL, at);
        let (first, last) = self.message_bounds.unwrap_or((0, 0));
        let stats = Statistics {
            message_count: self.message_counts.iter().sum(),
            schema_count: self.schemas.len() as u16,
            channel_count: self.channels.len() as u32,
            attachment_count: 0,
            metadata_count: self.metadata_indexes.len() as u32,
            chunk_count: self.chunk_indexes.len() as u32,
            message_start_time: first,
            message_end_time: last,
            channel_message_counts: self
                .channels
                .iter()
                .map(|c| (c.id, self.message_count(c.id)))
                .collect(),
        };
        let at = s.len();
        append_record(&mut s, op::STATISTICS, &stats)?;
        group(&mut s, op::STATISTICS, at);
        let at = s.len();
        for ci in &self.chunk_indexes {
            append_record(&mut s, op::CHUNK_INDEX, ci)?;
        }
        group(&mut s, op::CHUNK_INDEX, at);
        let at = s.len();
        for mi in &self.metadata_indexes {
            append_record(&mut s, op::METADATA_INDEX, mi)?;
        }
        group(&mut s, op::METADATA_INDEX, at);
        let summary_offset_start = summary_start + s.len() as u64;
        for o in &offsets {
            append_record(&mut s, op::SUMMARY_OFFSET, o)?;
        }
        // The footer's CRC covers the summary section and the footer up to the CRC itself.
        s.push(op::FOOTER);
        s.extend_from_slice(&20u64.to_le_bytes());
        s.extend_from_slice(&summary_start.to_le_bytes());
        s.extend_from_slice(&summary_offset_start.to_le_bytes());
        let summary_crc = crc32fast::hash(&s);
        s.extend_from_slice(&summary_crc.to_le_bytes());
        s.extend_from_slice(mcap::MAGIC);
        self.out.put(&s)?;
        self.out.inner.flush()?;
        Ok(self.out.inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::read::Options;

    fn sample_file(compression: Compression, chunk_bytes: usize, n: u64) -> Vec<u8> {
        let mut w = McapFileWriter::new(
            Vec::new(),
            "test",
            ChunkOptions {
                compression,
                zstd_level: 1,
                chunk_bytes,
                chunk_max_ns: 0,
            },
        )
        .expect("in-memory writer");
        let s = w
            .add_schema("pkg/msg/A", "ros2msg", b"uint64 x\n")
            .expect("schema");
        let a = w.add_channel(s, "/a", "cdr").expect("channel");
        let b = w.add_channel(s, "/b", "cdr").expect("channel");
        let _empty = w.add_channel(s, "/empty", "cdr").expect("channel");
        let mut md = BTreeMap::new();
        md.insert("k".to_string(), "v".to_string());
        w.metadata("first", md.clone()).expect("metadata");
        for i in 0..n {
            let mut data = vec![0, 1, 0, 0];
            data.extend_from_slice(&i.to_le_bytes());
            w.message(if i % 3 == 0 { b } else { a }, i as u32, 1_000 + i, &data)
                .expect("message");
        }
        w.metadata("last", md).expect("metadata");
        w.finish().expect("finish")
    }

    #[test]
    fn the_mcap_crate_reads_every_message_back_in_order() {
        for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
            let bytes = sample_file(c, 4096, 5000);
            let msgs: Vec<_> =
                mcap::MessageStream::new_with_options(&bytes, Options::ValidateChunkCrcs.into())
                    .expect("stream")
                    .collect::<Result<_, _>>()
                    .expect("every message reads");
            assert_eq!(msgs.len(), 5000, "{c:?}");
            for (i, m) in msgs.iter().enumerate() {
                assert_eq!(m.log_time, 1_000 + i as u64);
                assert_eq!(m.publish_time, m.log_time);
                assert_eq!(m.channel.topic, if i % 3 == 0 { "/b" } else { "/a" });
                assert_eq!(&m.data[4..], &(i as u64).to_le_bytes());
            }
        }
    }

    #[test]
    fn the_summary_indexes_chunks_metadata_and_counts() {
        let bytes = sample_file(Compression::Zstd, 4096, 5000);
        let summary = mcap::Summary::read(&bytes)
            .expect("summary parses")
            .expect("summary present");
        let stats = summary.stats.as_ref().expect("statistics");
        assert_eq!(stats.message_count, 5000);
        assert_eq!(stats.channel_count, 3);
        assert_eq!(stats.channel_message_counts.get(&3), Some(&0));
        assert_eq!(stats.metadata_count, 2);
        assert_eq!(stats.message_start_time, 1_000);
        assert_eq!(stats.message_end_time, 5_999);
        assert!(summary.chunk_indexes.len() > 10);
        assert_eq!(summary.channels.len(), 3);
        // every chunk index points at a chunk whose messages it bounds
        let mut n = 0;
        for ci in &summary.chunk_indexes {
            for m in summary.stream_chunk(&bytes, ci).expect("chunk") {
                let m = m.expect("message");
                assert!(m.log_time >= ci.message_start_time && m.log_time <= ci.message_end_time);
                n += 1;
            }
        }
        assert_eq!(n, 5000);
        let names: Vec<_> = summary
            .metadata_indexes
            .iter()
            .map(|mi| mcap::read::metadata(&bytes, mi).expect("metadata").name)
            .collect();
        assert_eq!(names, ["first", "last"]);
    }

    #[test]
    fn crcs_are_right() {
        let bytes = sample_file(Compression::Lz4, 4096, 3000);
        // data end CRC: everything before the data end record
        let mut data_end_at = None;
        let mut pos = 8;
        while pos < bytes.len() {
            let opcode = bytes[pos];
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
            if opcode == op::DATA_END {
                data_end_at = Some(pos);
                let crc = u32::from_le_bytes(bytes[pos + 9..pos + 13].try_into().expect("4"));
                assert_eq!(crc, crc32fast::hash(&bytes[..pos]));
                break;
            }
            pos += 9 + len as usize;
        }
        assert!(data_end_at.is_some());
        let footer = mcap::read::footer(&bytes).expect("footer");
        let crc_at = bytes.len() - 8 - 4;
        assert_eq!(
            footer.summary_crc,
            crc32fast::hash(&bytes[footer.summary_start as usize..crc_at])
        );
    }

    #[test]
    fn a_file_cut_anywhere_yields_the_messages_of_its_complete_chunks() {
        let bytes = sample_file(Compression::Zstd, 2048, 2000);
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        for cut in (100..bytes.len()).step_by(997) {
            let part = &bytes[..cut];
            let complete: u64 = summary
                .chunk_indexes
                .iter()
                .filter(|ci| ci.chunk_start_offset + ci.chunk_length <= cut as u64)
                .map(|ci| {
                    summary
                        .stream_chunk(&bytes, ci)
                        .expect("chunk")
                        .filter(|m| m.is_ok())
                        .count() as u64
                })
                .sum();
            let got = mcap::MessageStream::new(part)
                .expect("stream starts")
                .take_while(Result::is_ok)
                .count() as u64;
            assert_eq!(got, complete, "cut at {cut} of {}", bytes.len());
        }
    }

    #[test]
    fn steady_state_messages_do_not_grow_the_chunk_buffer() {
        let mut w = McapFileWriter::new(
            Vec::new(),
            "test",
            ChunkOptions {
                compression: Compression::Zstd,
                zstd_level: 1,
                chunk_bytes: 8192,
                chunk_max_ns: 0,
            },
        )
        .expect("writer");
        let s = w.add_schema("a", "ros2msg", b"uint8 x").expect("schema");
        let c = w.add_channel(s, "/a", "cdr").expect("channel");
        let data = [0u8; 200];
        for i in 0..1000 {
            w.message(c, i, u64::from(i), &data).expect("message");
        }
        let cap = w.chunk.records.capacity();
        let ccap = w.compressed.capacity();
        for i in 1000..5000 {
            w.message(c, i, u64::from(i), &data).expect("message");
        }
        assert_eq!(w.chunk.records.capacity(), cap);
        assert_eq!(w.compressed.capacity(), ccap);
    }

    #[test]
    fn a_message_on_an_unknown_channel_is_an_error() {
        let mut w = McapFileWriter::new(
            Vec::new(),
            "test",
            ChunkOptions {
                compression: Compression::None,
                zstd_level: 1,
                chunk_bytes: 8192,
                chunk_max_ns: 0,
            },
        )
        .expect("writer");
        assert!(w.message(0, 0, 0, &[]).is_err());
        assert!(w.message(7, 0, 0, &[]).is_err());
    }
}
