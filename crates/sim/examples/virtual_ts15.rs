//! A virtual TS15 on a pseudo-terminal, for third-party GeoCOM clients (`bench/geocompy`):
//! prints the terminal's path on the first line of stdout and serves until stdin closes.
//! With `--inclinometer` or `--table` it serves the rig's other instrument instead, for
//! third-party Modbus and Zaber clients (`bench/instruments`).
//!
//! ```text
//! cargo run -p tscal-sim --example virtual_ts15 -- [--decimals] [--face-two]
//!     [--repeat-rate 0.05] [--errors-arcsec 10]
//! cargo run -p tscal-sim --example virtual_ts15 -- --inclinometer | --table
//! ```
//!
//! The station looks at the prism of the noise-free paper-like bench (`SimplePhysics`). The
//! inclinometer is the rig's (`RigConfig`): Modbus RTU, slave 1, η and μ as int32 µdeg (high
//! word first) in holding registers 0–3, status in 4. The table is the rig's with every quirk:
//! Zaber ASCII, α on device 1 axis 1, β on 1/2, γ on 2/1, powering up unreferenced at 128
//! microsteps a step.

#[cfg(unix)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    use std::io::{Read, Write};
    use std::sync::{Arc, Mutex};

    use serialport::SerialPort;

    use tscal_drivers::geocom::rpc::Face;
    use tscal_sim::instruments::inclinometer::VirtualInclinometer;
    use tscal_sim::instruments::rig::RigConfig;
    use tscal_sim::instruments::table::VirtualTable;
    use tscal_sim::instruments::ts15::{Ts15, Ts15Identity, Ts15Quirks};
    use tscal_sim::instruments::{SharedPhysics, SimplePhysics, VirtualInstrument};

    let mut quirks = Ts15Quirks::default();
    let mut instrument = "station";
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = |name: &str| -> Result<f64, String> {
            args.next()
                .and_then(|text| text.parse().ok())
                .ok_or_else(|| format!("{name} needs a number"))
        };
        match arg.as_str() {
            "--inclinometer" => instrument = "inclinometer",
            "--table" => instrument = "table",
            "--decimals" => quirks.decimals = true,
            "--face-two" => quirks.start_face = Face::Two,
            "--repeat-rate" => quirks.repeat_rate = number("--repeat-rate")?,
            "--errors-arcsec" => {
                let rad = (number("--errors-arcsec")? / 3600.0).to_radians();
                quirks.collimation_rad = rad;
                quirks.index_rad = rad;
            }
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let physics: SharedPhysics = Arc::new(Mutex::new(SimplePhysics::paper_like()));
    let rig = RigConfig::with_every_quirk(0);
    let mut device = match instrument {
        "inclinometer" => VirtualInstrument::spawn(
            "inclinometer",
            VirtualInclinometer::Modbus(rig.inclinometer_map.clone()),
            physics,
        )?,
        "table" => VirtualInstrument::spawn(
            "rotary table",
            VirtualTable::with_stage(rig.table.clone(), rig.stage.clone()),
            physics,
        )?,
        _ => VirtualInstrument::spawn(
            "TS15",
            Ts15::with_quirks(Ts15Identity::default(), quirks),
            physics,
        )?,
    };
    let host_end = device.take_port().ok_or("no host end")?;
    let path = host_end.name().ok_or("the terminal has no name")?;
    // The client opens the terminal by its path, possibly with an exclusive lock (pymodbus
    // does): the terminal stays open through a plain handle that holds no lock (so the device
    // keeps serving), and the port's own handle, which holds one, is closed.
    let holder = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)?;
    drop(host_end);
    let mut stdout = std::io::stdout();
    writeln!(stdout, "{path}")?;
    stdout.flush()?;
    // Serve until whoever started us closes our stdin.
    let mut sink = Vec::new();
    std::io::stdin().read_to_end(&mut sink)?;
    drop(holder);
    Ok(())
}

#[cfg(not(unix))]
fn main() {
    eprintln!("the virtual instruments need pseudo-terminals (Unix only)");
}
