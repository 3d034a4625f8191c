//! What the simulated bench looks like: every parameter with its unit in its name, and
//! `Default` = the bench of \[G\] §4.

use serde::{Deserialize, Serialize};
use tscal_dataset::{IntrinsicsTruth, RotationRows};

/// The whole simulated bench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// The three-axis rotary table.
    pub table: TableConfig,
    /// The total station.
    pub station: StationConfig,
    /// The sensor's design and true parameters.
    pub sensor: SensorConfig,
    /// The inclinometer.
    pub inclinometer: InclinometerConfig,
    /// The spot: a noisy centroid, or a rendered frame.
    pub spot: SpotConfig,
    /// The positions of the three runs.
    pub runs: RunsConfig,
}

impl Default for SimConfig {
    /// The bench of \[G\] §4 at the paper's noise.
    fn default() -> Self {
        Self {
            table: TableConfig::default(),
            station: StationConfig::default(),
            sensor: SensorConfig::default(),
            inclinometer: InclinometerConfig::default(),
            spot: SpotConfig::default(),
            runs: RunsConfig::default(),
        }
    }
}

impl SimConfig {
    /// The same bench with every noise switched off (table, station, inclinometer, centroid;
    /// a rendered frame keeps its spot but loses its shot and read noise).
    pub fn noise_free(mut self) -> Self {
        self.table.positioning_sigma_arcsec = 0.0;
        self.table.reading_sigma_arcsec = 0.0;
        self.station.angle_sigma_arcsec = 0.0;
        self.station.distance_sigma_mm = 0.0;
        self.station.distance_sigma_ppm = 0.0;
        self.inclinometer.sigma_deg = 0.0;
        self.spot.centroid_sigma_px = 0.0;
        if let Some(render) = &mut self.spot.render {
            render.gain_e_per_dn = 0.0;
            render.read_noise_dn = 0.0;
        }
        self
    }
}

/// The levelled three-axis rotary table (\[G\] §3.1, Eq. 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct TableConfig {
    /// How far each axis settles from its commanded angle (1 σ), arcsec.
    pub positioning_sigma_arcsec: f64,
    /// How far each encoder's reading is from the true angle (1 σ), arcsec: the table's
    /// accuracy as an angle standard (\[G\] §4: 1″).
    pub reading_sigma_arcsec: f64,
}

impl Default for TableConfig {
    fn default() -> Self {
        Self {
            positioning_sigma_arcsec: 1.0,
            reading_sigma_arcsec: 1.0,
        }
    }
}

/// The levelled total station locked on the prism (a Leica TS15 in \[G\] §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct StationConfig {
    /// Horizontal distance from the station to the prism at the default pose, m.
    pub distance_m: f64,
    /// The station's Hz reading at the default pose (sets its orientation θ₀ = φ − Hz₀),
    /// degrees.
    pub hz_at_default_deg: f64,
    /// Hz and V noise (1 σ), arcsec.
    pub angle_sigma_arcsec: f64,
    /// Distance noise, constant part (1 σ), mm.
    pub distance_sigma_mm: f64,
    /// Distance noise, proportional part (1 σ), ppm of the distance.
    pub distance_sigma_ppm: f64,
}

impl Default for StationConfig {
    fn default() -> Self {
        Self {
            distance_m: 5.0,
            hz_at_default_deg: 45.0,
            angle_sigma_arcsec: 1.0,
            distance_sigma_mm: 1.0,
            distance_sigma_ppm: 1.5,
        }
    }
}

/// The sensor: its nominal design and its true parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct SensorConfig {
    /// Image width, px.
    pub image_width_px: u32,
    /// Image height, px.
    pub image_height_px: u32,
    /// Pixel pitch, µm.
    pub pixel_pitch_um: f64,
    /// Design focal length, mm.
    pub focal_length_mm: f64,
    /// The true intrinsics (default: \[G\] Table 1, calibrated result).
    pub intrinsics: IntrinsicsTruth,
    /// The true camera-from-inclinometer rotation before projection onto SO(3) (default: the
    /// printed matrix of \[G\] Table 1, whose determinant is 0.99992).
    pub c_from_i_unprojected: RotationRows,
    /// The nominal camera mounting `c_from_r` (DESIGN §2).
    pub c_from_r_nominal: RotationRows,
    /// Largest misalignment about the camera's optical axis, drawn uniformly, degrees. The
    /// rest of the true `c_from_r` is the tilt that puts the default pose's spot near the
    /// image centre.
    pub mount_roll_max_deg: f64,
    /// Largest distance of the default pose's spot from the image centre on each axis,
    /// drawn uniformly, px.
    pub default_spot_offset_max_px: f64,
    /// The beam's yaw φ in the table's base at the default pose, degrees (\[G\] Eq. 11).
    pub beam_yaw_deg: f64,
    /// The prism's reflection centre relative to the table's rotation centre, in the table's
    /// internal frame `r` (x roll axis, y pitch axis, z up at the default pose), m.
    pub lever_arm_in_r_m: [f64; 3],
    /// The camera's readout is mirrored left–right (a wrongly wired or configured sensor):
    /// the calibration must detect it. Default false.
    #[serde(default)]
    pub mirrored_readout: bool,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            image_width_px: 1280,
            image_height_px: 1024,
            pixel_pitch_um: 5.3,
            focal_length_mm: 12.0,
            intrinsics: IntrinsicsTruth {
                ax_px: 2269.28,
                ay_px: 2269.53,
                u0_px: 628.28,
                v0_px: 509.80,
                k1: 0.045,
                k2: -0.007,
            },
            c_from_i_unprojected: RotationRows([
                [-0.0135, 0.9999, 0.0053],
                [0.0036, -0.0052, 0.9999],
                [0.9999, 0.0135, -0.0035],
            ]),
            c_from_r_nominal: RotationRows([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
            mount_roll_max_deg: 0.7,
            default_spot_offset_max_px: 8.0,
            beam_yaw_deg: 1.0,
            lever_arm_in_r_m: [0.02, 0.03, 0.05],
            mirrored_readout: false,
        }
    }
}

/// The biaxial inclinometer (\[G\] Eq. 4, §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct InclinometerConfig {
    /// Reading noise on each axis (1 σ), degrees.
    pub sigma_deg: f64,
    /// Measurement range ±, degrees.
    pub range_deg: f64,
}

impl Default for InclinometerConfig {
    fn default() -> Self {
        Self {
            sigma_deg: 0.0025,
            range_deg: 15.0,
        }
    }
}

/// How the spot is reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct SpotConfig {
    /// Centroid noise on each axis (1 σ), px, when no frame is rendered. 0.164 px per axis
    /// gives the paper's 0.23 px residual RMS after the fit.
    pub centroid_sigma_px: f64,
    /// Render a frame instead of reporting a centroid.
    pub render: Option<RenderConfig>,
}

impl Default for SpotConfig {
    fn default() -> Self {
        Self {
            centroid_sigma_px: 0.164,
            render: None,
        }
    }
}

/// A rendered spot frame: a Gaussian spot on a flat background with shot and read noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Bits per pixel: 8 or 12.
    pub bit_depth: u8,
    /// File format.
    pub file_format: ImageFormat,
    /// Side of the square window read out around the spot, px; `None` for the full frame.
    pub window_px: Option<u32>,
    /// The spot's Gaussian standard deviation, px.
    pub spot_sigma_px: f64,
    /// The spot's peak above the background (the continuous Gaussian's amplitude), DN.
    pub peak_dn: f64,
    /// The background level, DN.
    pub background_dn: f64,
    /// Electrons per DN for the shot noise; 0 switches shot noise off.
    pub gain_e_per_dn: f64,
    /// Read noise (1 σ), DN.
    pub read_noise_dn: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            bit_depth: 12,
            file_format: ImageFormat::Png,
            window_px: Some(64),
            spot_sigma_px: 1.5,
            peak_dn: 2000.0,
            background_dn: 64.0,
            gain_e_per_dn: 4.0,
            read_noise_dn: 2.0,
        }
    }
}

/// The frame file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ImageFormat {
    /// Binary PGM.
    Pgm,
    /// PNG.
    Png,
}

impl ImageFormat {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            ImageFormat::Pgm => "pgm",
            ImageFormat::Png => "png",
        }
    }
}

/// An inclusive grid of angles `from, from + step, …, to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// First angle, degrees.
    pub from_deg: f64,
    /// Last angle, degrees.
    pub to_deg: f64,
    /// Step, degrees (> 0).
    pub step_deg: f64,
}

impl Grid {
    /// A grid.
    pub const fn new(from_deg: f64, to_deg: f64, step_deg: f64) -> Self {
        Self {
            from_deg,
            to_deg,
            step_deg,
        }
    }

    /// The single angle `value_deg`.
    pub const fn single(value_deg: f64) -> Self {
        Self::new(value_deg, value_deg, 1.0)
    }

    /// The angles, degrees: `from + k·step` for k = 0 … round((to − from) / step). `None`
    /// for a non-positive or non-finite step, `to < from`, or more than 100 000 angles.
    pub fn values_deg(&self) -> Option<Vec<f64>> {
        let span = self.to_deg - self.from_deg;
        let valid = self.step_deg > 0.0 && span >= 0.0 && span.is_finite();
        let count = libm::round(span / self.step_deg);
        if !valid || !(0.0..100_000.0).contains(&count) {
            return None;
        }
        // `count` is a whole number in [0, 1e5): exact as an integer.
        let count = count as u32;
        Some(
            (0..=count)
                .map(|k| self.from_deg + f64::from(k) * self.step_deg)
                .collect(),
        )
    }
}

/// The positions of the three runs (\[G\] §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct RunsConfig {
    /// Imaging sweep α (γ = 0): default −15…15° by 2° (16 values).
    pub imaging_alpha: Grid,
    /// Imaging sweep β: default −12…12° by 2° (13 values).
    pub imaging_beta: Grid,
    /// Inclinometer sweep β (α = 0): default −10…10° by 5°.
    pub inclinometer_beta: Grid,
    /// Inclinometer sweep γ: default −10…10° by 5°.
    pub inclinometer_gamma: Grid,
    /// Number of random verification positions (default 27).
    pub verification_count: u32,
    /// Verification α uniform in ±this, degrees.
    pub verification_alpha_max_deg: f64,
    /// Verification β uniform in ±this, degrees.
    pub verification_beta_max_deg: f64,
    /// Verification γ uniform in ±this, degrees.
    pub verification_gamma_max_deg: f64,
    /// A verification position is redrawn unless its true spot is at least this far inside
    /// the sensor's edges, px.
    pub verification_edge_margin_px: f64,
}

impl Default for RunsConfig {
    fn default() -> Self {
        Self {
            imaging_alpha: Grid::new(-15.0, 15.0, 2.0),
            imaging_beta: Grid::new(-12.0, 12.0, 2.0),
            inclinometer_beta: Grid::new(-10.0, 10.0, 5.0),
            inclinometer_gamma: Grid::new(-10.0, 10.0, 5.0),
            verification_count: 27,
            verification_alpha_max_deg: 13.0,
            verification_beta_max_deg: 10.0,
            verification_gamma_max_deg: 10.0,
            verification_edge_margin_px: 10.0,
        }
    }
}
