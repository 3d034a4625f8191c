//! Spot centroid on a full 1280 × 1024 8-bit frame against plain scans of the same bytes, and on
//! a 64 × 64 region of interest. Run with `cargo bench -p tscal-bench --bench centroid`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use tscal_core::centroid::{CentroidConfig, ImageView, find_spot};

#[path = "../../core/tests/support/gaussian_spot.rs"]
mod gaussian_spot;
use gaussian_spot::{GaussianSpot, add_noise, render, to_u8, to_u16};

const WIDTH: usize = 1280;
const HEIGHT: usize = 1024;

/// A noisy frame with one σ = 1.2 px spot: background 12 ADU, noise 2 ADU, peak 180 ADU.
fn frame_u8(width: usize, height: usize, u: f64, v: f64) -> Vec<u8> {
    let spot = GaussianSpot {
        u,
        v,
        sigma_px: 1.2,
        peak_adu: 180.0,
    };
    let mut frame = render(width, height, 12.0, &[spot]);
    add_noise(&mut frame, 2.0, 0x5EED);
    to_u8(&frame)
}

fn full_frame(c: &mut Criterion) {
    let frame = frame_u8(WIDTH, HEIGHT, 700.3, 401.7);
    let config = CentroidConfig::DEFAULT;
    let Ok(image) = ImageView::new(&frame, WIDTH, HEIGHT, WIDTH) else {
        panic!("bench frame geometry is valid");
    };
    // Check once that the bench measures a successful centroid, not an early refusal.
    match find_spot(&image, &config) {
        Ok(spot) => {
            assert!((spot.pixel.u - 700.3).abs() < 0.1 && (spot.pixel.v - 401.7).abs() < 0.1)
        }
        Err(error) => panic!("bench frame must give a spot: {error}"),
    }

    let mut group = c.benchmark_group("full_frame_1280x1024_u8");
    group.throughput(Throughput::Bytes(frame.len() as u64));
    group.bench_function("find_spot", |b| {
        b.iter(|| find_spot(black_box(&image), black_box(&config)))
    });
    let mut copy = vec![0u8; frame.len()];
    group.bench_function("scan_memcpy", |b| {
        b.iter(|| {
            copy.copy_from_slice(black_box(&frame));
            black_box(&copy);
        })
    });
    group.bench_function("scan_sum_u8", |b| {
        b.iter(|| black_box(&frame).iter().map(|&x| u32::from(x)).sum::<u32>())
    });
    group.bench_function("scan_max_u8", |b| {
        b.iter(|| black_box(&frame).iter().copied().max())
    });
    group.finish();
}

fn roi_64(c: &mut Criterion) {
    let config = CentroidConfig::DEFAULT;
    let frame8 = frame_u8(64, 64, 31.4, 33.6);
    let spot = GaussianSpot {
        u: 31.4,
        v: 33.6,
        sigma_px: 1.2,
        peak_adu: 3000.0,
    };
    let mut frame12 = render(64, 64, 200.0, &[spot]);
    add_noise(&mut frame12, 8.0, 0xF00D);
    let frame12 = to_u16(&frame12, 4095);
    let (Ok(image8), Ok(image12)) = (
        ImageView::new(&frame8, 64, 64, 64),
        ImageView::new(&frame12, 64, 64, 64),
    ) else {
        panic!("bench ROI geometry is valid");
    };
    let image12 = image12.with_saturation_level(4095);
    assert!(find_spot(&image8, &config).is_ok() && find_spot(&image12, &config).is_ok());

    let mut group = c.benchmark_group("roi_64x64");
    group.bench_function("find_spot_u8", |b| {
        b.iter(|| find_spot(black_box(&image8), black_box(&config)))
    });
    group.bench_function("find_spot_u16_12bit", |b| {
        b.iter(|| find_spot(black_box(&image12), black_box(&config)))
    });
    group.finish();
}

criterion_group!(benches, full_frame, roi_64);
criterion_main!(benches);
