//! The checks a dataset must pass before anything uses it: every number finite and physically
//! possible, every spot on the sensor, every inclinometer reading consistent with its range,
//! no position twice.

use std::path::Path;

use tscal_core::camera::Pixel;

use crate::error::{FieldProblem, FileError, Location, Section};
use crate::sensor::{Position, SensorDataset, SensorDesign, Spot, StatedAccuracies};

/// Validates everything but the image files' existence.
pub(crate) fn sensor_dataset(dataset: &SensorDataset, path: &Path) -> Result<(), FileError> {
    let fail = |location: Location, field: &str, problem: FieldProblem| FileError::Field {
        path: path.to_owned(),
        location,
        field: field.to_owned(),
        problem,
    };
    sensor_design(&dataset.sensor)
        .map_err(|(f, p)| fail(Location::section(Section::Sensor), &f, p))?;
    accuracies(&dataset.accuracies)
        .map_err(|(f, p)| fail(Location::section(Section::Accuracies), &f, p))?;
    let default_location = Location::section(Section::DefaultPose);
    position(&dataset.default_pose, dataset).map_err(|(f, p)| fail(default_location, &f, p))?;
    if dataset
        .default_pose
        .commanded
        .fields()
        .iter()
        .any(|(_, value)| *value != 0.0)
    {
        return Err(fail(
            default_location,
            "commanded",
            FieldProblem::NotDefaultPose,
        ));
    }
    for (section, run) in runs(dataset) {
        for (index, p) in run.iter().enumerate() {
            position(p, dataset).map_err(|(f, problem)| {
                fail(Location::position(section, index, Some(p.id)), &f, problem)
            })?;
        }
        duplicates(run, section, path)?;
    }
    Ok(())
}

/// Checks that every referenced image exists next to the dataset file.
pub(crate) fn image_files(dataset: &SensorDataset, path: &Path) -> Result<(), FileError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let positions = std::iter::once((
        Location::section(Section::DefaultPose),
        &dataset.default_pose,
    ))
    .chain(runs(dataset).into_iter().flat_map(|(section, run)| {
        run.iter()
            .enumerate()
            .map(move |(index, p)| (Location::position(section, index, Some(p.id)), p))
    }));
    for (location, p) in positions {
        if let Spot::Image(image) = &p.spot {
            let file = dir.join(&image.file);
            if !file.is_file() {
                return Err(FileError::Field {
                    path: path.to_owned(),
                    location,
                    field: "spot.file".to_owned(),
                    problem: FieldProblem::ImageMissing(file),
                });
            }
        }
    }
    Ok(())
}

fn runs(dataset: &SensorDataset) -> [(Section, &[Position]); 3] {
    [
        (Section::Imaging, &dataset.runs.imaging),
        (Section::Inclinometer, &dataset.runs.inclinometer),
        (Section::Verification, &dataset.runs.verification),
    ]
}

/// A field's name inside its section and what is wrong with it.
type Problem = (String, FieldProblem);

fn finite(field: &str, value: f64) -> Result<f64, Problem> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err((field.to_owned(), FieldProblem::NotFinite))
    }
}

/// Checks `value` is finite and inside an interval described by `allowed`.
fn within(
    field: &str,
    value: f64,
    inside: impl Fn(f64) -> bool,
    allowed: &'static str,
) -> Result<(), Problem> {
    if inside(finite(field, value)?) {
        Ok(())
    } else {
        Err((
            field.to_owned(),
            FieldProblem::OutOfInterval { value, allowed },
        ))
    }
}

fn sensor_design(sensor: &SensorDesign) -> Result<(), Problem> {
    for (field, value) in [
        ("image_width_px", sensor.image_width_px),
        ("image_height_px", sensor.image_height_px),
    ] {
        within(field, f64::from(value), |v| v >= 1.0, "[1, ∞)")?;
    }
    within(
        "pixel_pitch_um",
        sensor.pixel_pitch_um,
        |v| v > 0.0,
        "(0, ∞)",
    )?;
    within(
        "focal_length_mm",
        sensor.focal_length_mm,
        |v| v > 0.0,
        "(0, ∞)",
    )?;
    for (field, rotation) in [
        ("c_from_r_nominal", &sensor.c_from_r_nominal),
        ("i_from_r_nominal", &sensor.i_from_r_nominal),
    ] {
        if !rotation.is_rotation() {
            return Err((field.to_owned(), FieldProblem::NotARotation));
        }
    }
    Ok(())
}

fn accuracies(a: &StatedAccuracies) -> Result<(), Problem> {
    for (field, value) in [
        ("table_angle_sigma_arcsec", a.table_angle_sigma_arcsec),
        ("station_angle_sigma_arcsec", a.station_angle_sigma_arcsec),
        ("station_distance_sigma_mm", a.station_distance_sigma_mm),
        ("station_distance_sigma_ppm", a.station_distance_sigma_ppm),
        ("inclinometer_sigma_deg", a.inclinometer_sigma_deg),
        ("spot_sigma_px", a.spot_sigma_px),
    ] {
        within(field, value, |v| v >= 0.0, "[0, ∞)")?;
    }
    within(
        "inclinometer_range_deg",
        a.inclinometer_range_deg,
        |v| v > 0.0 && v < 90.0,
        "(0, 90)",
    )
}

fn position(p: &Position, dataset: &SensorDataset) -> Result<(), Problem> {
    within("samples", f64::from(p.samples), |v| v >= 1.0, "[1, ∞)")?;
    for (prefix, angles) in [("commanded", &p.commanded), ("read", &p.read)] {
        for (name, value) in angles.fields() {
            finite(&format!("{prefix}.{name}"), value)?;
        }
    }
    within(
        "station.hz_deg",
        p.station.hz_deg,
        |v| (0.0..360.0).contains(&v),
        "[0, 360)",
    )?;
    within(
        "station.v_deg",
        p.station.v_deg,
        |v| (0.0..=180.0).contains(&v),
        "[0, 180]",
    )?;
    within(
        "station.slope_distance_m",
        p.station.slope_distance_m,
        |v| v > 0.0,
        "(0, ∞)",
    )?;
    spot(&p.spot, &dataset.sensor)?;
    let range_deg = dataset.accuracies.inclinometer_range_deg;
    for (field, value) in [
        ("inclinometer.eta_deg", p.inclinometer.eta_deg),
        ("inclinometer.mu_deg", p.inclinometer.mu_deg),
    ] {
        let value_deg = finite(field, value)?;
        if !p.inclinometer.out_of_range && value_deg.abs() > range_deg {
            return Err((
                field.to_owned(),
                FieldProblem::InclinometerBeyondRange {
                    value_deg,
                    range_deg,
                },
            ));
        }
    }
    Ok(())
}

fn spot(spot: &Spot, sensor: &SensorDesign) -> Result<(), Problem> {
    match spot {
        Spot::Centroid { u_px, v_px } => {
            let pixel = Pixel {
                u: finite("spot.u_px", *u_px)?,
                v: finite("spot.v_px", *v_px)?,
            };
            if sensor.contains(pixel) {
                Ok(())
            } else {
                Err((
                    "spot".to_owned(),
                    FieldProblem::SpotOutsideImage {
                        u_px: pixel.u,
                        v_px: pixel.v,
                        width_px: sensor.image_width_px,
                        height_px: sensor.image_height_px,
                    },
                ))
            }
        }
        Spot::Image(image) => {
            let bad =
                |field: &str, why| Err((format!("spot.{field}"), FieldProblem::BadImageRef(why)));
            if image.bit_depth != 8 && image.bit_depth != 12 {
                return bad("bit_depth", "bit depth must be 8 or 12");
            }
            if crate::frame::FileKind::of(Path::new(&image.file)).is_none() {
                return bad("file", "image file must end in .pgm or .png");
            }
            let relative = Path::new(&image.file);
            if relative.is_absolute()
                || relative
                    .components()
                    .any(|c| matches!(c, std::path::Component::ParentDir))
            {
                return bad(
                    "file",
                    "image path must be relative and stay below the dataset's directory",
                );
            }
            if image.origin_u_px >= sensor.image_width_px
                || image.origin_v_px >= sensor.image_height_px
            {
                return bad("origin_u_px", "the window's origin is outside the sensor");
            }
            Ok(())
        }
        Spot::NoSpot => Ok(()),
    }
}

/// No two positions of a run may share an id or the exact commanded angles.
fn duplicates(run: &[Position], section: Section, path: &Path) -> Result<(), FileError> {
    // `+ 0.0` folds −0 into +0, so that −0° and 0° count as the same angle.
    let key = |p: &Position| p.commanded.fields().map(|(_, v)| (v + 0.0).to_bits());
    let mut by_id: Vec<(u32, usize)> = run.iter().enumerate().map(|(i, p)| (p.id, i)).collect();
    by_id.sort_unstable();
    if let Some(w) = by_id.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(FileError::DuplicateId {
            path: path.to_owned(),
            section,
            id: w[0].0,
            first_index: w[0].1,
            second_index: w[1].1,
        });
    }
    let mut by_angles: Vec<([u64; 3], usize)> =
        run.iter().enumerate().map(|(i, p)| (key(p), i)).collect();
    by_angles.sort_unstable();
    if let Some(w) = by_angles.windows(2).find(|w| w[0].0 == w[1].0) {
        let (first_index, second_index) = (w[0].1, w[1].1);
        return Err(FileError::DuplicatePosition {
            path: path.to_owned(),
            section,
            first_index,
            first_id: run[first_index].id,
            second_index,
            second_id: run[second_index].id,
        });
    }
    Ok(())
}
