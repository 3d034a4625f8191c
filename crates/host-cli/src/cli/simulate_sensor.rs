//! `tscal simulate sensor`: writes a simulated rotary-table dataset of the attitude sensor (the
//! bench of \[G\] §4, `tscal-sim`) with its truth and, optionally, rendered spot frames.
//!
//! Every default below is the simulator's own `SimConfig::default()` (the paper's bench at the
//! paper's noise); the help shows each with its unit.

use std::path::PathBuf;

use anyhow::Context;
use tscal_sim::{Grid, ImageFormat, RenderConfig, SimConfig};

/// Options of `tscal simulate sensor`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateSensorArgs {
    /// Random seed: the same seed and options give byte-identical files on any machine.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (created if needed): dataset.json, truth.json, images/.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Do not write truth.json.
    #[arg(long)]
    pub no_truth: bool,
    /// Replace an existing dataset.json, truth.json or images/ in the output directory.
    /// Default: refuse, before anything runs.
    #[arg(long)]
    pub force: bool,
    /// Switch every noise off (table, station, inclinometer, centroid, frame noise).
    #[arg(long)]
    pub noise_free: bool,
    /// Print a JSON summary instead of the human one.
    #[arg(long)]
    pub json: bool,

    /// Station: horizontal distance to the prism at the default pose, m.
    #[arg(long, value_name = "M", default_value_t = defaults().station.distance_m)]
    pub distance_m: f64,
    /// Station: Hz reading at the default pose (sets the station's orientation), degrees.
    #[arg(long, value_name = "DEG", default_value_t = defaults().station.hz_at_default_deg)]
    pub hz_at_default_deg: f64,
    /// Station: Hz and V noise (1 σ), arcsec.
    #[arg(long, value_name = "ARCSEC", default_value_t = defaults().station.angle_sigma_arcsec)]
    pub station_angle_sigma_arcsec: f64,
    /// Station: distance noise, constant part (1 σ), mm.
    #[arg(long, value_name = "MM", default_value_t = defaults().station.distance_sigma_mm)]
    pub station_distance_sigma_mm: f64,
    /// Station: distance noise, proportional part (1 σ), ppm.
    #[arg(long, value_name = "PPM", default_value_t = defaults().station.distance_sigma_ppm)]
    pub station_distance_sigma_ppm: f64,

    /// Table: encoder reading error of each axis (1 σ), arcsec.
    #[arg(long, value_name = "ARCSEC", default_value_t = defaults().table.reading_sigma_arcsec)]
    pub table_sigma_arcsec: f64,
    /// Table: positioning error of each axis (1 σ), arcsec (moves the true pose, not the reading).
    #[arg(long, value_name = "ARCSEC", default_value_t = defaults().table.positioning_sigma_arcsec)]
    pub table_positioning_sigma_arcsec: f64,

    /// Sensor: prism reflection centre from the table's rotation centre, in the table's
    /// internal frame (x roll axis, y pitch axis, z up), m.
    #[arg(long, value_name = "X,Y,Z", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = defaults().sensor.lever_arm_in_r_m)]
    pub lever_arm_m: Vec<f64>,
    /// Sensor: the beam's yaw φ in the table's base at the default pose, degrees.
    #[arg(long, value_name = "DEG", default_value_t = defaults().sensor.beam_yaw_deg)]
    pub beam_yaw_deg: f64,
    /// Sensor: mirror the camera's readout left–right (the calibration must detect it).
    #[arg(long)]
    pub mirrored_readout: bool,
    /// Sensor: largest mounting misalignment about the optical axis, degrees.
    #[arg(long, value_name = "DEG", default_value_t = defaults().sensor.mount_roll_max_deg)]
    pub mount_roll_max_deg: f64,

    /// Inclinometer: reading noise of each axis (1 σ), degrees.
    #[arg(long, value_name = "DEG", default_value_t = defaults().inclinometer.sigma_deg)]
    pub inclinometer_sigma_deg: f64,
    /// Inclinometer: range ±, degrees; beyond it a reading saturates and is flagged.
    #[arg(long, value_name = "DEG", default_value_t = defaults().inclinometer.range_deg)]
    pub inclinometer_range_deg: f64,

    /// Spot: centroid noise of each axis (1 σ), px (when no frames are rendered).
    #[arg(long, value_name = "PX", default_value_t = defaults().spot.centroid_sigma_px)]
    pub spot_sigma_px: f64,
    /// Render spot frames (referenced from the dataset) instead of writing centroids.
    #[arg(long)]
    pub images: bool,
    /// Frames: file format.
    #[arg(long, value_enum, default_value_t = ImageFormatArg::Png)]
    pub image_format: ImageFormatArg,
    /// Frames: bits per pixel, 8 or 12.
    #[arg(long, value_name = "BITS", default_value_t = render_defaults().bit_depth,
          value_parser = bit_depth)]
    pub bit_depth: u8,
    /// Frames: side of the square window read out around the spot, px (0 = the full frame).
    #[arg(long, value_name = "PX", default_value_t = render_defaults().window_px.unwrap_or(0))]
    pub window_px: u32,
    /// Frames: the spot's Gaussian width (1 σ), px.
    #[arg(long, value_name = "PX", default_value_t = render_defaults().spot_sigma_px)]
    pub spot_width_px: f64,
    /// Frames: the spot's peak above the background, DN.
    #[arg(long, value_name = "DN", default_value_t = render_defaults().peak_dn)]
    pub spot_peak_dn: f64,
    /// Frames: background level, DN.
    #[arg(long, value_name = "DN", default_value_t = render_defaults().background_dn)]
    pub background_dn: f64,
    /// Frames: electrons per DN for the shot noise (0 = no shot noise).
    #[arg(long, value_name = "E_PER_DN", default_value_t = render_defaults().gain_e_per_dn)]
    pub gain_e_per_dn: f64,
    /// Frames: read noise (1 σ), DN.
    #[arg(long, value_name = "DN", default_value_t = render_defaults().read_noise_dn)]
    pub read_noise_dn: f64,

    /// Imaging sweep α (γ = 0): first, last, step, degrees.
    #[arg(long, value_name = "FROM,TO,STEP", allow_hyphen_values = true,
          default_value_t = GridArg(defaults().runs.imaging_alpha))]
    pub imaging_alpha_deg: GridArg,
    /// Imaging sweep β: first, last, step, degrees.
    #[arg(long, value_name = "FROM,TO,STEP", allow_hyphen_values = true,
          default_value_t = GridArg(defaults().runs.imaging_beta))]
    pub imaging_beta_deg: GridArg,
    /// Inclinometer sweep β (α = 0): first, last, step, degrees.
    #[arg(long, value_name = "FROM,TO,STEP", allow_hyphen_values = true,
          default_value_t = GridArg(defaults().runs.inclinometer_beta))]
    pub inclinometer_beta_deg: GridArg,
    /// Inclinometer sweep γ: first, last, step, degrees.
    #[arg(long, value_name = "FROM,TO,STEP", allow_hyphen_values = true,
          default_value_t = GridArg(defaults().runs.inclinometer_gamma))]
    pub inclinometer_gamma_deg: GridArg,
    /// Number of random verification positions (α, β, γ uniform in ±13°, ±10°, ±10°).
    #[arg(long, value_name = "N", default_value_t = defaults().runs.verification_count)]
    pub verification_count: u32,
}

/// Frame file formats on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImageFormatArg {
    /// PNG (8-bit, or 16-bit holding 12-bit values).
    Png,
    /// Binary PGM (maxval 255 or 4095).
    Pgm,
}

fn bit_depth(text: &str) -> Result<u8, String> {
    match text {
        "8" => Ok(8),
        "12" => Ok(12),
        _ => Err("the bit depth is 8 or 12".to_owned()),
    }
}

fn defaults() -> SimConfig {
    SimConfig::default()
}

fn render_defaults() -> RenderConfig {
    RenderConfig::default()
}

/// An angle grid on the command line: `FROM,TO,STEP` in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridArg(pub Grid);

impl std::str::FromStr for GridArg {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let values: Vec<f64> = text
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("a grid is FROM,TO,STEP in degrees: {e}"))?;
        match values.as_slice() {
            [from, to, step] => Ok(Self(Grid::new(*from, *to, *step))),
            _ => Err(format!(
                "a grid is FROM,TO,STEP in degrees, got {} value(s)",
                values.len()
            )),
        }
    }
}

impl std::fmt::Display for GridArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{},{},{}",
            self.0.from_deg, self.0.to_deg, self.0.step_deg
        )
    }
}

impl SimulateSensorArgs {
    /// The simulator configuration these options describe.
    pub fn config(&self) -> anyhow::Result<SimConfig> {
        let mut c = SimConfig::default();
        c.station.distance_m = self.distance_m;
        c.station.hz_at_default_deg = self.hz_at_default_deg;
        c.station.angle_sigma_arcsec = self.station_angle_sigma_arcsec;
        c.station.distance_sigma_mm = self.station_distance_sigma_mm;
        c.station.distance_sigma_ppm = self.station_distance_sigma_ppm;
        c.table.reading_sigma_arcsec = self.table_sigma_arcsec;
        c.table.positioning_sigma_arcsec = self.table_positioning_sigma_arcsec;
        c.sensor.lever_arm_in_r_m = match self.lever_arm_m.as_slice() {
            [x, y, z] => [*x, *y, *z],
            _ => anyhow::bail!("--lever-arm-m takes X,Y,Z"),
        };
        c.sensor.beam_yaw_deg = self.beam_yaw_deg;
        c.sensor.mount_roll_max_deg = self.mount_roll_max_deg;
        c.sensor.mirrored_readout = self.mirrored_readout;
        c.inclinometer.sigma_deg = self.inclinometer_sigma_deg;
        c.inclinometer.range_deg = self.inclinometer_range_deg;
        c.spot.centroid_sigma_px = self.spot_sigma_px;
        c.spot.render = self.images.then(|| RenderConfig {
            bit_depth: self.bit_depth,
            file_format: match self.image_format {
                ImageFormatArg::Png => ImageFormat::Png,
                ImageFormatArg::Pgm => ImageFormat::Pgm,
            },
            window_px: (self.window_px > 0).then_some(self.window_px),
            spot_sigma_px: self.spot_width_px,
            peak_dn: self.spot_peak_dn,
            background_dn: self.background_dn,
            gain_e_per_dn: self.gain_e_per_dn,
            read_noise_dn: self.read_noise_dn,
        });
        c.runs.imaging_alpha = self.imaging_alpha_deg.0;
        c.runs.imaging_beta = self.imaging_beta_deg.0;
        c.runs.inclinometer_beta = self.inclinometer_beta_deg.0;
        c.runs.inclinometer_gamma = self.inclinometer_gamma_deg.0;
        c.runs.verification_count = self.verification_count;
        Ok(if self.noise_free { c.noise_free() } else { c })
    }
}

/// Runs `tscal simulate sensor`.
pub fn run(args: &SimulateSensorArgs) -> anyhow::Result<()> {
    let config = args.config()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let files: Vec<PathBuf> = [
        Some(tscal_sim::simulate::DATASET_FILE),
        (!args.no_truth).then_some(tscal_sim::simulate::TRUTH_FILE),
        args.images.then_some("images"),
    ]
    .into_iter()
    .flatten()
    .map(|file| args.out.join(file))
    .collect();
    let outputs: Vec<&std::path::Path> = files.iter().map(PathBuf::as_path).collect();
    let _outputs = crate::output::Outputs::claim(&outputs, &[], args.force)?;
    let simulation = tscal_sim::simulate(&config, args.seed).context("simulating the bench")?;
    let written = simulation
        .write(&args.out, !args.no_truth)
        .context("writing the dataset")?;
    let runs = &simulation.dataset.runs;
    if args.json {
        let summary = serde_json::json!({
            "dataset": written.dataset,
            "truth": written.truth,
            "images": written.image_count,
            "seed": args.seed,
            "positions": {
                "imaging": runs.imaging.len(),
                "inclinometer": runs.inclinometer.len(),
                "verification": runs.verification.len(),
            },
        });
        println!("{summary}");
    } else {
        println!(
            "wrote {} (seed {}): {} imaging, {} inclinometer, {} verification positions{}",
            written.dataset.display(),
            args.seed,
            runs.imaging.len(),
            runs.inclinometer.len(),
            runs.verification.len(),
            if written.image_count > 0 {
                format!(", {} frames", written.image_count)
            } else {
                String::new()
            }
        );
        if let Some(truth) = &written.truth {
            println!("truth: {}", truth.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: SimulateSensorArgs,
    }

    fn parse(extra: &[&str]) -> SimulateSensorArgs {
        let argv = ["tscal", "--out", "out"].iter().chain(extra);
        Cli::try_parse_from(argv).expect("parses").args
    }

    #[test]
    fn the_defaults_are_the_simulators() {
        assert_eq!(parse(&[]).config().expect("valid"), SimConfig::default());
    }

    #[test]
    fn options_reach_the_configuration() {
        let args = parse(&[
            "--noise-free",
            "--lever-arm-m",
            "0,0,0.1",
            "--imaging-alpha-deg",
            "-10,10,5",
            "--images",
            "--bit-depth",
            "8",
            "--window-px",
            "0",
        ]);
        let config = args.config().expect("valid");
        assert_eq!(
            config.sensor.lever_arm_in_r_m.map(f64::to_bits),
            [0.0, 0.0, 0.1].map(f64::to_bits)
        );
        assert_eq!(config.runs.imaging_alpha, Grid::new(-10.0, 10.0, 5.0));
        let render = config.spot.render.clone().expect("rendering");
        assert_eq!((render.bit_depth, render.window_px), (8, None));
        assert_eq!(
            config,
            SimConfig {
                ..config.clone().noise_free()
            }
        );
        assert_eq!(config.spot.centroid_sigma_px.to_bits(), 0.0_f64.to_bits());
    }

    #[test]
    fn run_writes_a_dataset_that_loads() {
        let dir =
            std::env::temp_dir().join(format!("tscal-simulate-sensor-{}", std::process::id()));
        let out = dir.to_str().expect("a UTF-8 temp path");
        let argv = [
            "tscal",
            "--out",
            out,
            "--images",
            "--imaging-alpha-deg",
            "-10,10,10",
            "--imaging-beta-deg",
            "0,0,1",
            "--verification-count",
            "2",
            "--json",
        ];
        let args = Cli::try_parse_from(argv).expect("parses").args;
        run(&args).expect("runs");
        let dataset = tscal_dataset::load_sensor_dataset(&dir.join("dataset.json")).expect("loads");
        assert_eq!(dataset.runs.imaging.len(), 3);
        assert!(dir.join("truth.json").is_file());
        assert!(dir.join("images/imaging-0000.png").is_file());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn a_bad_bit_depth_is_refused() {
        let argv = ["tscal", "--out", "o", "--bit-depth", "10"];
        assert!(Cli::try_parse_from(argv).is_err());
    }
}
