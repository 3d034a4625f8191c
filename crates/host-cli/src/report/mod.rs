//! Figures for the sensor calibration and verification, each as `NAME.svg` and `NAME.png`
//! (through plotters; text in Noto Sans from the `notosans` crate, so no system font is needed):
//!
//! - `spot_residuals.svg`: the spot residual vectors over the image (magnified), rejected
//!   positions in red;
//! - `residuals_per_position.svg`: |residual| (px) per imaging position;
//! - `fig7_calibrated.svg`, `fig8_ideal_fitted_link.svg`, `fig8_ideal_nominal_link.svg`: the
//!   yaw, pitch and roll deviations per verification position for each labelled variant, as
//!   [G] Figs. 7–8.

use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use tscal_calibration::calibrate::SpotResidual;
use tscal_calibration::report::{CalibrationReport, VerificationReport, VerificationVariant};

/// Image size of the residual-vector plot's frame, px (the paper's sensor).
const IMAGE_SIZE_PX: (f64, f64) = (1280.0, 1024.0);

fn plot_error<E: std::error::Error + Send + Sync + 'static>(
    path: &Path,
) -> impl FnOnce(DrawingAreaErrorKind<E>) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("drawing {}: {e}", path.display())
}

/// The spot residuals the figures show: every imaging position's, with their RMS over the
/// accepted ones, px.
#[derive(Debug, Clone, Copy)]
pub struct SpotResiduals<'a> {
    /// Every imaging position's residual, rejected ones marked.
    pub residuals: &'a [SpotResidual],
    /// RMS over the accepted positions, px.
    pub spot_rms_px: f64,
}

impl<'a> From<&'a CalibrationReport> for SpotResiduals<'a> {
    fn from(report: &'a CalibrationReport) -> Self {
        Self {
            residuals: &report.residuals,
            spot_rms_px: report.spot_rms_px,
        }
    }
}

/// The figures' names: each is written as `NAME.svg` and `NAME.png`.
pub const FIGURES: [&str; 5] = [
    "spot_residuals",
    "residuals_per_position",
    "fig7_calibrated",
    "fig8_ideal_nominal_link",
    "fig8_ideal_fitted_link",
];

/// The files [`write_plots`] writes into `dir`.
fn plot_paths(dir: &Path) -> Vec<PathBuf> {
    FIGURES
        .iter()
        .flat_map(|name| ["svg", "png"].map(|ext| dir.join(format!("{name}.{ext}"))))
        .collect()
}

/// Creates `dir` if needed and claims the figures' files in it ([`crate::output::Outputs`]):
/// refused if one is an input or is being written by another process, or exists without
/// `force`.
pub fn claim_plots(
    dir: &Path,
    inputs: &[&Path],
    force: bool,
) -> anyhow::Result<crate::output::Outputs> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let paths = plot_paths(dir);
    let outputs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    Ok(crate::output::Outputs::claim(&outputs, inputs, force)?)
}

/// Writes every figure into `dir` (created if needed) and returns their paths.
pub fn write_plots(
    dir: &Path,
    calibration: SpotResiduals<'_>,
    verification: &VerificationReport,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    register_font()?;
    let mut written = Vec::new();
    let [spot, per_position, variants @ ..] = FIGURES;
    written.extend(write_both(dir, spot, &SpotResidualFigure(calibration))?);
    written.extend(write_both(
        dir,
        per_position,
        &PerPositionFigure(calibration),
    )?);
    for (variant, name) in verification.variants.iter().zip(variants) {
        written.extend(write_both(dir, name, &DeviationFigure(variant))?);
    }
    Ok(written)
}

/// Makes Noto Sans the figures' "sans-serif" (once per process).
fn register_font() -> anyhow::Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, notosans::REGULAR_TTF)
            .is_ok()
    });
    anyhow::ensure!(ok, "the bundled Noto Sans font could not be loaded");
    Ok(())
}

/// A figure that draws on any plotters backend.
trait Figure {
    /// Its size, px.
    const SIZE: (u32, u32);
    /// Draws it on `root`; `path` names the file in errors.
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        path: &Path,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

struct SpotResidualFigure<'a>(SpotResiduals<'a>);
struct PerPositionFigure<'a>(SpotResiduals<'a>);
struct DeviationFigure<'a>(&'a VerificationVariant);

impl Figure for SpotResidualFigure<'_> {
    const SIZE: (u32, u32) = (1000, 850);
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        path: &Path,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        spot_residuals(root, path, self.0)
    }
}

impl Figure for PerPositionFigure<'_> {
    const SIZE: (u32, u32) = (1000, 500);
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        path: &Path,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        residuals_per_position(root, path, self.0)
    }
}

impl Figure for DeviationFigure<'_> {
    const SIZE: (u32, u32) = (1000, 600);
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        path: &Path,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        deviations(root, path, self.0)
    }
}

/// Draws `figure` as `dir/NAME.svg` and as `dir/NAME.png` (RGB, 8 bits, through `png`).
fn write_both<F: Figure>(dir: &Path, name: &str, figure: &F) -> anyhow::Result<[PathBuf; 2]> {
    let svg = dir.join(format!("{name}.svg"));
    let mut text = String::new();
    figure.draw(
        SVGBackend::with_string(&mut text, F::SIZE).into_drawing_area(),
        &svg,
    )?;
    crate::output::write(&svg, text.as_bytes())?;
    let png = dir.join(format!("{name}.png"));
    let (width, height) = F::SIZE;
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    figure.draw(
        BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area(),
        &png,
    )?;
    let mut encoded = Vec::new();
    let mut encoder = png::Encoder::new(&mut encoded, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut writer| writer.write_image_data(&pixels))
        .with_context(|| format!("encoding {}", png.display()))?;
    crate::output::write(&png, &encoded)?;
    Ok([svg, png])
}

/// The spot residual vectors over the image, magnified so the largest accepted one is ~60 px.
fn spot_residuals<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    report: SpotResiduals<'_>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let largest = report
        .residuals
        .iter()
        .filter(|r| !r.rejected)
        .map(|r| r.norm_px())
        .fold(0.0, f64::max);
    let magnification = if largest > 0.0 {
        (60.0 / largest).round().max(1.0)
    } else {
        1.0
    };
    let fail = plot_error(path);
    root.fill(&WHITE).map_err(plot_error(path))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Spot residuals (measured − model) ×{magnification}, RMS {:.3} px",
                report.spot_rms_px
            ),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..IMAGE_SIZE_PX.0, IMAGE_SIZE_PX.1..0.0)
        .map_err(plot_error(path))?;
    chart
        .configure_mesh()
        .x_desc("u [px]")
        .y_desc("v [px]")
        .draw()
        .map_err(plot_error(path))?;
    for r in report.residuals {
        let colour = if r.rejected { RED } else { BLUE };
        let (du, dv) = if r.rejected {
            // A gross error would leave the image: draw its direction at the largest length.
            let n = r.norm_px().max(f64::MIN_POSITIVE);
            (r.du_px / n * largest, r.dv_px / n * largest)
        } else {
            (r.du_px, r.dv_px)
        };
        let tip = (r.u_px + magnification * du, r.v_px + magnification * dv);
        chart
            .draw_series([PathElement::new(
                vec![(r.u_px, r.v_px), tip],
                colour.stroke_width(2),
            )])
            .map_err(plot_error(path))?;
        chart
            .draw_series([Circle::new((r.u_px, r.v_px), 2, colour.filled())])
            .map_err(plot_error(path))?;
    }
    root.present().map_err(fail)?;
    Ok(())
}

/// |residual| per imaging position, rejected positions in red.
fn residuals_per_position<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    report: SpotResiduals<'_>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_error(path))?;
    let n = report.residuals.len().max(1) as f64;
    let top = report
        .residuals
        .iter()
        .filter(|r| !r.rejected)
        .map(|r| r.norm_px())
        .fold(0.0, f64::max)
        .max(1e-12)
        * 1.2;
    let mut chart = ChartBuilder::on(&root)
        .caption("Spot residual per imaging position", ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0.0..n, 0.0..top)
        .map_err(plot_error(path))?;
    chart
        .configure_mesh()
        .x_desc("imaging position")
        .y_desc("|residual| [px] (rejected clipped)")
        .draw()
        .map_err(plot_error(path))?;
    chart
        .draw_series(report.residuals.iter().map(|r| {
            let colour = if r.rejected { RED } else { BLUE };
            Circle::new(
                (r.id.index as f64, r.norm_px().min(top)),
                3,
                colour.filled(),
            )
        }))
        .map_err(plot_error(path))?;
    root.present().map_err(plot_error(path))?;
    Ok(())
}

/// Yaw, pitch, roll deviations per verification position ([G] Figs. 7–8).
fn deviations<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    variant: &VerificationVariant,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_error(path))?;
    let n = variant.positions.len().max(1) as f64;
    let largest = variant
        .positions
        .iter()
        .flat_map(|p| p.deviation_deg.map(f64::abs))
        .fold(0.0, f64::max)
        .max(1e-12)
        * 1.15;
    let title = format!(
        "{}: mean |dev| yaw {:.4}°, pitch {:.4}°, roll {:.4}°",
        variant.label,
        variant.yaw.mean_abs_deg,
        variant.pitch.mean_abs_deg,
        variant.roll.mean_abs_deg
    );
    draw_deviation_chart(&root, path, &title, n, largest, variant)?;
    root.present().map_err(plot_error(path))?;
    Ok(())
}

fn draw_deviation_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    n: f64,
    largest: f64,
    variant: &VerificationVariant,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5..n + 0.5, -largest..largest)
        .map_err(plot_error(path))?;
    chart
        .configure_mesh()
        .x_desc("verification position")
        .y_desc("deviation from the table [deg]")
        .draw()
        .map_err(plot_error(path))?;
    for (axis, (name, colour)) in [("yaw", RED), ("pitch", GREEN), ("roll", BLUE)]
        .into_iter()
        .enumerate()
    {
        let points: Vec<(f64, f64)> = variant
            .positions
            .iter()
            .enumerate()
            .map(|(k, p)| ((k + 1) as f64, p.deviation_deg[axis]))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
            .map_err(plot_error(path))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 3, colour.filled())),
            )
            .map_err(plot_error(path))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error(path))?;
    Ok(())
}
