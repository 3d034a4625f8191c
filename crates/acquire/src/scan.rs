//! A bounds-checked walk over the records of an MCAP file that never panics on any bytes, checks
//! every chunk's CRC and the data section's CRC, and says where the file is damaged.
//!
//! The `mcap` crate's readers (0.26, the newest release) add a record's claimed length to the
//! record header's size without checking it, which overflows and panics for a length near 2⁶⁴
//! (`sans_io/linear_reader.rs`), and its plain reader skips the chunk CRCs. This walk checks
//! every length against the bytes that remain before it slices, validates a chunk whole (its
//! CRC, then every record inside it) before yielding any of its records, and hands only the
//! bodies of the record kinds the recording uses (header, channel, metadata, message) to
//! `mcap::read::parse_record`, whose parsers of those kinds check their own lengths.
//!
//! Layout (the MCAP specification): the magic `\x89MCAP0\r\n`; records of an opcode byte, a
//! little-endian `u64` body length and the body; a chunk's body is its header
//! (`message_start_time`, `message_end_time`, `uncompressed_size` as `u64`, `uncompressed_crc`
//! as `u32`, the compression as a `u32`-prefixed string, the records' length as `u64`) and the
//! records; the data section ends with a data end record holding the CRC-32 of every byte
//! before it; then the summary, the footer and the magic again.

use mcap::records::{Record, op};

/// The first (and last) bytes of every MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// An opcode and a body length.
const RECORD_HEADER_LEN: usize = 9;

/// The CRC-32 of MCAP (IEEE 802.3, as zlib's `crc32`).
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Where and how a recording is damaged, or that it ends early.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The byte offset in the file of the record where reading stopped (of the file's end for
    /// a file cut between two records).
    pub offset: u64,
    /// The chunk (numbered from 1 in file order) the damage is in, if it is in one.
    pub chunk: Option<usize>,
    /// What is wrong.
    pub kind: DamageKind,
}

/// What is wrong with a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum DamageKind {
    /// The file ends between two records without a footer: the run did not finish.
    NoFooter,
    /// A record claims more bytes than the file has left: the file was cut off inside it, or
    /// its length field is damaged.
    CutOff {
        /// The body length the record claims (`None`: the file ends inside the record's own
        /// 9-byte opcode and length).
        claimed: Option<u64>,
        /// The bytes that follow its header.
        left: u64,
    },
    /// A chunk's records do not match the CRC-32 stored in its header.
    ChunkCrc {
        /// The CRC the chunk stores.
        stored: u32,
        /// The CRC of its records as read.
        computed: u32,
    },
    /// The data section does not match the CRC-32 stored in its data end record: a byte outside
    /// the chunks (header, metadata) is damaged.
    DataSectionCrc {
        /// The CRC the data end record stores.
        stored: u32,
        /// The CRC of the data section as read.
        computed: u32,
    },
    /// A record (or a chunk's header, or a record inside a chunk) does not parse.
    Malformed(String),
    /// A chunk is compressed, which the recorder never does and this build does not read.
    Compressed(String),
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = grouped(self.offset);
        let place = match self.chunk {
            Some(chunk) => format!("chunk {chunk}"),
            None => "the record".to_owned(),
        };
        match &self.kind {
            DamageKind::NoFooter => write!(
                f,
                "the file ends at byte {at} without a footer (the run did not finish)"
            ),
            DamageKind::CutOff {
                claimed: Some(claimed),
                left,
            } => write!(
                f,
                "{place} at byte {at} is cut off (it claims {} bytes, {} follow)",
                grouped(*claimed),
                grouped(*left)
            ),
            DamageKind::CutOff { claimed: None, .. } => {
                write!(
                    f,
                    "the file is cut off at byte {at}, inside a record's length"
                )
            }
            DamageKind::ChunkCrc { .. } => write!(f, "{place} damaged (CRC mismatch) at byte {at}"),
            DamageKind::DataSectionCrc { .. } => write!(
                f,
                "the data section's CRC does not match (a byte outside the chunks, before byte {at}, is damaged)"
            ),
            DamageKind::Malformed(cause) => write!(f, "{place} damaged ({cause}) at byte {at}"),
            DamageKind::Compressed(compression) => write!(
                f,
                "{place} at byte {at} is compressed ({compression}), which tscal does not read"
            ),
        }
    }
}

/// A number with its thousands grouped by spaces (`5 312 004`), as the messages print offsets.
pub fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// Why the bytes are not an MCAP file at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct NotMcap(pub String);

/// The records read from the intact part of a file, in file order, and how reading ended.
#[derive(Debug)]
pub struct Scan<'a> {
    /// The records of the data section before the first damage: top-level header, channel and
    /// metadata records, and the records of every chunk whose CRC and contents are intact.
    pub records: Vec<Record<'a>>,
    /// Chunks whose records are in `records`.
    pub chunks: usize,
    /// `None` when the file is complete and intact (footer, matching CRCs).
    pub damage: Option<Damage>,
}

/// Walks `bytes` (see the module's documentation). Fails only when the bytes do not start as
/// an MCAP file (magic and header record); any later damage ends the walk with the records
/// before it.
pub fn scan(bytes: &[u8]) -> Result<Scan<'_>, NotMcap> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC[..] {
        return Err(NotMcap("no MCAP magic at its start".into()));
    }
    let mut walk = Walk {
        bytes,
        offset: MAGIC.len(),
        records: Vec::new(),
        chunks: 0,
    };
    match walk.next_record() {
        Ok(Some((op::HEADER, body))) => {
            let header = mcap::read::parse_record(op::HEADER, body)
                .map_err(|e| NotMcap(format!("its header record does not parse: {e}")))?;
            walk.records.push(header);
        }
        Ok(Some((opcode, _))) => {
            return Err(NotMcap(format!(
                "its first record is not a header (opcode {opcode:#04x})"
            )));
        }
        Ok(None) | Err(_) => return Err(NotMcap("no header record after its magic".into())),
    }
    let damage = walk.data_section().err();
    Ok(Scan {
        records: walk.records,
        chunks: walk.chunks,
        damage,
    })
}

struct Walk<'a> {
    bytes: &'a [u8],
    /// The offset of the next record.
    offset: usize,
    records: Vec<Record<'a>>,
    chunks: usize,
}

impl<'a> Walk<'a> {
    fn damage(&self, offset: usize, chunk: Option<usize>, kind: DamageKind) -> Damage {
        Damage {
            offset: offset as u64,
            chunk,
            kind,
        }
    }

    /// The next record's opcode and body, or `None` at the end of the bytes; the offset moves
    /// past it.
    fn next_record(&mut self) -> Result<Option<(u8, &'a [u8])>, Damage> {
        let start = self.offset;
        let rest = &self.bytes[start..];
        if rest.is_empty() {
            return Ok(None);
        }
        let (opcode, body) =
            split_record(rest).map_err(|kind| self.damage(start, self.chunk_at(rest), kind))?;
        self.offset = start + RECORD_HEADER_LEN + body.len();
        Ok(Some((opcode, body)))
    }

    /// The number the chunk starting at `rest` would get, if `rest` starts with a chunk.
    fn chunk_at(&self, rest: &[u8]) -> Option<usize> {
        (rest.first() == Some(&op::CHUNK)).then_some(self.chunks + 1)
    }

    /// Reads the data section after the header, up to its data end record, and then the
    /// summary up to the footer.
    fn data_section(&mut self) -> Result<(), Damage> {
        loop {
            let start = self.offset;
            let Some((opcode, body)) = self.next_record()? else {
                return Err(self.damage(start, None, DamageKind::NoFooter));
            };
            match opcode {
                op::CHUNK => self.chunk(start, body)?,
                op::DATA_END => {
                    self.data_end(start, body)?;
                    return self.summary();
                }
                op::FOOTER => return Ok(()),
                op::CHANNEL | op::METADATA | op::MESSAGE => {
                    let record = mcap::read::parse_record(opcode, body).map_err(|e| {
                        self.damage(start, None, DamageKind::Malformed(e.to_string()))
                    })?;
                    self.records.push(record);
                }
                // Schemas, indexes, attachments, unknown opcodes: not needed to read a run.
                _ => {}
            }
        }
    }

    /// Checks a chunk whole and keeps its records.
    fn chunk(&mut self, start: usize, body: &'a [u8]) -> Result<(), Damage> {
        let number = self.chunks + 1;
        let malformed =
            |what: &str| self.damage(start, Some(number), DamageKind::Malformed(what.to_owned()));
        let mut cursor = Cursor(body);
        // message_start_time, message_end_time, uncompressed_size.
        cursor
            .skip(24)
            .ok_or_else(|| malformed("chunk header cut short"))?;
        let stored = cursor
            .u32()
            .ok_or_else(|| malformed("chunk header cut short"))?;
        let compression = cursor
            .string()
            .ok_or_else(|| malformed("chunk header's compression unreadable"))?;
        let length = cursor
            .u64()
            .ok_or_else(|| malformed("chunk header cut short"))?;
        let records = usize::try_from(length)
            .ok()
            .and_then(|n| cursor.take(n))
            .ok_or_else(|| malformed("chunk records longer than the chunk"))?;
        if !compression.is_empty() {
            return Err(self.damage(
                start,
                Some(number),
                DamageKind::Compressed(String::from_utf8_lossy(compression).into_owned()),
            ));
        }
        let computed = CRC32.checksum(records);
        if stored != 0 && computed != stored {
            return Err(self.damage(
                start,
                Some(number),
                DamageKind::ChunkCrc { stored, computed },
            ));
        }
        let mut inner = Vec::new();
        let mut rest = records;
        while !rest.is_empty() {
            let (opcode, record_body) = split_record(rest)
                .map_err(|_| malformed("a record inside the chunk is longer than the chunk"))?;
            rest = &rest[RECORD_HEADER_LEN + record_body.len()..];
            if matches!(opcode, op::CHANNEL | op::MESSAGE | op::METADATA) {
                let record = mcap::read::parse_record(opcode, record_body)
                    .map_err(|e| malformed(&format!("a record inside it: {e}")))?;
                inner.push(record);
            }
        }
        self.records.append(&mut inner);
        self.chunks = number;
        Ok(())
    }

    /// Checks the data section's CRC: that of every byte before the data end record.
    fn data_end(&self, start: usize, body: &[u8]) -> Result<(), Damage> {
        let stored = Cursor(body).u32().ok_or_else(|| {
            self.damage(
                start,
                None,
                DamageKind::Malformed("data end record cut short".into()),
            )
        })?;
        let computed = CRC32.checksum(&self.bytes[..start]);
        if stored != 0 && computed != stored {
            return Err(self.damage(start, None, DamageKind::DataSectionCrc { stored, computed }));
        }
        Ok(())
    }

    /// Walks the summary records up to the footer and the closing magic.
    fn summary(&mut self) -> Result<(), Damage> {
        loop {
            let start = self.offset;
            match self.next_record()? {
                None => return Err(self.damage(start, None, DamageKind::NoFooter)),
                Some((op::FOOTER, _)) => {
                    return if self.bytes.get(self.offset..) == Some(&MAGIC[..]) {
                        Ok(())
                    } else {
                        Err(self.damage(
                            self.offset,
                            None,
                            DamageKind::Malformed("no MCAP magic after the footer".into()),
                        ))
                    };
                }
                Some(_) => {}
            }
        }
    }
}

/// Splits the record at the start of `bytes` into its opcode and body, checking its length
/// against the bytes there are.
fn split_record(bytes: &[u8]) -> Result<(u8, &[u8]), DamageKind> {
    let left = bytes.len().saturating_sub(RECORD_HEADER_LEN) as u64;
    let mut cursor = Cursor(bytes);
    let (Some(opcode), Some(claimed)) = (cursor.u8(), cursor.u64()) else {
        return Err(DamageKind::CutOff {
            claimed: None,
            left,
        });
    };
    let body = usize::try_from(claimed)
        .ok()
        .and_then(|n| cursor.take(n))
        .ok_or(DamageKind::CutOff {
            claimed: Some(claimed),
            left,
        })?;
    Ok((opcode, body))
}

/// Little-endian fields off the front of a slice, `None` where the slice is too short.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.0.len() {
            return None;
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Some(head)
    }

    fn skip(&mut self, n: usize) -> Option<()> {
        self.take(n).map(|_| ())
    }

    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }

    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
    }

    fn string(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()?;
        self.take(usize::try_from(n).ok()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_grouped_by_thousands() {
        assert_eq!(grouped(0), "0");
        assert_eq!(grouped(999), "999");
        assert_eq!(grouped(1000), "1 000");
        assert_eq!(grouped(5_312_004), "5 312 004");
        assert_eq!(grouped(u64::MAX), "18 446 744 073 709 551 615");
    }

    #[test]
    fn a_length_near_two_to_the_64_is_a_cut_off_record() {
        let mut bytes = MAGIC.to_vec();
        bytes.push(op::HEADER);
        bytes.extend_from_slice(&[0xff; 8]);
        bytes.extend_from_slice(&[0; 16]);
        assert_eq!(
            split_record(&bytes[8..]),
            Err(DamageKind::CutOff {
                claimed: Some(u64::MAX),
                left: 16
            })
        );
        assert!(scan(&bytes).is_err(), "no readable header");
    }
}
