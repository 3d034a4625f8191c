#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};

#[entry]
fn main() -> ! {
    hprintln!("tscal-firmware: hello");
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
    hprintln!("tscal-firmware: panic: {}", info);
    exit(debug::EXIT_FAILURE)
}
