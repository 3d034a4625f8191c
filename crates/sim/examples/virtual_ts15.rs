//! A virtual TS15 on a pseudo-terminal, for third-party GeoCOM clients (`bench/geocompy`):
//! prints the terminal's path on the first line of stdout and serves until stdin closes.
//!
//! ```text
//! cargo run -p tscal-sim --example virtual_ts15 -- [--decimals] [--face-two]
//!     [--repeat-rate 0.05] [--errors-arcsec 10]
//! ```
//!
//! The station looks at the prism of the noise-free paper-like bench (`SimplePhysics`).

#[cfg(unix)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    use std::io::{Read, Write};
    use std::sync::{Arc, Mutex};

    use serialport::SerialPort;

    use tscal_drivers::geocom::rpc::Face;
    use tscal_sim::instruments::ts15::{Ts15, Ts15Identity, Ts15Quirks};
    use tscal_sim::instruments::{SharedPhysics, SimplePhysics, VirtualInstrument};

    let mut quirks = Ts15Quirks::default();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = |name: &str| -> Result<f64, String> {
            args.next()
                .and_then(|text| text.parse().ok())
                .ok_or_else(|| format!("{name} needs a number"))
        };
        match arg.as_str() {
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
    let station = Ts15::with_quirks(Ts15Identity::default(), quirks);
    let mut device = VirtualInstrument::spawn("TS15", station, physics)?;
    let mut host_end = device.take_port().ok_or("no host end")?;
    // The client opens the terminal by its path; this end stays open (so the device keeps
    // serving) but must not hold it exclusively.
    host_end.set_exclusive(false)?;
    let path = host_end.name().ok_or("the terminal has no name")?;
    let mut stdout = std::io::stdout();
    writeln!(stdout, "{path}")?;
    stdout.flush()?;
    // Serve until whoever started us closes our stdin.
    let mut sink = Vec::new();
    std::io::stdin().read_to_end(&mut sink)?;
    drop(host_end);
    Ok(())
}

#[cfg(not(unix))]
fn main() {
    eprintln!("the virtual instruments need pseudo-terminals (Unix only)");
}
