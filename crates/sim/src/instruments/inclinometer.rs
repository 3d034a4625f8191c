//! A virtual inclinometer answering Modbus RTU reads through a register map, or the BWSENSING
//! 0x77 read-angles command, with the tilt from the bench physics.

use tscal_drivers::inclinometer::bwsensing::{self, Frame, HEADER, READ_ANGLES, REPLY_BIT};
use tscal_drivers::inclinometer::modbus::{AngleRegister, RegisterMap};
use tscal_drivers::modbus::ReadRequest;

use super::{Faults, Protocol, SharedPhysics, lock};

/// Modbus exception code for a register range the map does not cover.
const ILLEGAL_DATA_ADDRESS: u8 = 0x02;
/// The longest LEN byte of a request this device accepts.
const MAX_REQUEST_LEN: u8 = 16;
/// Status word the virtual device raises when a reading is beyond its range.
pub const OVER_RANGE_STATUS: u16 = 0x0001;

/// Which protocol the virtual inclinometer speaks.
#[derive(Debug, Clone, PartialEq)]
pub enum VirtualInclinometer {
    /// Modbus RTU with this register map.
    Modbus(RegisterMap),
    /// BWSENSING 0x77 at this address, reporting degrees in packed BCD.
    Bwsensing {
        /// The device address.
        address: u16,
    },
}

impl VirtualInclinometer {
    fn modbus_reply(map: &RegisterMap, frame: &[u8], physics: &SharedPhysics) -> Option<Vec<u8>> {
        // A slave ignores frames with a bad CRC and frames for other addresses.
        let request = ReadRequest::parse(frame)
            .ok()
            .filter(|r| r.slave == map.slave)?;
        let Some(expected) = map.request().filter(|e| e.function == request.function) else {
            return Some(request.encode_exception(ILLEGAL_DATA_ADDRESS));
        };
        let end = u32::from(request.start) + u32::from(request.count);
        if request.start < expected.start
            || end > u32::from(expected.start) + u32::from(expected.count)
        {
            return Some(request.encode_exception(ILLEGAL_DATA_ADDRESS));
        }
        let tilt = lock(physics).tilt();
        let mut table = vec![0u16; usize::from(expected.count)];
        let mut place = |address: u16, words: Vec<u16>| {
            let offset = usize::from(address - expected.start);
            table[offset..offset + words.len()].copy_from_slice(&words);
        };
        let raw =
            |reg: &AngleRegister, rad: f64| reg.format.encode(rad.to_degrees() / reg.deg_per_unit);
        place(map.eta.address, raw(&map.eta, tilt.eta));
        place(map.mu.address, raw(&map.mu, tilt.mu));
        if let Some(status) = map.status {
            let over = tilt.eta.abs() > map.range_rad || tilt.mu.abs() > map.range_rad;
            place(status, vec![if over { OVER_RANGE_STATUS } else { 0 }]);
        }
        let offset = usize::from(request.start - expected.start);
        Some(request.encode_reply(&table[offset..offset + usize::from(request.count)]))
    }

    fn bwsensing_reply(address: u16, frame: &[u8], physics: &SharedPhysics) -> Option<Vec<u8>> {
        let request = Frame::parse(frame)
            .ok()
            .filter(|f| f.address == address && f.command == READ_ANGLES)?;
        let tilt = lock(physics).tilt();
        let mut data = Vec::with_capacity(12);
        for deg in [tilt.eta.to_degrees(), tilt.mu.to_degrees(), 0.0] {
            data.extend(bwsensing::encode_bcd_deg(deg)?);
        }
        Some(
            Frame {
                address: request.address,
                command: READ_ANGLES | REPLY_BIT,
                data,
            }
            .encode(),
        )
    }
}

impl Protocol for VirtualInclinometer {
    fn on_bytes(
        &mut self,
        rx: &mut Vec<u8>,
        physics: &SharedPhysics,
        _faults: &Faults,
    ) -> Vec<Vec<u8>> {
        let mut replies = Vec::new();
        match self {
            // Read requests are 8 bytes; anything that does not parse is discarded whole, as a
            // slave does after the inter-frame silence.
            Self::Modbus(map) => {
                while rx.len() >= 8 {
                    let frame: Vec<u8> = rx.drain(..8).collect();
                    match Self::modbus_reply(map, &frame, physics) {
                        Some(reply) => replies.push(reply),
                        None => rx.clear(),
                    }
                }
            }
            Self::Bwsensing { address } => loop {
                let Some(start) = rx.iter().position(|&b| b == HEADER) else {
                    rx.clear();
                    break;
                };
                rx.drain(..start);
                let Some(&len) = rx.get(1) else { break };
                // Requests are short; a length beyond any request is line noise: resync.
                if !(5..=MAX_REQUEST_LEN).contains(&len) {
                    rx.drain(..1);
                    continue;
                }
                let total = usize::from(len) + 1;
                if rx.len() < total {
                    break;
                }
                let frame: Vec<u8> = rx.drain(..total).collect();
                replies.extend(Self::bwsensing_reply(*address, &frame, physics));
            },
        }
        replies
    }
}
