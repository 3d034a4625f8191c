//! Renders pixel-integrated Gaussian spots, for the centroid's tests and its bench in
//! `crates/bench` (both include this file with `#[path]`; it is not part of the library, which
//! holds only what the sensor runs).
//!
//! Pixel convention as in `tscal_core::centroid::ImageView`: the sample at (col, row) integrates
//! the spot over `[col − ½, col + ½] × [row − ½, row + ½]`.

#![allow(dead_code)] // Each includer uses a different part.

use core::f64::consts::{PI, SQRT_2};

/// A circular Gaussian spot.
#[derive(Debug, Clone, Copy)]
pub struct GaussianSpot {
    /// Centre, column coordinate, px.
    pub u: f64,
    /// Centre, row coordinate, px.
    pub v: f64,
    /// Standard deviation, px.
    pub sigma_px: f64,
    /// Peak of the continuous Gaussian, ADU (flux = peak · 2πσ²).
    pub peak_adu: f64,
}

/// Fraction of a unit 1-D Gaussian at `centre` falling in each pixel `0..len`.
fn pixel_fractions(len: usize, centre: f64, sigma_px: f64) -> Vec<f64> {
    let scale = 1.0 / (sigma_px * SQRT_2);
    (0..len)
        .map(|index| {
            let lower = (index as f64 - 0.5 - centre) * scale;
            let upper = (index as f64 + 0.5 - centre) * scale;
            0.5 * (libm::erf(upper) - libm::erf(lower))
        })
        .collect()
}

/// A `width` × `height` frame (stride = width) of `background_adu` plus the spots, unquantised.
pub fn render(
    width: usize,
    height: usize,
    background_adu: f64,
    spots: &[GaussianSpot],
) -> Vec<f64> {
    let mut frame = vec![background_adu; width * height];
    for spot in spots {
        let flux = spot.peak_adu * 2.0 * PI * spot.sigma_px * spot.sigma_px;
        let across = pixel_fractions(width, spot.u, spot.sigma_px);
        let down = pixel_fractions(height, spot.v, spot.sigma_px);
        for (row, fraction_row) in frame.chunks_exact_mut(width).zip(&down) {
            for (value, fraction_col) in row.iter_mut().zip(&across) {
                *value += flux * fraction_row * fraction_col;
            }
        }
    }
    frame
}

/// Rounds to the nearest ADU and clips to `0 ..= 255`.
pub fn to_u8(frame: &[f64]) -> Vec<u8> {
    frame
        .iter()
        .map(|&value| value.round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// Rounds to the nearest ADU and clips to `0 ..= max_adu`.
pub fn to_u16(frame: &[f64], max_adu: u16) -> Vec<u16> {
    frame
        .iter()
        .map(|&value| value.round().clamp(0.0, f64::from(max_adu)) as u16)
        .collect()
}

/// Adds zero-mean Gaussian noise of `sigma_adu`, reproducibly from `seed` (xorshift64* and
/// Box–Muller; good enough for test frames, not for statistics).
pub fn add_noise(frame: &mut [f64], sigma_adu: f64, seed: u64) {
    let mut state = seed | 1;
    let mut uniform = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        // 53 random bits in (0, 1].
        ((state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    };
    for value in frame.iter_mut() {
        let radius = (-2.0 * uniform().ln()).sqrt();
        *value += sigma_adu * radius * (2.0 * PI * uniform()).cos();
    }
}
