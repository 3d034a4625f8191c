//! Spots given as camera frames or windows of them (`Spot::Image` in a dataset, PNG or PGM
//! files beside it; raw windows in a recording) turned into centroids on the host with
//! `tscal-core`'s centroid — the code the sensor's firmware runs, with its configuration
//! ([`CentroidConfig::DEFAULT`]) — so a frame gives exactly the centroid the sensor would have
//! sent, bit for bit.
//!
//! Every frame is checked before it is decoded (file size at most [`MAX_FRAME_FILE_BYTES`],
//! then `tscal_dataset::frame`: sides up to 16 384 px, 8 or 12 bits, a PNG whose header claims
//! more pixels than its bytes can hold is refused before allocating) and after (the window
//! must lie on the sensor's image): a missing, corrupt or truncated file is an error naming the
//! file. A frame that decodes but whose spot the centroid refuses (no spot, two spots,
//! saturated, cut by the border, larger than its window) is *unusable*: its position is
//! skipped like one where the camera saw no spot, and counted with the reason. Every measured
//! frame's quality (peak, background, noise, spot size, saturation) is kept for the report.

use std::path::{Path, PathBuf};

use serde::Serialize;
use tscal_core::camera::Pixel;
use tscal_core::centroid::{CentroidConfig, CentroidError, ImageView, SpotQuality, find_spot};
use tscal_dataset::frame::{FileKind, FrameError, GreyFrame};
use tscal_dataset::{ImageRef, Position, SensorDataset, Spot};

/// The largest frame file read, bytes: a full 16-bit 4096 × 4096 frame, uncompressed.
pub const MAX_FRAME_FILE_BYTES: u64 = 32 << 20;

/// The centroid configuration of the sensor's firmware.
pub const FIRMWARE_CENTROID: CentroidConfig = CentroidConfig::DEFAULT;

/// A frame's centroid and how the measurement went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameQuality {
    /// The frame (its file, or the recording's position).
    pub frame: String,
    /// The centroid in full-frame pixel coordinates, px.
    pub u_px: f64,
    /// The centroid's row coordinate, px.
    pub v_px: f64,
    /// The brightest pixel of the spot's window, ADU.
    pub peak_adu: u16,
    /// The background level around the spot, ADU.
    pub background_adu: f64,
    /// The background noise (1 σ), ADU.
    pub noise_adu: f64,
    /// Pixels above the threshold: the spot's size.
    pub spot_pixels: u32,
    /// Saturated pixels in the window.
    pub saturated_pixels: u32,
    /// The centre of gravity's total weight, ADU.
    pub energy_adu: f64,
}

/// A frame whose spot could not be measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnusableFrame {
    /// The frame (its file, or the recording's position).
    pub frame: String,
    /// Why the centroid refused it.
    pub reason: String,
}

/// What turning a dataset's frames into centroids found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FrameCentroids {
    /// Every frame whose spot was measured, in dataset order.
    pub measured: Vec<FrameQuality>,
    /// Every frame whose spot was refused (its position is skipped).
    pub unusable: Vec<UnusableFrame>,
}

impl FrameCentroids {
    /// Whether the dataset had any frame at all.
    pub fn is_empty(&self) -> bool {
        self.measured.is_empty() && self.unusable.is_empty()
    }
}

/// Why a frame file cannot be used at all.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FramesError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The frame file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_FRAME_FILE_BYTES`].
    #[error("{}: {bytes} bytes, more than the {MAX_FRAME_FILE_BYTES} a frame may have", path.display())]
    TooLarge {
        /// The frame file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// The file is not a frame of the stated kind and depth (corrupt, truncated, another
    /// depth, absurd dimensions).
    #[error("{}: {source}", path.display())]
    Frame {
        /// The frame file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: FrameError,
    },
    /// The window does not lie on the sensor's image.
    #[error(
        "{}: a {width_px} × {height_px} px window at ({origin_u_px}, {origin_v_px}) does not fit the {image_width_px} × {image_height_px} px image",
        path.display()
    )]
    OffImage {
        /// The frame file.
        path: PathBuf,
        /// Window width, px.
        width_px: u32,
        /// Window height, px.
        height_px: u32,
        /// Window origin column, px.
        origin_u_px: u32,
        /// Window origin row, px.
        origin_v_px: u32,
        /// The sensor's image width, px.
        image_width_px: u32,
        /// The sensor's image height, px.
        image_height_px: u32,
    },
}

/// The firmware's centroid of a window of `frame` whose first pixel is at (`origin_u_px`,
/// `origin_v_px`) of the full frame, in full-frame coordinates. 8-bit samples saturate at 255,
/// 12-bit ones at 4095.
pub fn centroid_of_frame(
    frame: &GreyFrame,
    origin_u_px: u32,
    origin_v_px: u32,
) -> Result<(Pixel, SpotQuality), CentroidError> {
    let (width, height) = (frame.width_px() as usize, frame.height_px() as usize);
    let spot = if frame.bit_depth() == 8 {
        // An 8-bit frame's values are at most 255 (GreyFrame checks every value).
        let samples: Vec<u8> = frame.pixels().iter().map(|&p| p as u8).collect();
        find_spot(
            &ImageView::new(&samples, width, height, width)?,
            &FIRMWARE_CENTROID,
        )?
    } else {
        let view = ImageView::new(frame.pixels(), width, height, width)?
            .with_saturation_level(frame.max_value());
        find_spot(&view, &FIRMWARE_CENTROID)?
    };
    let pixel = Pixel {
        u: spot.pixel.u + f64::from(origin_u_px),
        v: spot.pixel.v + f64::from(origin_v_px),
    };
    Ok((pixel, spot.quality))
}

/// The spot a measured or refused frame gives a position, and its record.
pub fn spot_of_frame(
    name: &str,
    frame: &GreyFrame,
    origin_u_px: u32,
    origin_v_px: u32,
    found: &mut FrameCentroids,
) -> Spot {
    match centroid_of_frame(frame, origin_u_px, origin_v_px) {
        Ok((pixel, q)) => {
            found.measured.push(FrameQuality {
                frame: name.to_owned(),
                u_px: pixel.u,
                v_px: pixel.v,
                peak_adu: q.peak_adu,
                background_adu: q.background_adu,
                noise_adu: q.noise_adu,
                spot_pixels: q.pixels_above_threshold,
                saturated_pixels: q.saturated_pixels,
                energy_adu: q.energy_adu,
            });
            Spot::Centroid {
                u_px: pixel.u,
                v_px: pixel.v,
            }
        }
        Err(reason) => {
            found.unusable.push(UnusableFrame {
                frame: name.to_owned(),
                reason: reason.to_string(),
            });
            Spot::NoSpot
        }
    }
}

/// Replaces every frame spot of `dataset` (read from `dataset_path`; frame files are relative
/// to its directory) by its centroid, or by "no spot" when the frame is unusable.
pub fn centroids_from_frames(
    dataset: &mut SensorDataset,
    dataset_path: &Path,
) -> Result<FrameCentroids, FramesError> {
    let dir = dataset_path.parent().unwrap_or(Path::new("."));
    centroids_of_frames(dataset, dir, read_frame)
}

/// [`centroids_from_frames`] with the frames from `frame_of` (given each frame's path under
/// `dir` and its reference) instead of from the files.
pub fn centroids_of_frames(
    dataset: &mut SensorDataset,
    dir: &Path,
    mut frame_of: impl FnMut(&Path, &ImageRef) -> Result<GreyFrame, FramesError>,
) -> Result<FrameCentroids, FramesError> {
    let (width, height) = (
        dataset.sensor.image_width_px,
        dataset.sensor.image_height_px,
    );
    let mut found = FrameCentroids::default();
    let runs = &mut dataset.runs;
    let positions = std::iter::once(&mut dataset.default_pose)
        .chain(runs.imaging.iter_mut())
        .chain(runs.inclinometer.iter_mut())
        .chain(runs.verification.iter_mut());
    for position in positions {
        convert(position, dir, (width, height), &mut frame_of, &mut found)?;
    }
    Ok(found)
}

fn convert(
    position: &mut Position,
    dir: &Path,
    (image_width_px, image_height_px): (u32, u32),
    frame_of: &mut impl FnMut(&Path, &ImageRef) -> Result<GreyFrame, FramesError>,
    found: &mut FrameCentroids,
) -> Result<(), FramesError> {
    let Spot::Image(image) = &position.spot else {
        return Ok(());
    };
    let path = dir.join(&image.file);
    let frame = frame_of(&path, image)?;
    let fits = |origin: u32, side: u32, image: u32| {
        origin.checked_add(side).is_some_and(|end| end <= image)
    };
    if !(fits(image.origin_u_px, frame.width_px(), image_width_px)
        && fits(image.origin_v_px, frame.height_px(), image_height_px))
    {
        return Err(FramesError::OffImage {
            path,
            width_px: frame.width_px(),
            height_px: frame.height_px(),
            origin_u_px: image.origin_u_px,
            origin_v_px: image.origin_v_px,
            image_width_px,
            image_height_px,
        });
    }
    position.spot = spot_of_frame(
        &image.file,
        &frame,
        image.origin_u_px,
        image.origin_v_px,
        found,
    );
    Ok(())
}

/// Reads and decodes one frame file, checking its size first.
fn read_frame(path: &Path, image: &ImageRef) -> Result<GreyFrame, FramesError> {
    let io = |source| FramesError::Io {
        path: path.to_owned(),
        source,
    };
    let kind = FileKind::of(path).ok_or_else(|| FramesError::Frame {
        path: path.to_owned(),
        source: FrameError::UnknownKind {
            path: path.to_owned(),
        },
    })?;
    let bytes = std::fs::metadata(path).map_err(io)?.len();
    if bytes > MAX_FRAME_FILE_BYTES {
        return Err(FramesError::TooLarge {
            path: path.to_owned(),
            bytes,
        });
    }
    let data = std::fs::read(path).map_err(io)?;
    let decoded = match kind {
        FileKind::Pgm => GreyFrame::decode_pgm(&data, image.bit_depth),
        FileKind::Png => GreyFrame::decode_png(&data, image.bit_depth),
    };
    decoded.map_err(|source| FramesError::Frame {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 × 40 12-bit window with a Gaussian-ish spot near (20.3, 18.6).
    fn window() -> GreyFrame {
        let mut pixels = vec![100u16; 40 * 40];
        for v in 0..40 {
            for u in 0..40 {
                let (du, dv) = (f64::from(u) - 20.3, f64::from(v) - 18.6);
                let value = 100.0 + 2000.0 * (-(du * du + dv * dv) / (2.0 * 1.5 * 1.5)).exp();
                pixels[v as usize * 40 + u as usize] = value.round() as u16;
            }
        }
        GreyFrame::from_pixels(40, 40, 12, pixels).unwrap()
    }

    #[test]
    fn a_frame_gives_the_cores_centroid_bit_for_bit_in_full_frame_coordinates() {
        let frame = window();
        let (pixel, quality) = centroid_of_frame(&frame, 600, 400).unwrap();
        let view = ImageView::new(frame.pixels(), 40, 40, 40)
            .unwrap()
            .with_saturation_level(4095);
        let core = find_spot(&view, &CentroidConfig::DEFAULT).unwrap();
        assert_eq!(pixel.u.to_bits(), (core.pixel.u + 600.0).to_bits());
        assert_eq!(pixel.v.to_bits(), (core.pixel.v + 400.0).to_bits());
        assert_eq!(quality, core.quality);
        assert!((pixel.u - 620.3).abs() < 0.05 && (pixel.v - 418.6).abs() < 0.05);
    }

    /// The calibration of `dataset` (its frames, if any, from `images`).
    fn calibrated(
        mut dataset: SensorDataset,
        images: &[(String, GreyFrame)],
    ) -> (crate::calibrate::Calibration, FrameCentroids) {
        let found = centroids_of_frames(&mut dataset, Path::new("."), |path, _| {
            let name = path.strip_prefix(".").unwrap().to_str().unwrap();
            Ok(images
                .iter()
                .find(|(file, _)| file == name)
                .unwrap()
                .1
                .clone())
        })
        .unwrap();
        let loaded = crate::dataset::run_from_dataset(&dataset, Path::new("d.json")).unwrap();
        let options = crate::calibrate::CalibrationOptions::default();
        (
            crate::calibrate::calibrate(&loaded.run, &options).unwrap(),
            found,
        )
    }

    /// A simulated dataset whose spots are rendered 64 × 64 12-bit windows calibrates with
    /// parameter σs within 10 % of those of the centroid dataset of the same bench whose
    /// centroid noise is the windows' own centroid scatter (measured here against the truth):
    /// the frames carry the information their centroids do, no more and no less. Statistically,
    /// each σ scales with the residual RMS, estimated from ≈ 400 residuals (relative standard
    /// error ≈ 3.5 %), so 10 % is ≈ 3 σ of the ratio. Seed 3: the windows' centroid scatter is
    /// 0.006 px per axis, 4 of 208 imaging windows are refused (cut by the border), and the ten
    /// σs agree within 9.2 %. About 8 s in a debug build:
    /// `cargo test --release -p tscal-calibration -- --ignored an_image_dataset`.
    #[test]
    #[ignore = "8 s in a debug build; run with --release -- --ignored"]
    fn an_image_dataset_calibrates_as_its_centroid_dataset_does() {
        use tscal_sim::{RenderConfig, SimConfig};
        let seed = 3;
        let mut config = SimConfig::default();
        config.spot.render = Some(RenderConfig::default());
        let images = tscal_sim::simulate(&config, seed).unwrap();
        let (from_frames, found) = calibrated(images.dataset.clone(), &images.images);
        // Spots within half a centroid window of the sensor's border sit off-centre in their
        // 64-px window, which then cuts the centroid's window: the firmware refuses them too.
        assert!(
            found.unusable.len() <= 5
                && found
                    .unusable
                    .iter()
                    .all(|f| f.reason.contains("cut by the border")),
            "{:?}",
            found.unusable
        );
        // The windows' centroid error against the truth (`images/imaging-0017.png` is the
        // imaging position with id 17).
        let mut squares = 0.0;
        let mut count = 0u32;
        for q in found
            .measured
            .iter()
            .filter(|q| q.frame.contains("imaging-"))
        {
            let id: usize = q.frame["images/imaging-".len()..][..4].parse().unwrap();
            let t = images.truth.runs.imaging[id].spot.unwrap();
            squares += (q.u_px - t.u_px).powi(2) + (q.v_px - t.v_px).powi(2);
            count += 1;
        }
        let scatter_px = (squares / (2.0 * f64::from(count))).sqrt();
        eprintln!("windows' centroid scatter {scatter_px:.3} px per axis");
        let mut centroids = config.clone();
        centroids.spot.render = None;
        centroids.spot.centroid_sigma_px = scatter_px;
        // Without the refused windows' positions, which carry much of the information on the
        // distortion (they are at the edge of the field).
        let mut centroid_dataset = tscal_sim::simulate(&centroids, seed).unwrap().dataset;
        let runs = &mut centroid_dataset.runs;
        for refused in &found.unusable {
            let (run, rest) = refused.frame["images/".len()..].split_once('-').unwrap();
            let id: usize = rest[..4].parse().unwrap();
            let positions = match run {
                "imaging" => &mut runs.imaging,
                "inclinometer" => &mut runs.inclinometer,
                _ => &mut runs.verification,
            };
            positions[id].spot = Spot::NoSpot;
        }
        let (from_centroids, _) = calibrated(centroid_dataset, &[]);
        let (a, b) = (
            &from_frames.imaging.covariance.std_dev,
            &from_centroids.imaging.covariance.std_dev,
        );
        let worst = a
            .iter()
            .zip(b.iter())
            .map(|(a, b)| (a / b - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("largest relative σ difference {:.1} %", worst * 100.0);
        for (k, (a, b)) in a.iter().zip(b.iter()).enumerate() {
            assert!(
                (a / b - 1.0).abs() <= 0.10,
                "parameter {k}: σ {a} from frames, {b} from centroids"
            );
        }
    }

    #[test]
    fn an_empty_frame_is_unusable_and_counted() {
        let frame = GreyFrame::from_pixels(40, 40, 8, vec![7; 1600]).unwrap();
        let mut found = FrameCentroids::default();
        assert_eq!(
            spot_of_frame("images/a.png", &frame, 0, 0, &mut found),
            Spot::NoSpot
        );
        assert_eq!(found.unusable.len(), 1);
        assert!(
            found.unusable[0].reason.starts_with("no spot"),
            "{:?}",
            found.unusable
        );
    }
}
