//! The intrinsic calibration from CMM data ([W] §III A): a circle fit to each bead trace gives
//! the vertical and horizontal axes (centre = axis point, normal = axis direction, oriented by
//! the table's rotation sense), a line fit to the laser spots gives the sight axis; their
//! covariances make the station's 18×18 intrinsics covariance (block diagonal: the three fits
//! use separate data).

use super::circle::{CircleCriterion, CircleError, CircleFit, fit_circle};
use super::files::{CmmData, ReadingConvention, StationData};
use super::fit::{FitError, LineFit, fit_line};
use super::station::Station;
use super::system::IntrinsicsCovariance;

/// An axis could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntrinsicsError {
    /// A bead trace does not give a circle.
    #[error("{axis} trace: {source}")]
    Circle {
        /// "vertical" or "horizontal".
        axis: &'static str,
        /// Why.
        source: CircleError,
    },
    /// The laser spots do not give a line.
    #[error("beam spots: {0}")]
    Beam(FitError),
}

/// The fits behind a station's intrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsReport {
    /// The vertical table's bead circle.
    pub vertical: CircleFit,
    /// The horizontal table's bead circle.
    pub horizontal: CircleFit,
    /// The laser spots' line.
    pub sight: LineFit,
}

/// Fits a station's intrinsics to its CMM data.
pub fn calibrate_intrinsics(
    cmm: &CmmData,
    criterion: CircleCriterion,
) -> Result<(StationData, IntrinsicsReport), IntrinsicsError> {
    let circle = |axis: &'static str, (points, angles): &(Vec<_>, Vec<f64>)| {
        fit_circle(points, angles, criterion)
            .map_err(|source| IntrinsicsError::Circle { axis, source })
    };
    let vertical = circle("vertical", &cmm.vertical_trace)?;
    let horizontal = circle("horizontal", &cmm.horizontal_trace)?;
    let sight = fit_line(&cmm.beam_spots).map_err(IntrinsicsError::Beam)?;
    let station = Station {
        vertical: vertical.circle.axis(),
        horizontal: horizontal.circle.axis(),
        sight: sight.line,
    };
    let mut covariance = IntrinsicsCovariance::zeros();
    for (k, (point, direction)) in [
        (vertical.centre_covariance_mm2, vertical.normal_covariance),
        (
            horizontal.centre_covariance_mm2,
            horizontal.normal_covariance,
        ),
        (
            sight.covariance.fixed_view::<3, 3>(0, 0).into_owned(),
            sight.covariance.fixed_view::<3, 3>(3, 3).into_owned(),
        ),
    ]
    .iter()
    .enumerate()
    {
        covariance
            .fixed_view_mut::<3, 3>(6 * k, 6 * k)
            .copy_from(point);
        covariance
            .fixed_view_mut::<3, 3>(6 * k + 3, 6 * k + 3)
            .copy_from(direction);
    }
    Ok((
        StationData {
            name: cmm.station.clone(),
            station,
            covariance: Some(covariance),
            readings: ReadingConvention::default(),
        },
        IntrinsicsReport {
            vertical,
            horizontal,
            sight,
        },
    ))
}
