//! The checks behind the fuzz targets in `fuzz/` and the corpus tests in `tests/fuzz_corpus.rs`,
//! kept here so that both run the same code. Not part of the API.
//!
//! Each function takes arbitrary bytes, hands them to the codec as the driver (or the virtual
//! instrument) would, and panics only when a codec breaks a promise (a panic inside it, or a
//! parsed value that its own encoder does not reproduce): a panic here is a finding, never a
//! rejected input.

use crate::geocom::codec::{self, Fields, Value};
use crate::inclinometer::bwsensing::{self, READ_ANGLES, REPLY_BIT};
use crate::modbus::{self, ReadFunction, ReadRequest};
use crate::table::zaber;

/// The lines of `bytes` as [`crate::transport::Transport::read_line`] returns them: split at LF,
/// one CR before it removed, invalid UTF-8 as U+FFFD.
fn lines(bytes: &[u8]) -> impl Iterator<Item = String> + '_ {
    bytes.split(|&b| b == b'\n').map(|line| {
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        String::from_utf8_lossy(line).into_owned()
    })
}

/// [`codec::parse_reply`] and [`codec::parse_request`] on every line of `bytes`. A line that
/// parses, and whose fields all read as a GeoCOM type, must encode into a line that parses to
/// the same header and, field by field, the same typed values.
pub fn geocom_lines(bytes: &[u8]) {
    for line in lines(bytes) {
        if let Ok(reply) = codec::parse_reply(&line) {
            let tr_id = reply.tr_id.unwrap_or(0);
            // A reply without a return code (rc_com ≠ 0) is written with 0 there.
            let rc = reply.rc.unwrap_or(0);
            let again = reencode(&reply.values, codec::parse_reply, |values| {
                codec::encode_reply(reply.rc_com, tr_id, rc, values, reply.has_checksum)
            });
            if let Some(again) = again {
                assert_eq!(
                    (again.rc_com, again.rc.unwrap_or(0), again.has_checksum),
                    (reply.rc_com, rc, reply.has_checksum)
                );
                if reply.tr_id.is_some() {
                    assert_eq!(again.tr_id, reply.tr_id);
                }
            }
        }
        if let Ok(request) = codec::parse_request(&line) {
            let tr_id = request.tr_id.unwrap_or(0);
            let again = reencode(&request.params, codec::parse_request, |params| {
                codec::encode_request(request.rpc, tr_id, params, request.has_checksum)
            });
            if let Some(again) = again {
                assert_eq!(
                    (again.rpc, again.has_checksum),
                    (request.rpc, request.has_checksum)
                );
                if request.tr_id.is_some() {
                    assert_eq!(again.tr_id, request.tr_id);
                }
            }
        }
    }
}

/// A GeoCOM line's reply or request, with the fields it carries.
trait WithFields {
    fn fields(&self) -> &Fields;
}

impl WithFields for codec::ReplyFrame {
    fn fields(&self) -> &Fields {
        &self.values
    }
}

impl WithFields for codec::RequestFrame {
    fn fields(&self) -> &Fields {
        &self.params
    }
}

/// Encodes the typed `fields` with `encode` and parses the line again; checks that the fields
/// read back as the same values. `None` when a field reads as no GeoCOM type (nothing to
/// re-encode) or a string is beyond Latin-1 (the only thing the encoder refuses).
fn reencode<F: WithFields>(
    fields: &Fields,
    parse: fn(&str) -> Result<F, codec::ParseError>,
    encode: impl FnOnce(&[Value]) -> Result<String, codec::EncodeError>,
) -> Option<F> {
    let values = typed(fields)?;
    let Ok(encoded) = encode(&values) else {
        assert_not_latin1(&values);
        return None;
    };
    let again = parse(strip_terminator(&encoded, codec::TERMINATOR))
        .unwrap_or_else(|e| panic!("re-encoded line {encoded:?} does not parse: {e}"));
    assert_same_values(&values, again.fields());
    Some(again)
}

/// Every field as the first GeoCOM type it reads as (a string, a byte, an integer, a double),
/// `None` if one reads as none of them.
fn typed(fields: &Fields) -> Option<Vec<Value>> {
    (0..fields.len())
        .map(|i| {
            fields
                .string(i)
                .map(Value::Str)
                .or_else(|_| fields.byte(i).map(Value::Byte))
                .or_else(|_| fields.long(i).map(Value::Long))
                .or_else(|_| fields.double(i).map(Value::Double))
                .ok()
        })
        .collect()
}

/// The encoder refuses only strings beyond Latin-1 (which the lenient parser lets through).
fn assert_not_latin1(values: &[Value]) {
    assert!(
        values.iter().any(|v| match v {
            Value::Str(s) => s.chars().any(|c| u32::from(c) > 0xff),
            _ => false,
        }),
        "encoder refused values that parsed: {values:?}"
    );
}

fn assert_same_values(values: &[Value], fields: &Fields) {
    assert_eq!(fields.len(), values.len(), "field count changed");
    for (i, value) in values.iter().enumerate() {
        match value {
            Value::Str(s) => assert_eq!(fields.string(i).as_ref(), Ok(s)),
            Value::Byte(b) => assert_eq!(fields.byte(i), Ok(*b)),
            Value::Long(n) => assert_eq!(fields.long(i), Ok(*n)),
            Value::Double(x) | Value::Decimal(x) => {
                assert_eq!(fields.double(i).map(f64::to_bits), Ok(x.to_bits()));
            }
            Value::Bool(b) => assert_eq!(fields.bool(i), Ok(*b)),
        }
    }
}

fn strip_terminator<'a>(line: &'a str, terminator: &str) -> &'a str {
    line.strip_suffix(terminator)
        .unwrap_or_else(|| panic!("encoded line {line:?} does not end in {terminator:?}"))
}

/// Modbus RTU: `bytes[5..]` as a request frame ([`ReadRequest::parse`], the slave's side) and
/// as the reply to the request that `bytes[..5]` describe (slave, function bit, start, count),
/// each as received and with its CRC corrected. A frame that parses must re-encode to the same
/// bytes.
pub fn modbus_frames(bytes: &[u8]) {
    let Some((&[slave, function, start_hi, start_lo, count], frame)) = bytes.split_first_chunk()
    else {
        return;
    };
    let request = ReadRequest {
        slave,
        function: if function & 1 == 0 {
            ReadFunction::Holding
        } else {
            ReadFunction::Input
        },
        start: u16::from_be_bytes([start_hi, start_lo]),
        count: 1 + u16::from(count) % modbus::MAX_READ_REGISTERS,
    };
    check_modbus(&request, frame);
    if let Some(body_len) = frame.len().checked_sub(2) {
        let mut fixed = frame.to_vec();
        let crc = modbus::crc16(&frame[..body_len]);
        fixed[body_len..].copy_from_slice(&crc.to_le_bytes());
        check_modbus(&request, &fixed);
    }
}

fn check_modbus(request: &ReadRequest, frame: &[u8]) {
    if let Ok(parsed) = ReadRequest::parse(frame) {
        assert_eq!(parsed.encode(), frame, "request re-encodes differently");
    }
    match request.parse_reply(frame) {
        Ok(registers) => {
            assert_eq!(registers.len(), usize::from(request.count));
            assert_eq!(request.encode_reply(&registers), frame);
        }
        // An exception frame of the standard length (slave, function | 0x80, code, CRC).
        Err(modbus::FrameError::Exception(code)) if frame.len() == 5 => {
            assert_eq!(request.encode_exception(code), frame);
        }
        Err(_) => {}
    }
}

/// Zaber ASCII: [`zaber::parse_reply`] and [`zaber::parse_command`] on every line of `bytes`.
/// A line that parses, re-encoded with a checksum, must parse to the same reply or command.
pub fn zaber_lines(bytes: &[u8]) {
    for line in lines(bytes) {
        if let Ok(reply) = zaber::parse_reply(&line) {
            let encoded = zaber::encode_reply(&reply, true);
            let again = zaber::parse_reply(strip_terminator(&encoded, "\r\n"))
                .unwrap_or_else(|e| panic!("re-encoded reply {encoded:?} does not parse: {e}"));
            assert_eq!(again, reply);
        }
        if let Ok(command) = zaber::parse_command(&line) {
            let encoded = zaber::encode_command(
                command.device,
                command.axis,
                command.id,
                &command.words.join(" "),
                true,
            );
            let again = zaber::parse_command(strip_terminator(&encoded, "\n"))
                .unwrap_or_else(|e| panic!("re-encoded command {encoded:?} does not parse: {e}"));
            assert_eq!(again, command);
        }
    }
}

/// BWSENSING 0x77: [`bwsensing::Frame::parse`] on `bytes` as received and with its checksum
/// corrected, and a read-angles reply's data through [`bwsensing::decode_angles`]. A frame that
/// parses must re-encode to the same bytes, and a decoded angle must survive
/// [`bwsensing::encode_bcd_deg`].
pub fn bwsensing_frame(bytes: &[u8]) {
    check_bwsensing(bytes);
    if let Some((_, body)) = bytes.split_last().and_then(|(_, b)| b.split_first()) {
        let mut fixed = bytes.to_vec();
        let sum = body.iter().fold(0u8, |s, &b| s.wrapping_add(b));
        if let Some(last) = fixed.last_mut() {
            *last = sum;
        }
        check_bwsensing(&fixed);
    }
}

fn check_bwsensing(bytes: &[u8]) {
    let Ok(frame) = bwsensing::Frame::parse(bytes) else {
        return;
    };
    assert_eq!(frame.encode(), bytes, "frame re-encodes differently");
    if frame.command != READ_ANGLES | REPLY_BIT {
        return;
    }
    if let Ok(angles_deg) = bwsensing::decode_angles(&frame.data) {
        for deg in angles_deg {
            let bcd = bwsensing::encode_bcd_deg(deg)
                .unwrap_or_else(|| panic!("decoded angle {deg}° does not encode"));
            assert_eq!(
                bwsensing::decode_bcd_deg(bcd),
                Some(deg),
                "angle changed through BCD"
            );
        }
    }
}
