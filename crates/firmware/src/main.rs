//! The attitude sensor's firmware image (see README.md): replays the session compiled in from
//! `inputs/session.bin` through [`sensor::Sensor`] and reports on the semihosting console.

#![no_std]
#![no_main]

mod inputs;
mod report;
mod sensor;
mod stack;

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;

use inputs::{Record, Records};
use report::Console;
use sensor::Sensor;

/// The session: flash contents, host link bytes and exposures, written by the host generator.
static SESSION: &[u8] = include_bytes!("../inputs/session.bin");

#[entry]
fn main() -> ! {
    stack::paint();
    let mut console = Console::open();
    let records = match Records::parse(SESSION) {
        Ok(records) => records,
        Err(error) => {
            console.line("input-error", format_args!("{error:?}"));
            exit(debug::EXIT_FAILURE)
        }
    };
    let mut sensor = Sensor::new();
    let mut started = false;
    let mut processed = 0usize;
    for (index, record) in records.enumerate() {
        let record = match record {
            Ok(record) => record,
            Err(error) => {
                console.line("input-error", format_args!("{error:?}"));
                exit(debug::EXIT_FAILURE)
            }
        };
        console.line("record", index);
        match record {
            Record::FlashCalibration(flash) => {
                sensor.start(flash, &mut console);
                started = true;
            }
            Record::HostBytes(bytes) if started => sensor.receive(bytes, &mut console),
            Record::Exposure(exposure) if started => sensor.expose(&exposure, &mut console),
            Record::HostBytes(_) | Record::Exposure(_) => {
                console.line("input-error", "the session must start with a flash record");
                exit(debug::EXIT_FAILURE)
            }
        }
        processed += 1;
    }
    console.line("stack-high-water-bytes", stack::high_water_bytes());
    console.line("stack-region-bytes", stack::capacity_bytes());
    console.line("end", processed);
    exit(debug::EXIT_SUCCESS)
}

/// Ends the run with `status` through semihosting (qemu exits with it).
fn exit(status: debug::ExitStatus) -> ! {
    debug::exit(status);
    // Only reached without a debugger or emulator to take the exit call: sleep for good.
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    Console::open().line("panic", info);
    exit(debug::EXIT_FAILURE)
}
