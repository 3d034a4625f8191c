//! Serial line settings — baud rate, data bits, parity, stop bits, flow control — as a
//! configuration value with each protocol's documented default, and the one place a port is
//! opened with them.
//!
//! | protocol | default | source |
//! |---|---|---|
//! | Leica GeoCOM | 19200 8N1 | GeoCOM manual (8N1); DMPACK's `COM_BAUD_RATE` marks 19200 as the default |
//! | Zaber ASCII | 115200 8N1 | Zaber ASCII protocol manual; zproto's ASCII default |
//! | Modbus RTU | 19200 8E1 | Modbus over Serial Line v1.02 §2.5.1: even parity is the default, 19200 baud the required default rate; without parity two stop bits keep the 11-bit character |
//! | BWSENSING 0x77 | 9600 8N1 | BWM826 manual (9600 is its factory rate) |
//! | sensor link | 115200 8N1 | this project's firmware |
//!
//! A pseudo-terminal (the virtual instruments) accepts these settings but cannot enforce them:
//! Linux keeps its baud rate and data bits and drops the parity, and bytes pass unchecked. The
//! settings are passed through all the same ([`SerialSettings::apply`]), so the host side of a
//! simulated bench is configured exactly as against hardware.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Data bits per character.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum DataBits {
    /// 5 bits.
    Five,
    /// 6 bits.
    Six,
    /// 7 bits.
    Seven,
    /// 8 bits.
    Eight,
}

impl TryFrom<u8> for DataBits {
    type Error = String;
    fn try_from(bits: u8) -> Result<Self, String> {
        match bits {
            5 => Ok(Self::Five),
            6 => Ok(Self::Six),
            7 => Ok(Self::Seven),
            8 => Ok(Self::Eight),
            other => Err(format!("{other} data bits: a serial line has 5, 6, 7 or 8")),
        }
    }
}

impl From<DataBits> for u8 {
    fn from(bits: DataBits) -> u8 {
        match bits {
            DataBits::Five => 5,
            DataBits::Six => 6,
            DataBits::Seven => 7,
            DataBits::Eight => 8,
        }
    }
}

/// Parity bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parity {
    /// No parity bit.
    None,
    /// Odd parity.
    Odd,
    /// Even parity.
    Even,
}

/// Stop bits per character.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum StopBits {
    /// One stop bit.
    One,
    /// Two stop bits.
    Two,
}

impl TryFrom<u8> for StopBits {
    type Error = String;
    fn try_from(bits: u8) -> Result<Self, String> {
        match bits {
            1 => Ok(Self::One),
            2 => Ok(Self::Two),
            other => Err(format!("{other} stop bits: a serial line has 1 or 2")),
        }
    }
}

impl From<StopBits> for u8 {
    fn from(bits: StopBits) -> u8 {
        match bits {
            StopBits::One => 1,
            StopBits::Two => 2,
        }
    }
}

/// Flow control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowControl {
    /// None (every instrument here).
    None,
    /// XON/XOFF.
    Software,
    /// RTS/CTS.
    Hardware,
}

/// How a serial port is set up. Written in configuration files as
/// `{"baud": 19200, "data_bits": 8, "parity": "even", "stop_bits": 1, "flow_control": "none"}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSettings {
    /// Bits per second; must match the instrument's interface setting.
    pub baud: u32,
    /// Data bits per character.
    pub data_bits: DataBits,
    /// Parity.
    pub parity: Parity,
    /// Stop bits.
    pub stop_bits: StopBits,
    /// Flow control.
    pub flow_control: FlowControl,
}

impl SerialSettings {
    /// 8N1, no flow control, at `baud`.
    pub const fn eight_n_one(baud: u32) -> Self {
        Self {
            baud,
            data_bits: DataBits::Eight,
            parity: Parity::None,
            stop_bits: StopBits::One,
            flow_control: FlowControl::None,
        }
    }

    /// Leica GeoCOM: 19200 8N1.
    pub const fn geocom() -> Self {
        Self::eight_n_one(19_200)
    }

    /// Zaber ASCII: 115200 8N1.
    pub const fn zaber_ascii() -> Self {
        Self::eight_n_one(115_200)
    }

    /// Modbus RTU: 19200 8E1.
    pub const fn modbus_rtu() -> Self {
        Self {
            parity: Parity::Even,
            ..Self::eight_n_one(19_200)
        }
    }

    /// BWSENSING 0x77: 9600 8N1.
    pub const fn bwsensing() -> Self {
        Self::eight_n_one(9_600)
    }

    /// The sensor's link: 115200 8N1.
    pub const fn sensor_link() -> Self {
        Self::eight_n_one(115_200)
    }

    /// A `serialport` builder for `path` with these settings and `timeout` per read.
    pub fn builder(&self, path: &str, timeout: Duration) -> serialport::SerialPortBuilder {
        serialport::new(path, self.baud)
            .data_bits(self.data_bits.into())
            .parity(self.parity.into())
            .stop_bits(self.stop_bits.into())
            .flow_control(self.flow_control.into())
            .timeout(timeout)
    }

    /// Opens `path` with these settings.
    pub fn open(
        &self,
        path: &str,
        timeout: Duration,
    ) -> serialport::Result<Box<dyn serialport::SerialPort>> {
        tracing::debug!(path, settings = ?self, "opening serial port");
        self.builder(path, timeout).open()
    }

    /// Sets these settings on a port that is already open (the host end of a virtual
    /// instrument's pseudo-terminal).
    pub fn apply(&self, port: &mut dyn serialport::SerialPort) -> serialport::Result<()> {
        port.set_baud_rate(self.baud)?;
        port.set_data_bits(self.data_bits.into())?;
        port.set_parity(self.parity.into())?;
        port.set_stop_bits(self.stop_bits.into())?;
        port.set_flow_control(self.flow_control.into())
    }
}

impl From<DataBits> for serialport::DataBits {
    fn from(bits: DataBits) -> Self {
        match bits {
            DataBits::Five => Self::Five,
            DataBits::Six => Self::Six,
            DataBits::Seven => Self::Seven,
            DataBits::Eight => Self::Eight,
        }
    }
}

impl From<Parity> for serialport::Parity {
    fn from(parity: Parity) -> Self {
        match parity {
            Parity::None => Self::None,
            Parity::Odd => Self::Odd,
            Parity::Even => Self::Even,
        }
    }
}

impl From<StopBits> for serialport::StopBits {
    fn from(bits: StopBits) -> Self {
        match bits {
            StopBits::One => Self::One,
            StopBits::Two => Self::Two,
        }
    }
}

impl From<FlowControl> for serialport::FlowControl {
    fn from(flow: FlowControl) -> Self {
        match flow {
            FlowControl::None => Self::None,
            FlowControl::Software => Self::Software,
            FlowControl::Hardware => Self::Hardware,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_protocol_has_its_documented_default() {
        let modbus = SerialSettings::modbus_rtu();
        assert_eq!(
            (
                modbus.baud,
                u8::from(modbus.data_bits),
                modbus.parity,
                u8::from(modbus.stop_bits)
            ),
            (19_200, 8, Parity::Even, 1)
        );
        assert_eq!(
            SerialSettings::geocom(),
            SerialSettings::eight_n_one(19_200)
        );
        assert_eq!(SerialSettings::zaber_ascii().baud, 115_200);
        assert_eq!(SerialSettings::bwsensing().baud, 9_600);
        assert_eq!(SerialSettings::sensor_link().parity, Parity::None);
    }

    #[test]
    fn settings_map_onto_serialport_s_types() {
        use serialport as sp;
        for (ours, theirs) in [
            (DataBits::Five, sp::DataBits::Five),
            (DataBits::Six, sp::DataBits::Six),
            (DataBits::Seven, sp::DataBits::Seven),
            (DataBits::Eight, sp::DataBits::Eight),
        ] {
            assert_eq!(sp::DataBits::from(ours), theirs);
            assert_eq!(u8::from(theirs), u8::from(ours));
        }
        for (ours, theirs) in [
            (Parity::None, sp::Parity::None),
            (Parity::Odd, sp::Parity::Odd),
            (Parity::Even, sp::Parity::Even),
        ] {
            assert_eq!(sp::Parity::from(ours), theirs);
        }
        for (ours, theirs) in [
            (StopBits::One, sp::StopBits::One),
            (StopBits::Two, sp::StopBits::Two),
        ] {
            assert_eq!(sp::StopBits::from(ours), theirs);
            assert_eq!(u8::from(theirs), u8::from(ours));
        }
        for (ours, theirs) in [
            (FlowControl::None, sp::FlowControl::None),
            (FlowControl::Software, sp::FlowControl::Software),
            (FlowControl::Hardware, sp::FlowControl::Hardware),
        ] {
            assert_eq!(sp::FlowControl::from(ours), theirs);
        }
        let builder = SerialSettings::modbus_rtu().builder("/dev/ttyUSB0", Duration::from_secs(1));
        let shown = format!("{builder:?}");
        assert!(shown.contains("Even") && shown.contains("19200"), "{shown}");
    }

    #[test]
    fn settings_are_configured_by_name_and_number() {
        let json = serde_json::to_string(&SerialSettings::modbus_rtu()).unwrap();
        assert_eq!(
            json,
            r#"{"baud":19200,"data_bits":8,"parity":"even","stop_bits":1,"flow_control":"none"}"#
        );
        assert_eq!(
            serde_json::from_str::<SerialSettings>(&json).unwrap(),
            SerialSettings::modbus_rtu()
        );
        let bad = json.replace(r#""data_bits":8"#, r#""data_bits":9"#);
        let e = serde_json::from_str::<SerialSettings>(&bad).unwrap_err();
        assert!(e.to_string().contains("9 data bits"), "{e}");
        let bad = json.replace(r#""parity":"even""#, r#""parity":"mark""#);
        assert!(serde_json::from_str::<SerialSettings>(&bad).is_err());
    }

    /// A pty accepts every setting (the calls succeed, so a simulated bench is set up exactly
    /// as a real one) and keeps the baud rate and data bits, but not the parity: Linux's pty
    /// driver drops PARENB, and bytes pass unchecked whatever was asked.
    #[cfg(unix)]
    #[test]
    fn settings_pass_through_a_pseudo_terminal() {
        use serialport::SerialPort;
        let (_device, mut host) = serialport::TTYPort::pair().unwrap();
        SerialSettings::modbus_rtu().apply(&mut host).unwrap();
        assert_eq!(host.baud_rate().unwrap(), 19_200);
        assert_eq!(host.data_bits().unwrap(), serialport::DataBits::Eight);
        SerialSettings {
            stop_bits: StopBits::Two,
            parity: Parity::Odd,
            ..SerialSettings::bwsensing()
        }
        .apply(&mut host)
        .unwrap();
        assert_eq!(host.baud_rate().unwrap(), 9_600);
    }
}
