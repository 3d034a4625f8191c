//! Zaber ASCII framing as pure functions over `&str`: command and reply lines, the `:CC`
//! checksum, and the three scopes a command can address — one axis (`/1 2 get pos`), a whole
//! device (`/1 0 get deviceid`, or `/1 get deviceid`), every device on the chain (`/0 0 …` or
//! a bare `/get deviceid`, answered by each device in turn).

use super::flags::{FlagClass, flag_class};

/// The checksum of the bytes between the start character and the `:`.
pub fn checksum(body: &str) -> u8 {
    body.bytes()
        .fold(0u8, |sum, b| sum.wrapping_add(b))
        .wrapping_neg()
}

/// Encodes a command line, terminator included: to axis `axis` of device `device`, to the
/// whole device with `axis = 0`, to every device with `device = 0`. `command` is the command
/// with its arguments (`"move abs 10000"`); an empty command asks for the status.
pub fn encode_command(
    device: u8,
    axis: u8,
    id: Option<u8>,
    command: &str,
    with_checksum: bool,
) -> String {
    let mut body = format!("{device} {axis}");
    if let Some(id) = id {
        body.push_str(&format!(" {id:02}"));
    }
    if !command.is_empty() {
        body.push(' ');
        body.push_str(command);
    }
    if with_checksum {
        format!("/{body}:{:02X}\n", checksum(&body))
    } else {
        format!("/{body}\n")
    }
}

/// A reply line (`@…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The answering device number.
    pub device: u8,
    /// The answering axis (0 for the whole device).
    pub axis: u8,
    /// The echoed message id, if the command had one.
    pub id: Option<u8>,
    /// `OK` (true) or `RJ` (false).
    pub accepted: bool,
    /// `BUSY` (true) or `IDLE` (false).
    pub busy: bool,
    /// The highest-priority warning flag, `--` when clear.
    pub flag: String,
    /// The data field (a position, a rejection reason, `0`).
    pub data: String,
}

impl Reply {
    /// True when the flag is a fault (`F…`, see [`super::flags`]).
    pub fn is_fault(&self) -> bool {
        flag_class(&self.flag) == FlagClass::Fault
    }
}

/// Why a line is not a valid Zaber reply.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// The line does not start with `@`.
    #[error("not a reply line")]
    NotAReply,
    /// Fewer fields than a reply has; the line was cut off.
    #[error("reply has only {0} fields")]
    TooFewFields(usize),
    /// A field holds something the protocol does not allow there.
    #[error("field {field} is invalid: {text:?}")]
    BadField {
        /// Which field.
        field: &'static str,
        /// What was found.
        text: String,
    },
    /// The checksum after `:` does not match the line: bit errors on the cable.
    #[error("checksum mismatch: line says {received:02X}, computed {computed:02X}")]
    ChecksumMismatch {
        /// The checksum in the line.
        received: u8,
        /// The checksum of the line's content.
        computed: u8,
    },
}

impl crate::error::Transient for ParseError {
    /// Always: a line that does not parse (or fails its checksum) was disturbed on the line.
    fn is_transient(&self) -> bool {
        true
    }
}

/// The line after its start character without the `:CC` suffix, which (if present) must match.
fn verified_body(rest: &str) -> Result<&str, ParseError> {
    let Some((body, cc)) = rest.rsplit_once(':') else {
        return Ok(rest);
    };
    let received = u8::from_str_radix(cc, 16)
        .ok()
        .filter(|_| cc.len() == 2)
        .ok_or_else(|| ParseError::BadField {
            field: "checksum",
            text: cc.to_owned(),
        })?;
    let computed = checksum(body);
    if received != computed {
        return Err(ParseError::ChecksumMismatch { received, computed });
    }
    Ok(body)
}

/// Parses a reply line (terminator removed). A checksum, if present, is verified.
pub fn parse_reply(line: &str) -> Result<Reply, ParseError> {
    let line = line.strip_suffix('\r').unwrap_or(line);
    let rest = line.strip_prefix('@').ok_or(ParseError::NotAReply)?;
    let body = verified_body(rest)?;
    let mut fields: Vec<&str> = body.split(' ').collect();
    // The optional message id sits between axis and reply flag.
    let id = match fields.get(2) {
        Some(text) if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) => {
            let id = text.parse::<u8>().map_err(|_| ParseError::BadField {
                field: "id",
                text: (*text).to_owned(),
            })?;
            fields.remove(2);
            Some(id)
        }
        _ => None,
    };
    if fields.len() < 6 {
        return Err(ParseError::TooFewFields(fields.len()));
    }
    let number = |field: &'static str, text: &str| {
        text.parse::<u8>().map_err(|_| ParseError::BadField {
            field,
            text: text.to_owned(),
        })
    };
    let choice = |field: &'static str, text: &str, yes: &str, no: &str| match text {
        t if t == yes => Ok(true),
        t if t == no => Ok(false),
        _ => Err(ParseError::BadField {
            field,
            text: text.to_owned(),
        }),
    };
    if fields[4].len() != 2 || !fields[4].is_ascii() {
        return Err(ParseError::BadField {
            field: "flag",
            text: fields[4].to_owned(),
        });
    }
    Ok(Reply {
        device: number("device", fields[0])?,
        axis: number("axis", fields[1])?,
        id,
        accepted: choice("reply flag", fields[2], "OK", "RJ")?,
        busy: choice("status", fields[3], "BUSY", "IDLE")?,
        flag: fields[4].to_owned(),
        data: fields[5..].join(" "),
    })
}

/// Encodes a reply line, terminator included (for the virtual table).
pub fn encode_reply(reply: &Reply, with_checksum: bool) -> String {
    let id = reply.id.map(|id| format!(" {id:02}")).unwrap_or_default();
    let body = format!(
        "{:02} {}{id} {} {} {} {}",
        reply.device,
        reply.axis,
        if reply.accepted { "OK" } else { "RJ" },
        if reply.busy { "BUSY" } else { "IDLE" },
        reply.flag,
        reply.data
    );
    if with_checksum {
        format!("@{body}:{:02X}\r\n", checksum(&body))
    } else {
        format!("@{body}\r\n")
    }
}

/// A command line as the device sees it (for the virtual table).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Command {
    /// Addressed device (0 = all).
    pub device: u8,
    /// Addressed axis (0 = all axes of the device).
    pub axis: u8,
    /// The message id to echo, if any.
    pub id: Option<u8>,
    /// The command words and arguments, space-separated (empty for a status query).
    pub words: Vec<String>,
}

/// Parses a command line (terminator removed). A checksum, if present, is verified. Device,
/// axis and message id are each optional in that order (`/`, `/get deviceid`, `/1 home`,
/// `/1 2 get pos`, `/1 2 07 get pos`); a missing device or axis is 0 (all).
pub fn parse_command(line: &str) -> Result<Command, ParseError> {
    let line = line.trim_end_matches(['\r', '\n']);
    let rest = line.strip_prefix('/').ok_or(ParseError::NotAReply)?;
    let body = verified_body(rest)?;
    let mut words = body.split_whitespace().peekable();
    let mut number = |field: &'static str| match words.peek() {
        Some(text) if text.bytes().all(|b| b.is_ascii_digit()) => {
            let text = words.next().unwrap_or_default();
            text.parse::<u8>()
                .map(Some)
                .map_err(|_| ParseError::BadField {
                    field,
                    text: text.to_owned(),
                })
        }
        _ => Ok(None),
    };
    let device = number("device")?.unwrap_or(0);
    let axis = number("axis")?.unwrap_or(0);
    let id = number("id")?;
    Ok(Command {
        device,
        axis,
        id,
        words: words.map(str::to_owned).collect(),
    })
}
