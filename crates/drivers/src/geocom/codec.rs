//! GeoCOM ASCII framing as pure functions over `&str` (no I/O), after the TPS1200+ GeoCOM
//! Reference Manual v1.50 §3 (framing p.7–8, encodings p.10–11):
//!
//! ```text
//! request: %R1Q,<RPC>[,<TrId>[,<CRC16>]]:[<P0>][,<P1>,...]<CR><LF>
//! reply:   %R1P,<RC_COM>[,<TrId>[,<CRC16>]]:[<RC>][,<V0>,<V1>,...]<CR><LF>
//! ```
//!
//! The optional checksum is CRC-16/ARC over the whole line without the `,<CRC16>` field and
//! without the terminator, sent in decimal. Strings are Latin-1 in double quotes with bytes
//! outside 0x20–0x7E as `\xHH` and `\ " % ~` escaped by a backslash; bytes are two hex digits
//! in single quotes; doubles are plain decimal with a `.`. Both directions are here so the
//! virtual instrument speaks exactly what the client parses.

use std::fmt::Write as _;

use crc::{CRC_16_ARC, Crc};

use crate::error::Transient;

/// Start of every request line.
pub const REQUEST_PREFIX: &str = "%R1Q";
/// Start of every reply line.
pub const REPLY_PREFIX: &str = "%R1P";
/// The default line terminator.
pub const TERMINATOR: &str = "\r\n";

const CHECKSUM: Crc<u16> = Crc::<u16>::new(&CRC_16_ARC);

/// CRC-16/ARC of a line as GeoCOM computes it (over the line without its CRC field).
pub fn checksum(line_without_crc: &str) -> u16 {
    CHECKSUM.checksum(line_without_crc.as_bytes())
}

/// A parameter or return value in its GeoCOM wire type.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `0` / `1`.
    Bool(bool),
    /// Decimal integer (short, long, enum).
    Long(i64),
    /// Decimal floating point; must be finite. Written as Rust prints it, so integral
    /// values have no decimal point (`0`, `1.5`).
    Double(f64),
    /// A double always written with a decimal point (`0.0`, `1.5`), as stations print their
    /// doubles; the grammar reads both spellings as a double.
    Decimal(f64),
    /// Two hex digits in single quotes, `'1F'`.
    Byte(u8),
    /// Latin-1 text in double quotes.
    Str(String),
}

/// Why a request or reply could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// A double was NaN or infinite — GeoCOM has no spelling for it; the caller computed
    /// garbage (e.g. an angle from a failed fit).
    #[error("parameter {index} is not a finite number ({value})")]
    NonFinite {
        /// Position of the parameter.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A string held a character beyond Latin-1, which GeoCOM strings cannot carry.
    #[error("parameter {index} holds {ch:?}, which is outside Latin-1")]
    NotLatin1 {
        /// Position of the parameter.
        index: usize,
        /// The offending character.
        ch: char,
    },
}

/// Why a line is not a valid GeoCOM request or reply. Positions are byte offsets in the line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// The line does not start with `%R1Q` / `%R1P`: line noise, another protocol, or a reply
    /// where a request was expected.
    #[error("line does not start with {expected}")]
    WrongPrefix {
        /// The prefix that was expected.
        expected: &'static str,
    },
    /// No `:` separates the header from the parameters: the line was truncated.
    #[error("no ':' after the header")]
    MissingColon,
    /// A header field is missing, not a number, or out of range.
    #[error("header field {field} is invalid: {text:?}")]
    BadHeader {
        /// Which header field (`RPC`, `RC_COM`, `TrId`, `CRC`).
        field: &'static str,
        /// What was found.
        text: String,
    },
    /// The header has more fields than the protocol allows.
    #[error("header has {count} fields, at most {max} allowed")]
    TooManyHeaderFields {
        /// Fields found after the prefix.
        count: usize,
        /// The protocol's maximum.
        max: usize,
    },
    /// The transmitted CRC-16/ARC differs from the one computed over the line: bit errors on
    /// the cable or a corrupted reply.
    #[error("checksum mismatch: line says {received}, computed {computed}")]
    ChecksumMismatch {
        /// The CRC in the line.
        received: u16,
        /// The CRC of the line's content.
        computed: u16,
    },
    /// A string parameter opened with `"` but never closed, or ended in a dangling escape.
    #[error("unterminated string starting at byte {position}")]
    UnterminatedString {
        /// Where the string starts.
        position: usize,
    },
    /// Two commas in a row, or a trailing comma: an empty parameter.
    #[error("empty parameter at byte {position}")]
    EmptyField {
        /// Where the empty field is.
        position: usize,
    },
    /// A reply with `RC_COM = 0` but no `RC` field.
    #[error("reply has no return code")]
    MissingReturnCode,
    /// The `RC` field is not an unsigned 16-bit number.
    #[error("return code {text:?} is not a number")]
    BadReturnCode {
        /// What was found.
        text: String,
    },
}

/// Why a parameter or value could not be read as the type the RPC expects.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FieldError {
    /// Fewer fields than the RPC defines: a reply from another RPC or a firmware that omits
    /// values.
    #[error("field {index} is missing ({count} present)")]
    Missing {
        /// The index asked for.
        index: usize,
        /// How many fields there are.
        count: usize,
    },
    /// The field is not of the expected wire type.
    #[error("field {index} should be {expected}, found {found:?}")]
    Invalid {
        /// The index asked for.
        index: usize,
        /// The expected wire type.
        expected: &'static str,
        /// The raw field.
        found: String,
    },
}

impl Transient for EncodeError {
    /// Never: the same request cannot be encoded a second time either.
    fn is_transient(&self) -> bool {
        false
    }
}

impl Transient for ParseError {
    /// Always: a reply that does not parse was corrupted or cut on the line.
    fn is_transient(&self) -> bool {
        true
    }
}

impl Transient for FieldError {
    /// Never: the reply parsed, but its values do not fit the RPC (another firmware's layout).
    fn is_transient(&self) -> bool {
        false
    }
}

/// The comma-separated fields of a request's parameters or a reply's values, raw as on the wire
/// (strings still quoted and escaped). Read them with the typed accessors.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Fields(Vec<String>);

impl Fields {
    /// How many fields there are.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True when there are no fields.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The raw text of field `index`.
    pub fn raw(&self, index: usize) -> Result<&str, FieldError> {
        self.0
            .get(index)
            .map(String::as_str)
            .ok_or(FieldError::Missing {
                index,
                count: self.0.len(),
            })
    }

    fn invalid(&self, index: usize, expected: &'static str) -> FieldError {
        FieldError::Invalid {
            index,
            expected,
            found: self.0.get(index).cloned().unwrap_or_default(),
        }
    }

    /// Field `index` as a finite double. Accepts what Rust's `f64::from_str` accepts for
    /// finite numbers (`1.5`, `-0.0`, `1e-5`), rejects `inf`/`NaN`.
    pub fn double(&self, index: usize) -> Result<f64, FieldError> {
        let text = self.raw(index)?;
        let starts_numeric =
            text.starts_with(|c: char| c.is_ascii_digit() || matches!(c, '-' | '+' | '.'));
        match text.parse::<f64>() {
            Ok(value) if starts_numeric && value.is_finite() => Ok(value),
            _ => Err(self.invalid(index, "a finite decimal number")),
        }
    }

    /// Field `index` as an integer, decimal or `0x` hexadecimal.
    pub fn long(&self, index: usize) -> Result<i64, FieldError> {
        let text = self.raw(index)?;
        let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
            Some(hex) => i64::from_str_radix(hex, 16).ok(),
            None => text.parse::<i64>().ok(),
        };
        parsed.ok_or_else(|| self.invalid(index, "an integer"))
    }

    /// Field `index` as `0` / `1`.
    pub fn bool(&self, index: usize) -> Result<bool, FieldError> {
        match self.raw(index)? {
            "0" => Ok(false),
            "1" => Ok(true),
            _ => Err(self.invalid(index, "0 or 1")),
        }
    }

    /// Field `index` as a byte, `'HH'`.
    pub fn byte(&self, index: usize) -> Result<u8, FieldError> {
        let text = self.raw(index)?;
        text.strip_prefix('\'')
            .and_then(|t| t.strip_suffix('\''))
            .filter(|hex| hex.len() == 2)
            .and_then(|hex| u8::from_str_radix(hex, 16).ok())
            .ok_or_else(|| self.invalid(index, "a byte 'HH'"))
    }

    /// Field `index` as a string: quotes removed, escapes resolved, bytes read as Latin-1.
    pub fn string(&self, index: usize) -> Result<String, FieldError> {
        let text = self.raw(index)?;
        let body = text
            .strip_prefix('"')
            .and_then(|t| t.strip_suffix('"'))
            .ok_or_else(|| self.invalid(index, "a quoted string"))?;
        unescape(body).ok_or_else(|| self.invalid(index, "a quoted string"))
    }
}

/// A parsed request line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestFrame {
    /// The RPC number.
    pub rpc: u16,
    /// The transaction id, if the request had one.
    pub tr_id: Option<u16>,
    /// Whether the request carried a (verified) checksum.
    pub has_checksum: bool,
    /// The parameters.
    pub params: Fields,
}

/// A parsed reply line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplyFrame {
    /// The communication result (0 = the request reached the RPC).
    pub rc_com: u16,
    /// The echoed transaction id (instruments wrap past 32767 into negative numbers).
    pub tr_id: Option<i32>,
    /// Whether the reply carried a (verified) checksum.
    pub has_checksum: bool,
    /// The RPC's return code; absent only when `rc_com ≠ 0`.
    pub rc: Option<u16>,
    /// The values after the return code.
    pub values: Fields,
}

/// Encodes a request line, terminator included. `tr_id` is always sent (GeoCOM echoes it);
/// with `with_checksum` the CRC-16/ARC field follows it.
pub fn encode_request(
    rpc: u16,
    tr_id: u16,
    params: &[Value],
    with_checksum: bool,
) -> Result<String, EncodeError> {
    let body = encode_values(params)?;
    Ok(frame(
        &format!("{REQUEST_PREFIX},{rpc},{tr_id}"),
        &body,
        with_checksum,
    ))
}

/// Encodes a reply line, terminator included. The manual's grammar always has an `RC` after
/// the colon, also when `rc_com ≠ 0` (then `0`, as GeoComPy writes such replies).
pub fn encode_reply(
    rc_com: u16,
    tr_id: i32,
    rc: u16,
    values: &[Value],
    with_checksum: bool,
) -> Result<String, EncodeError> {
    let mut body = rc.to_string();
    if !values.is_empty() {
        body.push(',');
        body.push_str(&encode_values(values)?);
    }
    Ok(frame(
        &format!("{REPLY_PREFIX},{rc_com},{tr_id}"),
        &body,
        with_checksum,
    ))
}

fn frame(header: &str, body: &str, with_checksum: bool) -> String {
    let line = format!("{header}:{body}");
    if with_checksum {
        format!("{header},{}:{body}{TERMINATOR}", checksum(&line))
    } else {
        format!("{line}{TERMINATOR}")
    }
}

fn encode_values(values: &[Value]) -> Result<String, EncodeError> {
    let mut out = String::new();
    for (index, value) in values.iter().enumerate() {
        if index > 0 {
            out.push(',');
        }
        match value {
            Value::Bool(b) => out.push(if *b { '1' } else { '0' }),
            Value::Long(n) => out.push_str(&n.to_string()),
            Value::Double(x) if x.is_finite() => out.push_str(&x.to_string()),
            Value::Decimal(x) if x.is_finite() => {
                let text = x.to_string();
                out.push_str(&text);
                if !text.contains('.') {
                    out.push_str(".0");
                }
            }
            Value::Double(x) | Value::Decimal(x) => {
                return Err(EncodeError::NonFinite { index, value: *x });
            }
            Value::Byte(b) => out.push_str(&format!("'{b:02X}'")),
            Value::Str(s) => {
                out.push('"');
                for ch in s.chars() {
                    let byte = u8::try_from(u32::from(ch))
                        .map_err(|_| EncodeError::NotLatin1 { index, ch })?;
                    match byte {
                        b'\\' | b'"' | b'%' | b'~' => {
                            out.push('\\');
                            out.push(ch);
                        }
                        0x20..=0x7e => out.push(ch),
                        _ => {
                            // Writing to a String cannot fail.
                            let _ = write!(out, "\\x{byte:02X}");
                        }
                    }
                }
                out.push('"');
            }
        }
    }
    Ok(out)
}

/// Resolves `\xHH` and `\c` escapes; bytes map to chars as Latin-1. `None` on a dangling or
/// malformed escape.
fn unescape(body: &str) -> Option<String> {
    let mut out = String::with_capacity(body.len());
    let mut chars = body.chars();
    while let Some(ch) = chars.next() {
        if ch != '\\' {
            out.push(ch);
            continue;
        }
        match chars.next()? {
            'x' => {
                let hex: String = [chars.next()?, chars.next()?].iter().collect();
                out.push(char::from(u8::from_str_radix(&hex, 16).ok()?));
            }
            other => out.push(other),
        }
    }
    Some(out)
}

/// Parses a request line (terminator already removed; a trailing CR is tolerated).
pub fn parse_request(line: &str) -> Result<RequestFrame, ParseError> {
    let header = Header::parse(line, REQUEST_PREFIX)?;
    let rpc = header.number(0, "RPC")?.ok_or(ParseError::BadHeader {
        field: "RPC",
        text: String::new(),
    })?;
    Ok(RequestFrame {
        rpc,
        tr_id: header.number(1, "TrId")?,
        has_checksum: header.has_checksum,
        params: split_fields(header.body, header.body_offset)?,
    })
}

/// Parses a reply line (terminator already removed; a trailing CR is tolerated). A present
/// checksum is verified.
pub fn parse_reply(line: &str) -> Result<ReplyFrame, ParseError> {
    let header = Header::parse(line, REPLY_PREFIX)?;
    let rc_com = header.number(0, "RC_COM")?.ok_or(ParseError::BadHeader {
        field: "RC_COM",
        text: String::new(),
    })?;
    let tr_id = match header.fields.get(1) {
        Some(text) => Some(text.parse::<i32>().map_err(|_| bad("TrId", text))?),
        None => None,
    };
    let mut fields = split_fields(header.body, header.body_offset)?.0.into_iter();
    let rc = match fields.next() {
        Some(text) => Some(
            text.parse::<u16>()
                .map_err(|_| ParseError::BadReturnCode { text })?,
        ),
        None if rc_com == 0 => return Err(ParseError::MissingReturnCode),
        None => None,
    };
    Ok(ReplyFrame {
        rc_com,
        tr_id,
        has_checksum: header.has_checksum,
        rc,
        values: Fields(fields.collect()),
    })
}

fn bad(field: &'static str, text: &str) -> ParseError {
    ParseError::BadHeader {
        field,
        text: text.to_owned(),
    }
}

/// The part before the colon, split, with the checksum (if any) verified.
struct Header<'a> {
    /// Header fields after the prefix, without the CRC.
    fields: Vec<&'a str>,
    has_checksum: bool,
    body: &'a str,
    body_offset: usize,
}

impl<'a> Header<'a> {
    fn parse(line: &'a str, prefix: &'static str) -> Result<Self, ParseError> {
        let line = line.strip_suffix('\r').unwrap_or(line);
        let rest = line
            .strip_prefix(prefix)
            .ok_or(ParseError::WrongPrefix { expected: prefix })?;
        let colon = rest.find(':').ok_or(ParseError::MissingColon)?;
        let (head, body) = (&rest[..colon], &rest[colon + 1..]);
        let mut fields: Vec<&str> = match head.strip_prefix(',') {
            Some(list) => list.split(',').collect(),
            None if head.is_empty() => Vec::new(),
            None => return Err(bad("RPC", head)),
        };
        if fields.len() > 3 {
            return Err(ParseError::TooManyHeaderFields {
                count: fields.len(),
                max: 3,
            });
        }
        let has_checksum = fields.len() == 3;
        if has_checksum {
            let text = fields.pop().unwrap_or_default();
            let received = text.parse::<u16>().map_err(|_| bad("CRC", text))?;
            let computed = checksum(&format!("{prefix},{}:{body}", fields.join(",")));
            if received != computed {
                return Err(ParseError::ChecksumMismatch { received, computed });
            }
        }
        Ok(Self {
            fields,
            has_checksum,
            body,
            body_offset: prefix.len() + colon + 1,
        })
    }

    fn number(&self, index: usize, field: &'static str) -> Result<Option<u16>, ParseError> {
        self.fields
            .get(index)
            .map(|text| text.parse::<u16>().map_err(|_| bad(field, text)))
            .transpose()
    }
}

/// Splits a parameter list at commas outside double quotes.
fn split_fields(body: &str, offset: usize) -> Result<Fields, ParseError> {
    let mut fields = Vec::new();
    if body.is_empty() {
        return Ok(Fields(fields));
    }
    let mut start = 0;
    let mut in_string = false;
    let mut escaped = false;
    let mut string_start = 0;
    for (i, byte) in body.bytes().enumerate() {
        if in_string {
            match (escaped, byte) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
        } else if byte == b'"' {
            in_string = true;
            string_start = i;
        } else if byte == b',' {
            fields.push(take_field(body, start, i, offset)?);
            start = i + 1;
        }
    }
    if in_string {
        return Err(ParseError::UnterminatedString {
            position: offset + string_start,
        });
    }
    fields.push(take_field(body, start, body.len(), offset)?);
    Ok(Fields(fields))
}

fn take_field(body: &str, start: usize, end: usize, offset: usize) -> Result<String, ParseError> {
    if start == end {
        return Err(ParseError::EmptyField {
            position: offset + start,
        });
    }
    Ok(body[start..end].to_owned())
}
