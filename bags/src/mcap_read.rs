//! A scanning MCAP reader: every record of the data section, chunks decompressed and checked.
//!
//! It reads files front to back rather than through the summary, so a file cut short (a crashed
//! recorder) still yields every complete record before the cut, and a damaged chunk is reported
//! with its offset while the chunks after it are still read.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::BagError;
use crate::storage::{Buffer, ChannelInfo, Entry, StorageContents};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;

struct Schema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.data.len().saturating_sub(self.pos) < n {
            return None;
        }
        let out = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Some(out)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        Some(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
    fn bytes_u32(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn map(&mut self) -> Option<BTreeMap<String, String>> {
        let bytes = self.bytes_u32()?;
        let mut inner = Cursor {
            data: bytes,
            pos: 0,
        };
        let mut out = BTreeMap::new();
        while inner.pos < bytes.len() {
            let k = inner.string()?;
            let v = inner.string()?;
            out.insert(k, v);
        }
        Some(out)
    }
}

struct Scan<'p> {
    path: &'p Path,
    keep_prefix: bool,
    schemas: BTreeMap<u16, Schema>,
    contents: StorageContents,
}

impl Scan<'_> {
    fn error(&self, offset: u64, reason: impl Into<String>) -> BagError {
        BagError::Storage {
            path: self.path.to_path_buf(),
            offset,
            reason: reason.into(),
        }
    }

    /// Scan records in `data` (buffer `buffer` of the file); `base` is the file offset of
    /// `data[0]` for error messages. Returns false at a footer.
    fn records(
        &mut self,
        buffer: usize,
        data: &[u8],
        start: usize,
        base: u64,
        in_chunk: bool,
    ) -> Result<bool, BagError> {
        let mut pos = start;
        while pos < data.len() {
            let record_at = base + pos as u64;
            if data.len() - pos < 9 {
                return Err(self.error(
                    record_at,
                    format!("truncated record header ({} bytes left)", data.len() - pos),
                ));
            }
            let op = data[pos];
            let len = u64::from_le_bytes(data[pos + 1..pos + 9].try_into().expect("8 bytes"));
            let body_start = pos + 9;
            let left = (data.len() - body_start) as u64;
            if len > left {
                return Err(self.error(
                    record_at,
                    format!("truncated record (opcode 0x{op:02x}): needs {len} bytes, {left} left"),
                ));
            }
            let body_end = body_start + len as usize;
            let body = &data[body_start..body_end];
            let malformed = |what: &str| self.error(record_at, format!("malformed {what} record"));
            match op {
                OP_SCHEMA => {
                    let mut c = Cursor { data: body, pos: 0 };
                    let parsed = (|| {
                        let id = c.u16()?;
                        let name = c.string()?;
                        let encoding = c.string()?;
                        let data = c.bytes_u32()?.to_vec();
                        Some((
                            id,
                            Schema {
                                name,
                                encoding,
                                data,
                            },
                        ))
                    })();
                    let (id, schema) = parsed.ok_or_else(|| malformed("schema"))?;
                    self.schemas.insert(id, schema);
                }
                OP_CHANNEL => {
                    let mut c = Cursor { data: body, pos: 0 };
                    let parsed =
                        (|| Some((c.u16()?, c.u16()?, c.string()?, c.string()?, c.map()?)))();
                    let (id, schema_id, topic, message_encoding, metadata) =
                        parsed.ok_or_else(|| malformed("channel"))?;
                    let schema = self.schemas.get(&schema_id);
                    self.contents
                        .channels
                        .entry(id)
                        .or_insert_with(|| ChannelInfo {
                            topic,
                            type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                            message_encoding,
                            qos_text: metadata
                                .get("offered_qos_profiles")
                                .cloned()
                                .unwrap_or_default(),
                            type_description_hash: metadata
                                .get("topic_type_hash")
                                .cloned()
                                .unwrap_or_default(),
                            definition_encoding: schema
                                .map(|s| s.encoding.clone())
                                .unwrap_or_default(),
                            definition: schema
                                .map(|s| String::from_utf8_lossy(&s.data).into_owned()),
                        });
                }
                OP_MESSAGE => {
                    if body.len() < 22 {
                        return Err(malformed("message"));
                    }
                    let channel = u16::from_le_bytes(body[0..2].try_into().expect("2"));
                    let log_time = u64::from_le_bytes(body[6..14].try_into().expect("8"));
                    let publish_time = u64::from_le_bytes(body[14..22].try_into().expect("8"));
                    self.contents.entries.push(Entry {
                        log_time,
                        publish_time,
                        topic: channel,
                        buffer: buffer as u32,
                        start: (body_start + 22) as u64,
                        len: (len - 22) as u32,
                    });
                }
                OP_CHUNK if !in_chunk => {
                    // A damaged chunk's length field was intact: the records after it are read.
                    if let Err(e) = self.chunk(data, body_start, body_end, record_at) {
                        if !self.keep_prefix {
                            return Err(e);
                        }
                        self.contents.damage.push(e);
                    }
                }
                OP_FOOTER => return Ok(false),
                // Header, data end, indexes, statistics, attachments, metadata: reading the
                // messages themselves needs none of them.
                _ => {}
            }
            pos = body_end;
        }
        Ok(true)
    }

    /// A chunk whose body is `file[body_start..body_end]`. Uncompressed records are indexed
    /// in place in the file (buffer 0); decompressed ones get a buffer of their own.
    fn chunk(
        &mut self,
        file: &[u8],
        body_start: usize,
        body_end: usize,
        record_at: u64,
    ) -> Result<(), BagError> {
        let body = &file[body_start..body_end];
        let mut c = Cursor { data: body, pos: 0 };
        let parsed = (|| {
            let _start = c.u64()?;
            let _end = c.u64()?;
            let size = c.u64()?;
            let crc = c.u32()?;
            let compression = c.string()?;
            let n = c.u64()? as usize;
            let records = c.take(n)?;
            Some((size, crc, compression, records))
        })();
        let (size, crc, compression, records) =
            parsed.ok_or_else(|| self.error(record_at, "malformed chunk record"))?;
        let corrupt = |reason: String| self.error(record_at, format!("corrupt chunk: {reason}"));
        if compression.is_empty() {
            if records.len() as u64 != size {
                return Err(corrupt(format!(
                    "{} record bytes, header says {size}",
                    records.len()
                )));
            }
            if crc != 0 && crc32fast::hash(records) != crc {
                return Err(corrupt("CRC mismatch".to_string()));
            }
            let records_start = body_start + c.pos - records.len();
            let end = records_start + records.len();
            return self
                .records(0, &file[..end], records_start, 0, true)
                .map(|_| ());
        }
        let data = match compression.as_str() {
            "zstd" => zstd::bulk::decompress(records, size as usize)
                .map_err(|e| corrupt(format!("zstd: {e}")))?,
            "lz4" => {
                let mut out = Vec::with_capacity(size as usize);
                let mut decoder =
                    lz4::Decoder::new(records).map_err(|e| corrupt(format!("lz4: {e}")))?;
                std::io::copy(&mut decoder, &mut out).map_err(|e| corrupt(format!("lz4: {e}")))?;
                out
            }
            other => {
                return Err(self.error(
                    record_at,
                    format!("unsupported chunk compression `{other}`"),
                ))
            }
        };
        if data.len() as u64 != size {
            return Err(corrupt(format!(
                "{} bytes after decompression, header says {size}",
                data.len()
            )));
        }
        if crc != 0 && crc32fast::hash(&data) != crc {
            return Err(corrupt("CRC mismatch".to_string()));
        }
        let buffer = self.contents.buffers.len();
        self.contents.buffers.push(Buffer::Owned(Vec::new()));
        let result = self.records(buffer, &data, 0, record_at, true);
        self.contents.buffers[buffer] = Buffer::Owned(data);
        result.map(|_| ())
    }
}

/// Read an MCAP file. With `keep_prefix`, damage (truncation, a corrupt chunk) is returned
/// in `StorageContents::damage` along with everything readable; without, it is the error.
pub fn read_mcap(path: &Path, keep_prefix: bool) -> Result<StorageContents, BagError> {
    let file = std::fs::File::open(path).map_err(|e| BagError::io(path, e))?;
    // SAFETY: the map is read-only; rosbag2 files are not modified while they are read.
    // Populating the whole map at once is cheaper than a page fault per 4 KiB: every page is read.
    let map = unsafe { memmap2::MmapOptions::new().populate().map(&file) }
        .map_err(|e| BagError::io(path, e))?;
    if map.len() < MAGIC.len() || &map[..MAGIC.len()] != MAGIC {
        return Err(BagError::Storage {
            path: path.to_path_buf(),
            offset: 0,
            reason: "not an MCAP file (bad magic)".to_string(),
        });
    }
    let mut scan = Scan {
        path,
        keep_prefix,
        schemas: BTreeMap::new(),
        contents: StorageContents::default(),
    };
    // Buffer 0 is the file itself, put in place once the scan no longer borrows it.
    scan.contents.buffers.push(Buffer::Owned(Vec::new()));
    let file_len = map.len() as u64;
    let result = scan
        .records(0, &map, MAGIC.len(), 0, false)
        .and_then(|more| {
            if more {
                // Every record was whole but the file was never closed (a crashed recorder).
                Err(scan.error(
                    file_len,
                    "the file ends without an MCAP footer (not closed)",
                ))
            } else {
                Ok(())
            }
        });
    scan.contents.buffers[0] = Buffer::Mapped(map);
    match result {
        Ok(()) => Ok(scan.contents),
        Err(e) if keep_prefix => {
            scan.contents.damage.push(e);
            Ok(scan.contents)
        }
        Err(e) => Err(e),
    }
}
