//! Rendered spot frames: the core's centroid (`tscal_core::centroid::find_spot`, default
//! configuration) recovers the true spot centre within the noise the frame's photon and read
//! noise predict.
//!
//! The prediction: the thresholded centre of gravity `u = Σ wᵢ uᵢ / W`, `wᵢ = (Iᵢ − T)⁺`, moves
//! to first order by `Σ (uᵢ − u) δIᵢ / W`, so `σ_u² = Σ_{Iᵢ > T} (uᵢ − u)² var(Iᵢ) / W²` with
//! `var(Iᵢ) = E[Iᵢ] / gain + σ_read² + 1/12` (shot, read and quantisation noise, DN²) and
//! `T = background + 3 σ_background`. At the default frame (σ_spot 1.5 px, peak 2000 DN on 64
//! DN, 4 e⁻/DN, 2 DN read noise, 12 bit) that is about 0.005 px per axis. The centroid's own
//! sampling S-curve at σ_spot = 1.5 px is below 1e-3 px (core's documentation), added as a
//! bias allowance.

use tscal_core::camera::Pixel;
use tscal_core::centroid::{CentroidConfig, ImageView, find_spot};
use tscal_dataset::frame::GreyFrame;
use tscal_dataset::{SensorDesign, Spot, load_sensor_dataset};
use tscal_sim::noise::{Noise, Stream};
use tscal_sim::render::render_spot;
use tscal_sim::simulate::design_of;
use tscal_sim::{Grid, RenderConfig, SimConfig, simulate};

/// The S-curve allowance, px.
const SAMPLING_BIAS_PX: f64 = 1e-3;

/// The centroid of a window, in full-frame coordinates.
fn centroid(frame: &GreyFrame, origin: (u32, u32)) -> Pixel {
    let view = ImageView::new(
        frame.pixels(),
        frame.width_px() as usize,
        frame.height_px() as usize,
        frame.width_px() as usize,
    )
    .expect("a well-formed frame")
    .with_saturation_level(frame.max_value());
    let spot = find_spot(&view, &CentroidConfig::DEFAULT).expect("one clean spot");
    Pixel {
        u: spot.pixel.u + f64::from(origin.0),
        v: spot.pixel.v + f64::from(origin.1),
    }
}

/// The predicted centroid σ on each axis (module docs), from the noise-free expected frame.
fn predicted_sigma(spot: Pixel, origin: (u32, u32), side: u32, c: &RenderConfig) -> (f64, f64) {
    let fraction = |centre: f64, at: f64| {
        let s = 1.0 / (std::f64::consts::SQRT_2 * c.spot_sigma_px);
        0.5 * (libm::erf((centre + 0.5 - at) * s) - libm::erf((centre - 0.5 - at) * s))
    };
    let volume = c.peak_dn * std::f64::consts::TAU * c.spot_sigma_px.powi(2);
    let variance = |mean: f64| mean / c.gain_e_per_dn + c.read_noise_dn.powi(2) + 1.0 / 12.0;
    let threshold = c.background_dn + 3.0 * variance(c.background_dn).sqrt();
    let (mut weight, mut var_u, mut var_v) = (0.0, 0.0, 0.0);
    for j in 0..side {
        for i in 0..side {
            let (u, v) = (f64::from(origin.0 + i), f64::from(origin.1 + j));
            let mean = c.background_dn + volume * fraction(u, spot.u) * fraction(v, spot.v);
            if mean > threshold {
                weight += mean - threshold;
                var_u += (u - spot.u).powi(2) * variance(mean);
                var_v += (v - spot.v).powi(2) * variance(mean);
            }
        }
    }
    (var_u.sqrt() / weight, var_v.sqrt() / weight)
}

#[test]
fn the_core_centroid_recovers_the_spot_within_the_predicted_noise() {
    let config = RenderConfig::default();
    let design: SensorDesign = design_of(&SimConfig::default());
    let mut frames = Noise::new(99, Stream::Frames);
    let mut places = Noise::new(99, Stream::Positions);
    let side = config.window_px.expect("a window");
    let (mut sum_sq_u, mut sum_sq_v, mut sum_pred_u, mut sum_pred_v) = (0.0, 0.0, 0.0, 0.0);
    let count = 300;
    for _ in 0..count {
        let spot = Pixel {
            u: 200.0 + 800.0 * places.uniform(),
            v: 200.0 + 600.0 * places.uniform(),
        };
        let window = render_spot(spot, &design, &config, &mut frames).expect("renders");
        let origin = (window.origin_u_px, window.origin_v_px);
        let found = centroid(&window.frame, origin);
        let (sigma_u, sigma_v) = predicted_sigma(spot, origin, side, &config);
        let (du, dv) = (found.u - spot.u, found.v - spot.v);
        assert!(
            du.abs() < 5.0 * sigma_u + SAMPLING_BIAS_PX,
            "{spot:?}: du {du} vs σ {sigma_u}"
        );
        assert!(
            dv.abs() < 5.0 * sigma_v + SAMPLING_BIAS_PX,
            "{spot:?}: dv {dv} vs σ {sigma_v}"
        );
        sum_sq_u += du * du;
        sum_sq_v += dv * dv;
        sum_pred_u += sigma_u * sigma_u;
        sum_pred_v += sigma_v * sigma_v;
    }
    let rms = |s: f64| (s / f64::from(count)).sqrt();
    let (rms_u, rms_v, pred_u, pred_v) = (
        rms(sum_sq_u),
        rms(sum_sq_v),
        rms(sum_pred_u),
        rms(sum_pred_v),
    );
    eprintln!(
        "centroid error RMS u {rms_u:.5} px (predicted {pred_u:.5}), v {rms_v:.5} px (predicted {pred_v:.5})"
    );
    for (measured, predicted) in [(rms_u, pred_u), (rms_v, pred_v)] {
        assert!(
            predicted > 0.003 && predicted < 0.01,
            "the default frame's σ is about 0.005 px"
        );
        assert!(
            measured < 1.25 * predicted + SAMPLING_BIAS_PX,
            "{measured} vs {predicted}"
        );
        assert!(
            measured > 0.75 * predicted,
            "{measured} vs {predicted}: noise missing?"
        );
    }
}

#[test]
fn noise_free_frames_centre_to_the_sampling_bias() {
    let config = RenderConfig {
        gain_e_per_dn: 0.0,
        read_noise_dn: 0.0,
        ..RenderConfig::default()
    };
    let design = design_of(&SimConfig::default());
    let mut frames = Noise::new(5, Stream::Frames);
    for k in 0..20 {
        let spot = Pixel {
            u: 600.0 + 0.05 * f64::from(k),
            v: 500.0 + 0.037 * f64::from(k),
        };
        let window = render_spot(spot, &design, &config, &mut frames).expect("renders");
        let found = centroid(&window.frame, (window.origin_u_px, window.origin_v_px));
        // Quantisation to whole DN is the only noise left: a few 1e-4 px.
        assert!(
            (found.u - spot.u).abs() < 2.0 * SAMPLING_BIAS_PX,
            "{found:?} vs {spot:?}"
        );
        assert!(
            (found.v - spot.v).abs() < 2.0 * SAMPLING_BIAS_PX,
            "{found:?} vs {spot:?}"
        );
    }
}

/// The files the simulator writes: each referenced frame, read back from disk and centred by
/// the core, lands on the truth's spot.
#[test]
fn written_frames_are_found_where_the_truth_says() {
    let mut config = SimConfig::default();
    config.spot.render = Some(RenderConfig {
        bit_depth: 12,
        ..RenderConfig::default()
    });
    config.runs.imaging_alpha = Grid::new(-10.0, 10.0, 10.0);
    config.runs.imaging_beta = Grid::new(-8.0, 8.0, 8.0);
    config.runs.verification_count = 3;
    let simulation = simulate(&config, 21).expect("simulates");
    let dir = std::env::temp_dir().join(format!("tscal-sim-frames-{}", std::process::id()));
    let written = simulation.write(&dir, true).expect("writes");
    let dataset = load_sensor_dataset(&written.dataset).expect("loads, frames exist");
    let mut checked = 0;
    for (p, t) in dataset
        .runs
        .imaging
        .iter()
        .zip(&simulation.truth.runs.imaging)
    {
        let Spot::Image(image) = &p.spot else {
            panic!("id {}: a frame", p.id)
        };
        let frame = GreyFrame::read(&dir.join(&image.file), image.bit_depth).expect("reads");
        let found = centroid(&frame, (image.origin_u_px, image.origin_v_px));
        let truth = t.spot.expect("on the sensor").pixel();
        // Five predicted σ (0.006 px) and the sampling allowance.
        let tolerance = 5.0 * 0.006 + SAMPLING_BIAS_PX;
        assert!(
            (found.u - truth.u).abs() < tolerance && (found.v - truth.v).abs() < tolerance,
            "id {}",
            p.id
        );
        checked += 1;
    }
    assert_eq!(checked, 9);
    std::fs::remove_dir_all(&dir).expect("clean up");
}
