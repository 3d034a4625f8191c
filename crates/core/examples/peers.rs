//! The tscal side of `bench/peers`: times the core's routines on input files the peer script
//! wrote, writes the results next to them, and prints one JSON line per measurement.
//!
//! `cargo run --release -p tscal-core --features simd --example peers -- DIR [REPEATS]` reads
//! from DIR:
//! - `intrinsics_<case>.txt`: ax ay u0 v0 k1 k2; `pixels.f64`: (u, v) pairs, little-endian f64;
//! - `frame.u8` (1280 × 1024) and `window.u8` (64 × 64), 8-bit row-major;
//! - `pairs.f64`: per two-vector problem b1, r1, b2, r2 (3 each), w1, w2.
//!
//! and writes `beams_<case>.f64` (x/z, y/z per pixel, NaN where refused), `centroids.f64`
//! (u, v of the frame, then of the window) and `rotations.f64` (closed form, row-major 3 × 3).

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;
use std::{env, fs};

use nalgebra::Vector3;
use tscal_core::camera::{Intrinsics, Pixel, UnprojectError, Unprojector};
use tscal_core::centroid::{CentroidConfig, ImageView, find_spot};
use tscal_core::wahba::{VectorObservation, solve_svd, solve_two};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn read_f64(path: &Path) -> Result<Vec<f64>> {
    let bytes = fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8")))
        .collect())
}

fn write_f64(path: &Path, values: &[f64]) -> Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()).into())
}

/// Wall times of one run: min, median, max.
struct Timing {
    wall: (f64, f64, f64),
}

/// Runs `f` once to warm up, then `repeats` times.
fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> Timing {
    black_box(f());
    let mut runs: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            black_box(f());
            start.elapsed().as_secs_f64()
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    Timing {
        wall: (runs[0], runs[runs.len() / 2], runs[runs.len() - 1]),
    }
}

fn report(name: &str, count: usize, t: Timing) {
    let n = count as f64;
    let (min, median, max) = t.wall;
    println!(
        "{{\"name\": \"{name}\", \"count\": {count}, \"ns_per_item_median\": {:.3}, \"ns_per_item_min\": {:.3}, \"ns_per_item_max\": {:.3}}}",
        median / n * 1e9,
        min / n * 1e9,
        max / n * 1e9
    );
}

fn main() -> Result<()> {
    let mut args = env::args().skip(1);
    let dir = args.next().ok_or("usage: peers DIR [REPEATS]")?;
    let repeats: usize = args.next().map_or(Ok(15), |r| r.parse())?;
    let dir = Path::new(&dir);

    let pixels: Vec<Pixel> = read_f64(&dir.join("pixels.f64"))?
        .chunks_exact(2)
        .map(|p| Pixel { u: p[0], v: p[1] })
        .collect();
    for case in ["paper", "strong"] {
        let path = dir.join(format!("intrinsics_{case}.txt"));
        let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let p: Vec<f64> = text
            .split_whitespace()
            .map(str::parse)
            .collect::<std::result::Result<_, _>>()?;
        let p: [f64; 6] = p
            .try_into()
            .map_err(|_| format!("{}: need 6 numbers", path.display()))?;
        let unprojector = Unprojector::new(&Intrinsics::from_array(p))?;
        // The batch entry point: the same results as `unproject` one pixel at a time.
        let mut out = vec![Err(UnprojectError::NotFinite); pixels.len()];
        let timing = time(repeats, || {
            unprojector.unproject_many(&pixels, &mut out);
            out[out.len() / 2].map_or(0.0, |b| b.x)
        });
        report(&format!("unproject_{case}"), pixels.len(), timing);
        let single = time(repeats, || {
            pixels.iter().fold(0.0, |acc, px| {
                acc + unprojector.unproject(*px).map_or(0.0, |b| b.x)
            })
        });
        report(&format!("unproject_single_{case}"), pixels.len(), single);
        let beams: Vec<f64> = out
            .iter()
            .flat_map(|beam| match beam {
                Ok(b) => [b.x / b.z, b.y / b.z],
                Err(_) => [f64::NAN, f64::NAN],
            })
            .collect();
        write_f64(&dir.join(format!("beams_{case}.f64")), &beams)?;
    }

    let mut centroids = Vec::new();
    for (name, side_w, side_h) in [("frame", 1280usize, 1024usize), ("window", 64, 64)] {
        let path = dir.join(format!("{name}.u8"));
        let samples = fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let view = ImageView::new(&samples, side_w, side_h, side_w)?;
        let config = CentroidConfig::DEFAULT;
        let spot = find_spot(&view, &config)?;
        centroids.extend([spot.pixel.u, spot.pixel.v]);
        report(
            &format!("centroid_{name}"),
            1,
            time(repeats * 4, || find_spot(&view, &config)),
        );
        // The memory-bound reference: copying the same bytes in the same run.
        let mut copy = vec![0u8; samples.len()];
        report(
            &format!("copy_{name}"),
            1,
            time(repeats * 4, || {
                copy.copy_from_slice(black_box(&samples));
                copy[samples.len() / 2]
            }),
        );
    }
    write_f64(&dir.join("centroids.f64"), &centroids)?;

    let raw = read_f64(&dir.join("pairs.f64"))?;
    let v = |c: &[f64]| Vector3::new(c[0], c[1], c[2]);
    let pairs: Vec<(VectorObservation, VectorObservation)> = raw
        .chunks_exact(14)
        .map(|c| {
            (
                VectorObservation {
                    in_ref: v(&c[0..3]),
                    in_body: v(&c[3..6]),
                    weight: c[12],
                },
                VectorObservation {
                    in_ref: v(&c[6..9]),
                    in_body: v(&c[9..12]),
                    weight: c[13],
                },
            )
        })
        .collect();
    report(
        "wahba_closed_form",
        pairs.len(),
        time(repeats, || {
            pairs.iter().fold(0.0, |acc, (a, b)| {
                acc + solve_two(a, b).map_or(0.0, |s| s.loss)
            })
        }),
    );
    report(
        "wahba_svd",
        pairs.len(),
        time(repeats, || {
            pairs.iter().fold(0.0, |acc, (a, b)| {
                acc + solve_svd(&[*a, *b]).map_or(0.0, |s| s.loss)
            })
        }),
    );
    let rotations: Vec<f64> = pairs
        .iter()
        .flat_map(|(a, b)| {
            let m =
                solve_two(a, b).map_or(nalgebra::Matrix3::repeat(f64::NAN), |s| s.ref_from_body);
            (0..9).map(move |k| m[(k / 3, k % 3)])
        })
        .collect();
    write_f64(&dir.join("rotations.f64"), &rotations)?;
    Ok(())
}
