//! What the virtual instruments need to know about the bench, as a trait the simulator's scene
//! implements, and a small noise-free implementation for tests.

use std::sync::{Arc, Mutex};

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::{Tilt, tilt_from_up};
use tscal_core::station::{StationAngles, angles_from_beam};
use tscal_core::table::{TableAngles, r_from_base, up_in_r};

/// What the total station sees of the prism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationView {
    /// Hz and V to the prism, rad.
    pub angles: StationAngles,
    /// Slope distance to the prism's reflection centre, m.
    pub slope_distance_m: f64,
}

/// The bench as the virtual instruments observe it. One value is shared by all instruments
/// (behind a [`SharedPhysics`] mutex); the table's moves change what the others read.
///
/// Readings may carry the simulator's noise; each call is one reading (a driver that averages
/// several samples calls several times).
pub trait BenchPhysics: Send {
    /// The table has finished moving to `commanded`; returns what its encoders read there
    /// (the true pose may differ by the positioning error).
    fn move_table(&mut self, commanded: &TableAngles) -> TableAngles;

    /// What the station reads when pointed at the prism, or `None` when the prism cannot be
    /// seen (turned away, occluded): no fine adjustment or lock is then possible.
    fn station_reading(&mut self) -> Option<StationView>;

    /// What the inclinometer reads (possibly beyond its range; the instrument flags that).
    fn tilt(&mut self) -> Tilt;

    /// The sensor's spot centroid, or `None` when the beam misses the image.
    fn spot(&mut self) -> Option<Pixel>;
}

/// The physics shared by the instruments of one bench.
pub type SharedPhysics = Arc<Mutex<dyn BenchPhysics>>;

/// A noise-free bench for tests: a levelled table, a levelled station whose frame is the
/// table's base (θ₀ = 0), the prism at `lever_arm_in_r`, the camera at `c_from_r` with
/// `intrinsics`, and the inclinometer aligned with the table (`i_from_r = I`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimplePhysics {
    /// The table's current pose (exact: no positioning error).
    pub table: TableAngles,
    /// The prism's reflection centre in the table's internal frame, m.
    pub lever_arm_in_r: Vector3<f64>,
    /// The station's origin in `base`, m.
    pub station_in_base: Vector3<f64>,
    /// The camera's mounting.
    pub c_from_r: Matrix3<f64>,
    /// The camera's intrinsics.
    pub intrinsics: Intrinsics,
    /// The image size, px, for "is the spot on the sensor".
    pub image_size_px: (f64, f64),
}

impl SimplePhysics {
    /// The paper's layout, roughly: the station 10 m away on the table's −x side, its beam
    /// travelling along the roll axis into the camera (nominal mounting of \[G\] §4), a 1280 × 1024 sensor with 5.3 µm pixels
    /// behind a 50 mm lens, the prism 0.1 m above the rotation centre.
    pub fn paper_like() -> Self {
        Self {
            table: TableAngles {
                alpha: 0.0,
                beta: 0.0,
                gamma: 0.0,
            },
            lever_arm_in_r: Vector3::new(0.0, 0.0, 0.1),
            station_in_base: Vector3::new(-10.0, 0.0, 0.1),
            c_from_r: Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0),
            intrinsics: Intrinsics::ideal(0.05, 5.3e-6, 1280, 1024),
            image_size_px: (1280.0, 1024.0),
        }
    }

    /// The beam (station → prism) in `base` and its length, or `None` if the station stands
    /// at the prism.
    fn beam_in_base(&self) -> Option<(Vector3<f64>, f64)> {
        let prism_in_base = r_from_base(&self.table).transpose() * self.lever_arm_in_r;
        let offset = prism_in_base - self.station_in_base;
        let distance_m = offset.norm();
        offset.try_normalize(1e-12).map(|beam| (beam, distance_m))
    }
}

impl BenchPhysics for SimplePhysics {
    fn move_table(&mut self, commanded: &TableAngles) -> TableAngles {
        self.table = *commanded;
        *commanded
    }

    fn station_reading(&mut self) -> Option<StationView> {
        let (beam_in_base, slope_distance_m) = self.beam_in_base()?;
        let angles = angles_from_beam(&beam_in_base).ok()?;
        Some(StationView {
            angles,
            slope_distance_m,
        })
    }

    fn tilt(&mut self) -> Tilt {
        let up_in_r = up_in_r(self.table.beta, self.table.gamma);
        // Upside down has no tilt reading; a level reading stands in for the saturated sensor.
        tilt_from_up(&up_in_r).unwrap_or(Tilt { eta: 0.0, mu: 0.0 })
    }

    fn spot(&mut self) -> Option<Pixel> {
        let (beam_in_base, _) = self.beam_in_base()?;
        // The light travels from the station into the camera along the beam.
        let beam_in_c = self.c_from_r * r_from_base(&self.table) * beam_in_base;
        let pixel = self.intrinsics.project(&beam_in_c).ok()?;
        let (width, height) = self.image_size_px;
        ((0.0..width).contains(&pixel.u) && (0.0..height).contains(&pixel.v)).then_some(pixel)
    }
}
