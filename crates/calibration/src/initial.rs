//! The closed-form start of the imaging calibration: no hand-typed guess (DESIGN §4).
//!
//! The intrinsics start at the design's ideal values ([G] Table 1). With them every spot is
//! back-projected to a beam in the camera frame, `c_vᵢ`. For a trial beam yaw φ the model's beam
//! in the table frame is `r_vᵢ(φ) = r_from_baseᵢ · Rz(φ)ᵀ · base_vᵢ(0)` and the best `c_from_r`
//! is a Procrustes fit of `c_vᵢ ≈ c_from_r · r_vᵢ(φ)`. Since `Rz(φ) = cos φ·P + sin φ·Q + Z`, the
//! correlation matrix is `B(φ) = cos φ·M_P + sin φ·M_Q + M_Z`: three 3 × 3 sums built once,
//! after which each trial φ costs one 3 × 3 SVD. φ is searched on a coarse grid over the whole
//! circle and refined by golden-section search.
//!
//! The search is over every proper rotation: the start needs no nominal mounting, so a camera
//! mounted in any orientation (rolled by any angle about its axis, or facing another way)
//! calibrates. A mirrored sensor readout (DESIGN §2) makes the camera frame right-handed: the
//! best orthogonal matrix between the two sets of beams is then a reflection, which the same SVD
//! shows; it is reported as [`StartError::MirroredReadout`]. Only that is called mirrored. A
//! mirrored readout (or a reversed α) is also fitted nearly as well by a proper camera turned
//! half round with the beam from behind (φ + 180°), only the small horizontal beam correction
//! then having the wrong sign; the design's nominal mounting tells the two apart: when the best
//! proper mounting is far from it and the mirror image of a mounting near it fits at least as
//! well, the readout is mirrored.

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, UnprojectError};
use tscal_core::so3;

use super::imaging::{ImagingParams, ImagingPoint};
use super::procrustes::{ProcrustesError, ProcrustesFit, fit_rotation};
use super::run::PositionId;

/// Step of the coarse φ grid, rad (5°: the score is smooth on a much wider scale).
const PHI_GRID_STEP: f64 = 5.0 * core::f64::consts::PI / 180.0;
/// Golden-section iterations: the bracket shrinks by 0.618 each, 10° → 1e-6 rad, well inside
/// the LM's basin (it refines φ with everything else).
const GOLDEN_ITERATIONS: usize = 25;
/// An improper fit this much better (in loss) than the best proper one means a mirror.
const MIRROR_LOSS_RATIO: f64 = 0.01;
/// A mounting within this of the nominal one counts as near it, rad (30°: the field of view).
const NEAR_NOMINAL_RAD: f64 = 30.0 * core::f64::consts::PI / 180.0;

/// The start and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// The initial parameters.
    pub params: ImagingParams,
    /// RMS angle between the back-projected and the modelled beams at the start, rad.
    pub rms_angle_rad: f64,
}

/// Why no start could be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StartError {
    /// A spot cannot be back-projected with the design's intrinsics (only possible for a spot
    /// far outside any sensible image).
    #[error("{id}: the spot cannot be back-projected with the design's intrinsics: {source}")]
    Unproject {
        /// The position.
        id: PositionId,
        /// The camera model's reason.
        source: UnprojectError,
    },
    /// The beams are degenerate (all parallel) or not finite.
    #[error("the imaging sweep does not determine a rotation: {0}")]
    Procrustes(#[from] ProcrustesError),
    /// The spots are the mirror image of what any proper rotation of the camera can give: the sensor's readout is mirrored (one image axis reversed),
    /// which flips the camera frame's handedness (DESIGN §2), or the sign convention of a table
    /// angle (α or β) is reversed. Calibrating it as is would give a meaningless fit.
    #[error(
        "the spots are mirrored: the best proper camera mounting leaves an RMS beam error of \
         {proper_rms_deg:.3}°, a reflection would leave {improper_rms_deg:.4}°; the sensor's readout is mirrored \
         (one image axis reversed) or a table angle's sign convention (α or β) is reversed"
    )]
    MirroredReadout {
        /// RMS angle of the best proper fit, degrees.
        proper_rms_deg: f64,
        /// RMS angle of the best improper fit, degrees.
        improper_rms_deg: f64,
    },
}

/// The three sums of [`B(φ)`](self): `B(φ) = cos φ·p + sin φ·q + z`.
struct PhiCorrelation {
    p: Matrix3<f64>,
    q: Matrix3<f64>,
    z: Matrix3<f64>,
    count: f64,
}

impl PhiCorrelation {
    fn new(points: &[ImagingPoint], beams_in_cam: &[Vector3<f64>]) -> Self {
        let p_mask = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
        let q_mask = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let z_mask = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 1.0));
        let mut out = Self {
            p: Matrix3::zeros(),
            q: Matrix3::zeros(),
            z: Matrix3::zeros(),
            count: points.len() as f64,
        };
        for (point, c_v) in points.iter().zip(beams_in_cam) {
            let left = c_v * point.deviation.beam_in_base(0.0).transpose();
            let right = point.r_from_base.transpose();
            out.p += left * p_mask * right;
            out.q += left * q_mask * right;
            out.z += left * z_mask * right;
        }
        out
    }

    fn at(&self, phi: f64) -> Matrix3<f64> {
        self.p * libm::cos(phi) + self.q * libm::sin(phi) + self.z
    }

    /// Loss `Σ |c_vᵢ − R r_vᵢ|² = 2n − 2·score` of unit vectors, as an RMS angle (rad).
    fn rms_angle(&self, score: f64) -> f64 {
        libm::sqrt((2.0 * (self.count - score)).max(0.0) / self.count)
    }
}

/// The coarse φ grid over the whole circle with the Procrustes fit at each point (`None` where
/// the SVD fails).
fn phi_grid(sums: &PhiCorrelation) -> Vec<(f64, Option<ProcrustesFit>)> {
    let steps = libm::round(core::f64::consts::TAU / PHI_GRID_STEP) as usize;
    (0..steps)
        .map(|k| -core::f64::consts::PI + k as f64 * PHI_GRID_STEP)
        .map(|phi| (phi, fit_rotation(&sums.at(phi)).ok()))
        .collect()
}

/// Maximises `score` over the grid (`score` is `None` where a fit is not admissible), then
/// refines by golden-section search within one grid step of the best admissible point.
/// `None` when no grid point is admissible.
fn maximise_over_phi(
    grid: &[(f64, Option<ProcrustesFit>)],
    sums: &PhiCorrelation,
    score: impl Fn(&ProcrustesFit) -> Option<f64>,
) -> Option<f64> {
    let best = grid
        .iter()
        .filter_map(|(phi, fit)| fit.as_ref().and_then(&score).map(|s| (*phi, s)))
        .fold(None, |best: Option<(f64, f64)>, (phi, s)| match best {
            Some((_, b)) if b >= s => best,
            _ => Some((phi, s)),
        })?
        .0;
    let f = |phi: f64| {
        fit_rotation(&sums.at(phi))
            .ok()
            .and_then(|fit| score(&fit))
            .unwrap_or(f64::NEG_INFINITY)
    };
    let inv_golden = 0.5 * (libm::sqrt(5.0) - 1.0);
    let (mut lo, mut hi) = (best - PHI_GRID_STEP, best + PHI_GRID_STEP);
    let mut x1 = hi - inv_golden * (hi - lo);
    let mut x2 = lo + inv_golden * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..GOLDEN_ITERATIONS {
        if f1 > f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - inv_golden * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + inv_golden * (hi - lo);
            f2 = f(x2);
        }
    }
    Some(0.5 * (lo + hi))
}

/// The closed-form start from the ideal intrinsics `ideal` (see the module's doc): the φ and
/// proper `c_from_r` that best align the back-projected beams with the modelled ones, over the
/// whole circle of φ and every rotation.
/// The design's `nominal_c_from_r` only tells a mirrored readout from its proper alias (see the
/// module's doc).
pub fn closed_form_start(
    points: &[ImagingPoint],
    ideal: Intrinsics,
    nominal_c_from_r: &Matrix3<f64>,
) -> Result<Start, StartError> {
    let beams_in_cam = points
        .iter()
        .map(|p| {
            ideal
                .unproject(p.spot)
                .map_err(|source| StartError::Unproject { id: p.id, source })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let sums = PhiCorrelation::new(points, &beams_in_cam);
    // A failed SVD is not admissible in the search; the final fit below reports the error.
    let grid = phi_grid(&sums);
    let proper = |fit: &ProcrustesFit| Some(fit.proper_score());
    let any_orthogonal = |fit: &ProcrustesFit| Some(fit.orthogonal_score());
    let improper_fit = maximise_over_phi(&grid, &sums, any_orthogonal)
        .and_then(|phi| fit_rotation(&sums.at(phi)).ok());
    let improper_rms =
        improper_fit.map_or(f64::INFINITY, |fit| sums.rms_angle(fit.orthogonal_score()));
    // The mirror image of the improper fit across the camera's x or y axis (a readout mirrored
    // in u or v), near the nominal mounting?
    let mirror_near_nominal = improper_fit.is_some_and(|fit| {
        fit.det_sign < 0.0
            && [Vector3::new(-1.0, 1.0, 1.0), Vector3::new(1.0, -1.0, 1.0)]
                .iter()
                .any(|flip| {
                    let unmirrored = Matrix3::from_diagonal(flip) * fit.orthogonal;
                    so3::angle_between(&unmirrored, nominal_c_from_r) < NEAR_NOMINAL_RAD
                })
    });
    // No admissible grid point means every SVD failed: the final fit names the reason.
    let phi = maximise_over_phi(&grid, &sums, proper).unwrap_or(0.0);
    let fit = fit_rotation(&sums.at(phi))?;
    let proper_rms = sums.rms_angle(fit.proper_score());
    let proper_far = so3::angle_between(&fit.a_from_b, nominal_c_from_r) > NEAR_NOMINAL_RAD;
    if improper_rms * improper_rms < MIRROR_LOSS_RATIO * proper_rms * proper_rms
        || (proper_far && mirror_near_nominal && improper_rms <= proper_rms)
    {
        return Err(StartError::MirroredReadout {
            proper_rms_deg: proper_rms.to_degrees(),
            improper_rms_deg: improper_rms.to_degrees(),
        });
    }
    Ok(Start {
        params: ImagingParams {
            phi,
            c_from_r: fit.a_from_b,
            intrinsics: ideal,
        },
        rms_angle_rad: proper_rms,
    })
}
