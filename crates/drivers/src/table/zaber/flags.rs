//! The warning flags of a Zaber ASCII reply, as the Zaber ASCII Protocol Manual classes them by
//! their first letter:
//!
//! - **`F…` faults**: the axis has stopped, or will not move, until the condition is dealt
//!   with and the flag cleared (`warnings clear`); the driver refuses to go on.
//! - **`W…` warnings**: something may affect operation; `WR` and `WH` (no reference position,
//!   not homed) mean positions are about an arbitrary zero until the axis is homed, the others
//!   are logged.
//! - **`N…` notices**: information (manual control, an interrupted command, a pending setting);
//!   logged.
//!
//! A reply carries only the highest-priority flag; the `warnings` command lists all of them
//! (`@01 1 OK IDLE WR 02 WR WH`).

/// The class of a warning flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FlagClass {
    /// `--`: nothing to report.
    Clear,
    /// `F…`: a fault; the axis does not move until it is cleared.
    Fault,
    /// `W…`: a warning.
    Warning,
    /// `N…`: a notice.
    Notice,
}

/// "No reference position": the axis has not been homed since power-up.
pub const NO_REFERENCE: &str = "WR";
/// "Device not homed": a position reference exists but the device was not homed, so its
/// calibration is disabled.
pub const NOT_HOMED: &str = "WH";

/// The class of `flag`. A flag with an unknown first letter counts as a fault: the driver
/// cannot tell it harmless.
pub fn flag_class(flag: &str) -> FlagClass {
    match flag.as_bytes().first() {
        _ if flag == "--" => FlagClass::Clear,
        Some(b'W') => FlagClass::Warning,
        Some(b'N') => FlagClass::Notice,
        _ => FlagClass::Fault,
    }
}

/// True for the flags that say the axis needs homing before absolute positions mean anything.
pub fn needs_homing(flag: &str) -> bool {
    flag == NO_REFERENCE || flag == NOT_HOMED
}

/// What `flag` means, after the manual's warning flag table for firmware 6 ("unknown flag"
/// for others, which still class by their first letter).
pub fn flag_meaning(flag: &str) -> &'static str {
    match flag {
        "--" => "no warning",
        "FD" => "driver disabled (overheated)",
        "FQ" => "encoder error: the measured position may be unreliable",
        "FS" => "stalled and stopped",
        "FT" => "excessive twist of a lockstep group",
        "FB" => "stream bounds error",
        "FP" => "interpolated path deviation",
        "FE" => "limit error: the limit sensor cannot be reached or is faulty",
        "WH" => "device not homed: calibration disabled until homed",
        "WL" => "unexpected limit trigger: the axis may have slipped",
        "WP" => "invalid calibration type for this peripheral",
        "WV" => "supply voltage out of range",
        "WT" => "controller temperature high",
        "WM" => "displaced when stationary",
        "WR" => "no reference position: the axis has not been homed",
        "NC" => "manual control (knob) in progress",
        "NI" => "command interrupted by another movement",
        "ND" => "stream discontinuity",
        "NU" => "setting update or reset pending",
        "NJ" => "joystick calibrating",
        _ => "unknown flag",
    }
}

/// The flags listed by a `warnings` reply's data: a two-digit count, then the flags
/// (`02 WR WH`). `None` if the data is not of that form.
pub fn parse_warnings(data: &str) -> Option<Vec<String>> {
    let mut words = data.split_whitespace();
    let count: usize = words.next()?.parse().ok()?;
    let flags: Vec<String> = words.map(str::to_owned).collect();
    (flags.len() == count && flags.iter().all(|f| f.len() == 2)).then_some(flags)
}

/// The data of a `warnings` reply listing `flags` (for the virtual table).
pub fn encode_warnings(flags: &[&str]) -> String {
    let mut data = format!("{:02}", flags.len());
    for flag in flags {
        data.push(' ');
        data.push_str(flag);
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_are_classed_by_their_first_letter() {
        assert_eq!(flag_class("--"), FlagClass::Clear);
        assert_eq!(flag_class("FS"), FlagClass::Fault);
        assert_eq!(flag_class("WR"), FlagClass::Warning);
        assert_eq!(flag_class("NI"), FlagClass::Notice);
        assert_eq!(flag_class("XY"), FlagClass::Fault);
        assert!(needs_homing("WR") && needs_homing("WH") && !needs_homing("WL"));
        assert_eq!(flag_meaning("FS"), "stalled and stopped");
    }

    #[test]
    fn warnings_lists_round_trip() {
        assert_eq!(encode_warnings(&["WR", "WH"]), "02 WR WH");
        assert_eq!(encode_warnings(&[]), "00");
        assert_eq!(
            parse_warnings("02 WR WH"),
            Some(vec!["WR".to_owned(), "WH".to_owned()])
        );
        assert_eq!(parse_warnings("00"), Some(vec![]));
        assert_eq!(parse_warnings("03 WR"), None);
        assert_eq!(parse_warnings("BADCOMMAND"), None);
    }
}
