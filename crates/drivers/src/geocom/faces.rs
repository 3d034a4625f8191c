//! Two-face measurement, the surveying practice that cancels a total station's collimation and
//! vertical index errors: the same target is read in face I and, after `AUT_ChangeFace`, in face
//! II; the face II reading is reduced to face I and the two are averaged.
//!
//! With collimation error `c` (line of sight not perpendicular to the tilting axis) and index
//! error `i` (vertical circle zero off the zenith), a target at true (Hz, V) reads
//!
//! ```text
//! face I:   Hz_I  = Hz + c / sin V          V_I  = V + i
//! face II:  Hz_II = Hz + π − c / sin V      V_II = 2π − V + i
//! ```
//!
//! so the reduction `Hz_II − π`, `2π − V_II` gives `Hz − c / sin V` and `V − i`, and the mean of
//! the two faces is the true (Hz, V). Half the differences are the errors themselves:
//! `(Hz_I − (Hz_II − π)) / 2 = c / sin V` and `(V_I + V_II − 2π) / 2 = i`.

use core::f64::consts::{PI, TAU};

use super::rpc::{Face, FullAngle, FullMeasurement, SimpleMeasurement, StationAngles};

/// A reading that carries Hz and V (and, for the averaged result, maybe a distance).
pub trait FaceReading {
    /// The raw circle readings, in whatever face the station was.
    fn angles(&self) -> StationAngles;

    /// The slope distance, if the reading has a valid one.
    fn slope_distance_m(&self) -> Option<f64> {
        None
    }
}

impl FaceReading for StationAngles {
    fn angles(&self) -> StationAngles {
        *self
    }
}

impl FaceReading for FullAngle {
    fn angles(&self) -> StationAngles {
        self.angles
    }
}

impl FaceReading for SimpleMeasurement {
    fn angles(&self) -> StationAngles {
        self.angles
    }

    fn slope_distance_m(&self) -> Option<f64> {
        self.slope_distance_m
    }
}

impl FaceReading for FullMeasurement {
    fn angles(&self) -> StationAngles {
        self.angles
    }

    fn slope_distance_m(&self) -> Option<f64> {
        self.slope_distance_m
    }
}

/// `angle` wrapped into [0, 2π).
fn wrap_full(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(TAU);
    // rem_euclid can return TAU itself for tiny negative inputs.
    if wrapped >= TAU { 0.0 } else { wrapped }
}

/// `angle` wrapped into (−π, π].
fn wrap_half(angle: f64) -> f64 {
    let wrapped = wrap_full(angle);
    if wrapped > PI { wrapped - TAU } else { wrapped }
}

/// The reading `angles`, taken in `face`, expressed as the face I reading of the same sight:
/// unchanged in face I; `Hz − π`, `2π − V` in face II.
pub fn to_face_one(angles: StationAngles, face: Face) -> StationAngles {
    match face {
        Face::One => angles,
        Face::Two => StationAngles {
            hz: wrap_full(angles.hz - PI),
            v: TAU - angles.v,
        },
    }
}

/// Both faces of one sight and their reduction (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoFace<M> {
    /// The raw face I reading.
    pub face_one: M,
    /// The raw face II reading.
    pub face_two: M,
    /// The mean of face I and face II reduced to face I: Hz in [0, 2π), V as in face I.
    pub mean: StationAngles,
    /// The mean slope distance of the faces that have one (`None` if neither has).
    pub slope_distance_m: Option<f64>,
    /// Half the face difference in Hz, `(Hz_I − (Hz_II − π)) / 2` = `c / sin V`: the
    /// collimation error's effect at this V.
    pub hz_half_difference_rad: f64,
    /// Half the face sum in V minus π, `(V_I + V_II − 2π) / 2` = the vertical index error.
    pub index_error_rad: f64,
    /// The face the station was in at the end (the second face measured).
    pub final_face: Face,
}

impl<M: FaceReading> TwoFace<M> {
    /// Reduces a face I and a face II reading of the same sight; `final_face` records which
    /// was taken last.
    pub fn reduce(face_one: M, face_two: M, final_face: Face) -> Self {
        let one = face_one.angles();
        let two = to_face_one(face_two.angles(), Face::Two);
        // Half the signed difference, taken across the 0/2π seam.
        let hz_half_difference_rad = wrap_half(one.hz - two.hz) / 2.0;
        let mean = StationAngles {
            hz: wrap_full(two.hz + hz_half_difference_rad),
            v: (one.v + two.v) / 2.0,
        };
        let distances: Vec<f64> = [face_one.slope_distance_m(), face_two.slope_distance_m()]
            .into_iter()
            .flatten()
            .collect();
        let slope_distance_m =
            (!distances.is_empty()).then(|| distances.iter().sum::<f64>() / distances.len() as f64);
        Self {
            index_error_rad: (one.v - two.v) / 2.0,
            face_one,
            face_two,
            mean,
            slope_distance_m,
            hz_half_difference_rad,
            final_face,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn reading(hz: f64, v: f64, face: Face, c: f64, i: f64) -> StationAngles {
        match face {
            Face::One => StationAngles {
                hz: wrap_full(hz + c / v.sin()),
                v: v + i,
            },
            Face::Two => StationAngles {
                hz: wrap_full(hz + PI - c / v.sin()),
                v: TAU - v + i,
            },
        }
    }

    proptest! {
        /// The mean of the two faces is the true sight for any collimation and index error,
        /// and the half differences are those errors.
        #[test]
        fn two_faces_cancel_collimation_and_index(
            hz in 0.0..TAU,
            v in 0.5..(PI - 0.5),
            c in -1e-3..1e-3f64,
            i in -1e-3..1e-3f64,
        ) {
            let one = reading(hz, v, Face::One, c, i);
            let two = reading(hz, v, Face::Two, c, i);
            let reduced = TwoFace::reduce(one, two, Face::Two);
            prop_assert!(wrap_half(reduced.mean.hz - hz).abs() < 1e-12);
            prop_assert!((reduced.mean.v - v).abs() < 1e-12);
            prop_assert!((reduced.hz_half_difference_rad - c / v.sin()).abs() < 1e-12);
            prop_assert!((reduced.index_error_rad - i).abs() < 1e-12);
            prop_assert!((0.0..TAU).contains(&reduced.mean.hz));
        }

        /// Reducing a face II reading to face I and back is the identity.
        #[test]
        fn face_two_reduction_is_an_involution(hz in 0.0..TAU, v in 0.1..(TAU - 0.1)) {
            let angles = StationAngles { hz, v };
            let back = to_face_one(to_face_one(angles, Face::Two), Face::Two);
            prop_assert!(wrap_half(back.hz - hz).abs() < 1e-12);
            prop_assert!((back.v - v).abs() < 1e-12);
        }
    }

    #[test]
    fn the_mean_is_taken_across_the_zero_of_the_circle() {
        // Face I just below 2π, face II reduced just above 0.
        let one = StationAngles {
            hz: TAU - 1e-4,
            v: 1.5,
        };
        let two = StationAngles {
            hz: PI + 3e-4,
            v: TAU - 1.5,
        };
        let reduced = TwoFace::reduce(one, two, Face::Two);
        assert!(
            (reduced.mean.hz - 1e-4).abs() < 1e-12,
            "{}",
            reduced.mean.hz
        );
        assert!((reduced.hz_half_difference_rad + 2e-4).abs() < 1e-12);
    }

    #[test]
    fn distances_are_averaged_over_the_faces_that_have_one() {
        let angles = StationAngles { hz: 0.0, v: 1.5 };
        let m = |d| SimpleMeasurement {
            angles,
            slope_distance_m: d,
        };
        let face_two = SimpleMeasurement {
            angles: to_face_one(angles, Face::Two),
            ..m(Some(10.2))
        };
        let mean = TwoFace::reduce(m(Some(10.0)), face_two, Face::Two).slope_distance_m;
        assert!(mean.is_some_and(|d| (d - 10.1).abs() < 1e-12), "{mean:?}");
        let face_two = SimpleMeasurement {
            slope_distance_m: None,
            ..face_two
        };
        assert_eq!(
            TwoFace::reduce(m(None), face_two, Face::Two).slope_distance_m,
            None
        );
    }
}
