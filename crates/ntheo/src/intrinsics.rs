//! The intrinsic calibration from CMM data ([W] §III A): a circle fit to each bead trace gives
//! the vertical and horizontal axes (centre = axis point, normal = axis direction, oriented by
//! the table's rotation sense), a line fit to the laser spots gives the sight axis; their
//! covariances make the station's 18×18 intrinsics covariance (block diagonal: the three fits
//! use separate data).

use super::circle::{CircleCriterion, CircleError, CircleFit, fit_circle};
use tscal_dataset::ntheo::ReadingConvention;

use super::files::{CmmData, StationData};
use super::fit::{FitError, LineFit, fit_line};
use super::station::Station;
use super::system::IntrinsicsCovariance;

/// An axis could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IntrinsicsError {
    /// A bead trace does not give a circle.
    #[error("{axis} trace: {source}")]
    Circle {
        /// "vertical" or "horizontal".
        axis: &'static str,
        /// Why the circle fit failed.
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
    // Block diagonal: the three fits use separate data. None if a fit gives no σ (the
    // minimum-zone circles).
    let covariance = match (vertical.covariance, horizontal.covariance) {
        (Some(v), Some(h)) => {
            let mut covariance = IntrinsicsCovariance::zeros();
            for (k, (point, direction)) in [
                (v.centre_mm2, v.normal),
                (h.centre_mm2, h.normal),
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
            Some(covariance)
        }
        _ => None,
    };
    Ok((
        StationData {
            name: cmm.station.clone(),
            station,
            covariance,
            readings: ReadingConvention::default(),
        },
        IntrinsicsReport {
            vertical,
            horizontal,
            sight,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::super::line::Line;
    use super::super::paper::table1_left;
    use super::*;
    use nalgebra::Vector3;

    /// A bead at `bead_mm` probed as the table turns about `axis` through `angles_rad`.
    fn bead_trace(axis: &Line, bead_mm: Vector3<f64>, angles_rad: &[f64]) -> Vec<Vector3<f64>> {
        let bead = Line::new(bead_mm, Vector3::x_axis());
        angles_rad
            .iter()
            .map(|a| bead.rotated_about(axis, *a).point_mm)
            .collect()
    }

    #[test]
    fn noise_free_cmm_data_give_back_the_station() {
        let truth = table1_left();
        let angles: Vec<f64> = (0..24).map(|k| f64::from(k) * 15f64.to_radians()).collect();
        let pitch: Vec<f64> = (0..13)
            .map(|k| f64::from(k - 6) * 5f64.to_radians())
            .collect();
        let vertical = bead_trace(&truth.vertical, Vector3::new(120.0, -300.0, 40.0), &angles);
        let horizontal = bead_trace(
            &truth.horizontal,
            Vector3::new(-260.0, -800.0, 60.0),
            &pitch,
        );
        let beam_spots = (0..8)
            .map(|k| {
                truth.sight.point_mm + truth.sight.direction.into_inner() * (100.0 * f64::from(k))
            })
            .collect();
        let cmm = CmmData {
            station: "left".into(),
            vertical_trace: (vertical, angles),
            horizontal_trace: (horizontal, pitch),
            beam_spots,
        };
        let (data, report) = calibrate_intrinsics(&cmm, CircleCriterion::LeastSquares).unwrap();
        for (fit, want) in [
            (data.station.vertical, truth.vertical),
            (data.station.horizontal, truth.horizontal),
            (data.station.sight, truth.sight),
        ] {
            assert!((fit.direction.into_inner() - want.direction.into_inner()).norm() < 1e-10);
            assert!(fit.distance_to(&want.point_mm) < 1e-8);
        }
        assert!(report.vertical.max_mm < 1e-9 && report.sight.rms_mm < 1e-9);
        assert!(data.covariance.is_some());
    }
}
