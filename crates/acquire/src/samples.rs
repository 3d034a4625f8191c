//! Averaging repeated readings: the mean, the count and the sample standard deviation (the
//! spread the recording keeps), with the horizontal direction averaged across its 0/360° wrap.
//! The standard deviation of the mean of n independent readings is σ/√n
//! ([`Averaged::std_of_mean`]).

use core::f64::consts::TAU;

/// The mean and spread of repeated readings of one quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Averaged {
    /// The arithmetic mean.
    pub mean: f64,
    /// The sample standard deviation (n − 1 in the denominator); 0 for a single reading.
    pub std: f64,
    /// How many readings were averaged (≥ 1).
    pub n: usize,
}

impl Averaged {
    /// The standard deviation of the mean, `std / √n`: what the spread of the readings says of
    /// their mean when they are independent.
    pub fn std_of_mean(&self) -> f64 {
        self.std / (self.n as f64).sqrt()
    }
}

/// The mean and spread of `values`, `None` when there are none.
pub fn average(values: &[f64]) -> Option<Averaged> {
    let first = *values.first()?;
    // Shifting by the first value keeps the sums small: exact for identical readings.
    let n = values.len() as f64;
    let mean_offset = values.iter().map(|v| v - first).sum::<f64>() / n;
    let squares = values
        .iter()
        .map(|v| (v - first - mean_offset).powi(2))
        .sum::<f64>();
    let std = if values.len() > 1 {
        (squares / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some(Averaged {
        mean: first + mean_offset,
        std,
        n: values.len(),
    })
}

/// The mean and spread of directions in radians (a total station's Hz), each taken on the
/// branch nearest the first, with the mean wrapped into [0, 2π). Valid for readings spread
/// by less than π, which repeated readings of one target always are.
pub fn average_direction(values_rad: &[f64]) -> Option<Averaged> {
    let first = *values_rad.first()?;
    let unwrapped: Vec<f64> = values_rad
        .iter()
        .map(|v| first + (v - first + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0)
        .collect();
    let averaged = average(&unwrapped)?;
    let mean = averaged.mean.rem_euclid(TAU);
    // rem_euclid of a tiny negative value can round to exactly 2π.
    Some(Averaged {
        mean: if mean >= TAU { 0.0 } else { mean },
        ..averaged
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn identical_readings_average_to_themselves_with_no_spread() {
        let a = average(&[1.234_567_890_123, 1.234_567_890_123, 1.234_567_890_123]).unwrap();
        assert_eq!(a.mean.to_bits(), 1.234_567_890_123f64.to_bits());
        assert_eq!(a.std.to_bits(), 0f64.to_bits());
        assert!(average(&[]).is_none());
    }

    #[test]
    fn known_mean_and_sample_deviation() {
        let a = average(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((a.mean - 2.5).abs() < 1e-15);
        assert!((a.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(a.n, 4);
        assert!((a.std_of_mean() - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn directions_average_across_the_wrap() {
        let a = average_direction(&[TAU - 1e-4, 1e-4]).unwrap();
        assert!(a.mean < 1e-12 || (TAU - a.mean) < 1e-12, "{a:?}");
        assert!((a.std - 2f64.sqrt() * 1e-4).abs() < 1e-12, "{a:?}");
    }

    proptest! {
        #[test]
        fn direction_mean_matches_the_plain_mean_away_from_the_wrap(
            base in 0.1f64..6.0, offsets in proptest::collection::vec(-0.05f64..0.05, 1..8)
        ) {
            let values: Vec<f64> = offsets.iter().map(|o| base + o).collect();
            let plain = average(&values).unwrap();
            let direction = average_direction(&values).unwrap();
            prop_assert!((plain.mean - direction.mean).abs() < 1e-12);
            prop_assert!((plain.std - direction.std).abs() < 1e-12);
        }
    }
}
