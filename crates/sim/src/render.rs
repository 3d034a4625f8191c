//! Rendering a spot frame: a Gaussian spot integrated over each pixel, on a flat background,
//! with shot noise (Poisson in electrons) and Gaussian read noise, quantised and clipped to the
//! bit depth.
//!
//! Pixel (i, j) covers u ∈ [i − ½, i + ½), v ∈ [j − ½, j + ½) of the full frame: pixel centres
//! are at integer coordinates, as for the dataset's centroids.

use tscal_core::camera::Pixel;
use tscal_dataset::SensorDesign;
use tscal_dataset::frame::GreyFrame;

use crate::config::RenderConfig;
use crate::error::SimError;
use crate::noise::Noise;

/// A rendered window and where it sits in the full frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// The pixels.
    pub frame: GreyFrame,
    /// Column of the window's first pixel in the full frame, px.
    pub origin_u_px: u32,
    /// Row of the window's first pixel in the full frame, px.
    pub origin_v_px: u32,
}

/// The expected signal (DN above background) of the pixel centred at `centre` for a unit-area
/// Gaussian of standard deviation `sigma` centred at `spot`: the Gaussian's integral over the
/// pixel along one axis.
fn pixel_fraction(centre: f64, spot: f64, sigma: f64) -> f64 {
    let scale = 1.0 / (core::f64::consts::SQRT_2 * sigma);
    0.5 * (libm::erf((centre + 0.5 - spot) * scale) - libm::erf((centre - 0.5 - spot) * scale))
}

/// The window's origin: centred on the spot's nearest pixel, shifted to stay on the sensor.
fn window_origin(spot: f64, side: u32, sensor_side: u32) -> u32 {
    let start = libm::round(spot) - f64::from(side / 2);
    // Clamped into [0, sensor_side − side], a whole number: exact as an integer.
    start.clamp(0.0, f64::from(sensor_side - side)) as u32
}

/// Renders the spot at `spot` (distorted pixel coordinates of the full frame).
pub fn render_spot(
    spot: Pixel,
    design: &SensorDesign,
    config: &RenderConfig,
    noise: &mut Noise,
) -> Result<Window, SimError> {
    let (width, height) = (design.image_width_px, design.image_height_px);
    let (window_width, window_height) = match config.window_px {
        Some(side) if side >= 1 && side <= width && side <= height => (side, side),
        Some(_) => {
            return Err(SimError::Config {
                field: "spot.render.window_px",
                why: "must be between 1 and the sensor's smaller side",
            });
        }
        None => (width, height),
    };
    if !(config.spot_sigma_px > 0.0 && config.peak_dn >= 0.0 && config.background_dn >= 0.0) {
        return Err(SimError::Config {
            field: "spot.render",
            why: "spot_sigma_px must be positive, peak_dn and background_dn non-negative",
        });
    }
    let origin_u_px = window_origin(spot.u, window_width, width);
    let origin_v_px = window_origin(spot.v, window_height, height);
    let mut frame =
        GreyFrame::new(window_width, window_height, config.bit_depth).map_err(|_| {
            SimError::Config {
                field: "spot.render.bit_depth",
                why: "must be 8 or 12",
            }
        })?;
    // The Gaussian's volume is peak · 2π σ²; each pixel gets its share.
    let volume =
        config.peak_dn * core::f64::consts::TAU * config.spot_sigma_px * config.spot_sigma_px;
    let column_fractions: Vec<f64> = (0..window_width)
        .map(|i| pixel_fraction(f64::from(origin_u_px + i), spot.u, config.spot_sigma_px))
        .collect();
    let max = f64::from(frame.max_value());
    for j in 0..window_height {
        let row_fraction = pixel_fraction(f64::from(origin_v_px + j), spot.v, config.spot_sigma_px);
        for (i, column_fraction) in (0..window_width).zip(&column_fractions) {
            let expected_dn = config.background_dn + volume * row_fraction * column_fraction;
            let with_shot_dn = if config.gain_e_per_dn > 0.0 {
                noise.poisson(expected_dn * config.gain_e_per_dn) / config.gain_e_per_dn
            } else {
                expected_dn
            };
            let value = libm::round(with_shot_dn + noise.gaussian(config.read_noise_dn));
            // Clipped into [0, max ≤ 4095]: exact as a u16.
            frame.set(i, j, value.clamp(0.0, max) as u16);
        }
    }
    Ok(Window {
        frame,
        origin_u_px,
        origin_v_px,
    })
}
