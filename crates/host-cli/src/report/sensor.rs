//! The sensor calibration's and verification's figures:
//!
//! - `spot_residuals`: the spot residual vectors over the image, drawn ×[`SPOT_EXAGGERATION`]
//!   with a scale arrow, rejected positions marked;
//! - `residuals_per_position`: |spot residual| per imaging position with its RMS and the RMS the
//!   stated noise explains; rejected and skipped positions marked;
//! - `inclinometer_residuals`: the η and μ residuals per inclinometer position with their RMS
//!   and the stated σ;
//! - `fig7_calibrated`, `fig8_ideal_fitted_link`, `fig8_ideal_nominal_link`: yaw, pitch and
//!   roll deviations per verification position, one panel each, with this run's mean |dev|
//!   and, where the figure reproduces one of [G]'s, the paper's.

use plotters::coord::Shift;
use plotters::coord::types::{RangedCoordf64, RangedCoordi32};
use plotters::prelude::*;

use tscal_calibration::calibrate::SpotResidual;
use tscal_calibration::report::VerificationVariant;
use tscal_calibration::run::PositionId;

use super::figure::{
    Drawn as _, Figure, LABEL_PX, Mark, TICK_PX, arrow, frame, index_label, legend_row,
    padded_range, palette, value_labels,
};

/// How many times the spot residual vectors are drawn longer than they are: fixed, so that two
/// reports compare by eye (0.25 px, about the paper's RMS, is drawn 50 image px long).
pub const SPOT_EXAGGERATION: f64 = 200.0;

/// The length of the spot figure's scale arrow, px of residual.
const SCALE_ARROW_PX: f64 = 0.5;

/// The spot residuals the figures show.
#[derive(Debug, Clone, Copy)]
pub struct SpotResiduals<'a> {
    /// Every imaging position's residual, rejected ones marked.
    pub residuals: &'a [SpotResidual],
    /// RMS over the accepted positions, px.
    pub rms_px: f64,
    /// The RMS the stated spot σ explains, px.
    pub expected_rms_px: f64,
    /// Imaging positions skipped because the camera saw no spot.
    pub no_spot: &'a [PositionId],
    /// The image's width and height, px.
    pub image_px: (f64, f64),
}

/// The imaging positions of `loaded` skipped because the camera saw no spot.
pub fn no_spot(loaded: &tscal_calibration::dataset::LoadedRun) -> Vec<PositionId> {
    loaded
        .skipped_in(tscal_calibration::run::Sweep::Imaging)
        .iter()
        .filter(|s| s.reason == tscal_calibration::dataset::SkipReason::NoSpot)
        .map(|s| s.id)
        .collect()
}

/// One inclinometer position's residual, measured − modelled, degrees.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct InclinometerResidual {
    /// The position.
    pub id: PositionId,
    /// η residual, degrees.
    pub eta_deg: f64,
    /// μ residual, degrees.
    pub mu_deg: f64,
}

/// The inclinometer residuals the figure shows.
#[derive(Debug, Clone, Copy)]
pub struct InclinometerResiduals<'a> {
    /// Every inclinometer position's residual.
    pub residuals: &'a [InclinometerResidual],
    /// RMS over both axes, degrees.
    pub rms_axis_deg: f64,
    /// The stated σ of one reading, degrees.
    pub sigma_deg: f64,
}

/// The figure of the spot residual vectors over the image.
#[derive(Debug, Clone, Copy)]
pub struct SpotResidualFigure<'a>(pub SpotResiduals<'a>);

/// The figure of |spot residual| per imaging position.
#[derive(Debug, Clone, Copy)]
pub struct PerPositionFigure<'a>(pub SpotResiduals<'a>);

/// The figure of the inclinometer residuals per position.
#[derive(Debug, Clone, Copy)]
pub struct InclinometerFigure<'a>(pub InclinometerResiduals<'a>);

/// One verification variant's deviations per position, as [G] Figs. 7–8.
#[derive(Debug, Clone, Copy)]
pub struct DeviationFigure<'a> {
    /// File stem.
    pub name: &'static str,
    /// The variant.
    pub variant: &'a VerificationVariant,
    /// The paper's mean |dev| (yaw, pitch, roll), degrees, and the figure it is from, where this
    /// variant reproduces one.
    pub paper: Option<(&'static str, [f64; 3])>,
}

/// [G] §4: the calibrated mean |dev| of Fig. 7 (yaw, pitch, roll), degrees.
pub const PAPER_FIG7_MEAN_ABS_DEG: [f64; 3] = [0.0066, 0.0018, 0.0023];
/// [G] §4: the uncalibrated mean |dev| of Fig. 8 (yaw, pitch, roll), degrees.
pub const PAPER_FIG8_MEAN_ABS_DEG: [f64; 3] = [0.0193, 0.0119, 0.0163];

impl Figure for SpotResidualFigure<'_> {
    fn name(&self) -> String {
        "spot_residuals".to_owned()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 890)
    }
    fn caption(&self) -> String {
        format!(
            "Spot residual vectors (measured − model) over the image, drawn ×{SPOT_EXAGGERATION:.0}; RMS {:.4} px over the accepted positions.",
            self.0.rms_px
        )
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let report = self.0;
        let (strip, area) = frame(
            root,
            &format!(
                "Spot residuals (measured − model), drawn ×{SPOT_EXAGGERATION:.0}: RMS {:.4} px",
                report.rms_px
            ),
        )?;
        let mut chart = ChartBuilder::on(&area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..report.image_px.0, report.image_px.1..0.0)
            .drawn()?;
        let pixels = value_labels(report.image_px.0);
        chart
            .configure_mesh()
            .x_desc("u [px]")
            .y_desc("v [px]")
            .x_label_formatter(&pixels)
            .y_label_formatter(&pixels)
            .label_style(("sans-serif", TICK_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .draw()
            .drawn()?;
        let clipped = SCALE_ARROW_PX * SPOT_EXAGGERATION;
        for r in report.residuals {
            let (du, dv) = if r.rejected {
                // A gross error would leave the image: its direction at the scale arrow's length.
                let n = r.norm_px().max(f64::MIN_POSITIVE);
                (r.du_px / n * clipped, r.dv_px / n * clipped)
            } else {
                (r.du_px * SPOT_EXAGGERATION, r.dv_px * SPOT_EXAGGERATION)
            };
            let colour = if r.rejected {
                palette::VERMILLION
            } else {
                palette::BLUE
            };
            let from = chart.backend_coord(&(r.u_px, r.v_px));
            let to = chart.backend_coord(&(r.u_px + du, r.v_px + dv));
            arrow(root, from, to, colour, 7)?;
            if r.rejected {
                chart
                    .draw_series([Cross::new((r.u_px, r.v_px), 6, colour.stroke_width(3))])
                    .drawn()?;
            }
        }
        let (x_pixels, _) = chart.plotting_area().get_pixel_range();
        let px_per_image_px = f64::from(x_pixels.end - x_pixels.start) / report.image_px.0;
        let arrow_px = (clipped * px_per_image_px).round() as i32;
        let mut legend = vec![
            (
                Mark::Arrow(palette::BLACK, arrow_px),
                format!("scale: {SCALE_ARROW_PX} px"),
            ),
            (Mark::Dot(palette::BLUE), "accepted".to_owned()),
        ];
        legend.push((
            Mark::Cross(palette::VERMILLION),
            format!(
                "rejected, gross error ({}): direction only, drawn {SCALE_ARROW_PX} px",
                report.residuals.iter().filter(|r| r.rejected).count()
            ),
        ));
        legend_row(&strip, &legend)
    }
}

/// The highest value an index plot shows, and the values above it.
fn top_of(accepted: impl Iterator<Item = f64>, reference: f64) -> f64 {
    accepted
        .fold(reference * 1.5, |top, v| top.max(v * 1.15))
        .max(1e-9)
}

impl Figure for PerPositionFigure<'_> {
    fn name(&self) -> String {
        "residuals_per_position".to_owned()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 560)
    }
    fn caption(&self) -> String {
        "|spot residual| per imaging position, with the RMS of the accepted positions and the RMS the stated spot σ explains.".to_owned()
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let report = self.0;
        let (strip, area) = frame(root, "Spot residual per imaging position")?;
        let n = report
            .residuals
            .iter()
            .map(|r| r.id.index)
            .chain(report.no_spot.iter().map(|p| p.index))
            .max()
            .map_or(1, |m| m as i32 + 1);
        let top = top_of(
            report
                .residuals
                .iter()
                .filter(|r| !r.rejected)
                .map(SpotResidual::norm_px),
            report.expected_rms_px.max(report.rms_px),
        );
        let mut chart = ChartBuilder::on(&area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d(-1..n, 0.0..top)
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc("imaging position (index in the sweep)")
            .y_desc("|residual| [px]")
            .x_label_formatter(&index_label)
            .y_label_formatter(&value_labels(top))
            .label_style(("sans-serif", TICK_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .draw()
            .drawn()?;
        let x = |r: &SpotResidual| r.id.index as i32;
        chart
            .draw_series(
                report
                    .residuals
                    .iter()
                    .filter(|r| !r.rejected)
                    .map(|r| Circle::new((x(r), r.norm_px()), 3, palette::BLUE.filled())),
            )
            .drawn()?;
        for r in report.residuals.iter().filter(|r| r.rejected) {
            let shown = r.norm_px().min(top * 0.95);
            chart
                .draw_series([TriangleMarker::new(
                    (x(r), shown),
                    7,
                    palette::VERMILLION.filled(),
                )])
                .drawn()?;
            if r.norm_px() > shown {
                chart
                    .draw_series([Text::new(
                        format!("{:.2} px", r.norm_px()),
                        (x(r) + 1, shown),
                        ("sans-serif", TICK_PX)
                            .into_font()
                            .color(&palette::VERMILLION),
                    )])
                    .drawn()?;
            }
        }
        for p in report.no_spot {
            let c = chart.backend_coord(&(p.index as i32, 0.0));
            root.draw(&Rectangle::new(
                [(c.0 - 5, c.1 - 10), (c.0 + 5, c.1)],
                palette::ORANGE.stroke_width(2),
            ))
            .drawn()?;
        }
        horizontal(&mut chart, -1..n, report.rms_px, palette::BLACK, false)?;
        horizontal(
            &mut chart,
            -1..n,
            report.expected_rms_px,
            palette::GREY,
            true,
        )?;
        let mut legend = vec![
            (Mark::Dot(palette::BLUE), "accepted".to_owned()),
            (
                Mark::Line(palette::BLACK),
                format!("RMS {:.4} px", report.rms_px),
            ),
            (
                Mark::Dashed(palette::GREY),
                format!("stated σ explains {:.4} px", report.expected_rms_px),
            ),
        ];
        // Always listed, with their counts, so that "none" is stated rather than implied.
        legend.push((
            Mark::Triangle(palette::VERMILLION),
            format!(
                "rejected, gross error: {}",
                report.residuals.iter().filter(|r| r.rejected).count()
            ),
        ));
        legend.push((
            Mark::Square(palette::ORANGE),
            format!("skipped, no spot: {}", report.no_spot.len()),
        ));
        legend_row(&strip, &legend)
    }
}

/// A horizontal line at `y` across `xs`, solid or dashed.
fn horizontal<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordi32, RangedCoordf64>>,
    xs: std::ops::Range<i32>,
    y: f64,
    colour: RGBColor,
    dashed: bool,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let points = [(xs.start, y), (xs.end, y)];
    if dashed {
        chart
            .draw_series(DashedLineSeries::new(points, 10, 6, colour.stroke_width(2)))
            .drawn()?;
    } else {
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))
            .drawn()?;
    }
    Ok(())
}

impl Figure for InclinometerFigure<'_> {
    fn name(&self) -> String {
        "inclinometer_residuals".to_owned()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 560)
    }
    fn caption(&self) -> String {
        format!(
            "Inclinometer residuals (measured − model) η and μ per inclinometer position; RMS per axis {:.5}°, stated σ {:.5}°.",
            self.0.rms_axis_deg, self.0.sigma_deg
        )
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let report = self.0;
        let (strip, area) = frame(root, "Inclinometer residual per position")?;
        let n = report
            .residuals
            .iter()
            .map(|r| r.id.index as i32 + 1)
            .max()
            .unwrap_or(1);
        let top = top_of(
            report
                .residuals
                .iter()
                .flat_map(|r| [r.eta_deg.abs(), r.mu_deg.abs()]),
            report.sigma_deg.max(report.rms_axis_deg),
        );
        let mut chart = ChartBuilder::on(&area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(95)
            .build_cartesian_2d(-1..n, -top..top)
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc("inclinometer position (index in the sweep)")
            .y_desc("residual [deg]")
            .x_label_formatter(&index_label)
            .y_label_formatter(&value_labels(2.0 * top))
            .label_style(("sans-serif", TICK_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .draw()
            .drawn()?;
        chart
            .draw_series(
                report.residuals.iter().map(|r| {
                    Circle::new((r.id.index as i32, r.eta_deg), 4, palette::BLUE.filled())
                }),
            )
            .drawn()?;
        chart
            .draw_series(report.residuals.iter().map(|r| {
                TriangleMarker::new((r.id.index as i32, r.mu_deg), 6, palette::ORANGE.filled())
            }))
            .drawn()?;
        for sign in [-1.0, 1.0] {
            horizontal(
                &mut chart,
                -1..n,
                sign * report.rms_axis_deg,
                palette::BLACK,
                false,
            )?;
            horizontal(
                &mut chart,
                -1..n,
                sign * report.sigma_deg,
                palette::GREY,
                true,
            )?;
        }
        legend_row(
            &strip,
            &[
                (Mark::Dot(palette::BLUE), "η".to_owned()),
                (Mark::Triangle(palette::ORANGE), "μ".to_owned()),
                (
                    Mark::Line(palette::BLACK),
                    format!("± RMS per axis {:.5}°", report.rms_axis_deg),
                ),
                (
                    Mark::Dashed(palette::GREY),
                    format!("± stated σ {:.5}°", report.sigma_deg),
                ),
            ],
        )
    }
}

impl Figure for DeviationFigure<'_> {
    fn name(&self) -> String {
        self.name.to_owned()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 960)
    }
    fn caption(&self) -> String {
        let v = self.variant;
        let mut text = format!(
            "Yaw, pitch and roll deviation from the table per verification position, {}: {}. Mean |dev| {:.4}°, {:.4}°, {:.4}°",
            v.label, v.description, v.yaw.mean_abs_deg, v.pitch.mean_abs_deg, v.roll.mean_abs_deg
        );
        if let Some((figure, paper)) = self.paper {
            text.push_str(&format!(
                " (the paper's {figure}: {:.4}°, {:.4}°, {:.4}°)",
                paper[0], paper[1], paper[2]
            ));
        }
        text.push('.');
        text
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let v = self.variant;
        let heading = match self.paper {
            Some((figure, _)) => {
                format!("{}: deviation from the table (cf. [G] {figure})", v.label)
            }
            None => format!("{}: deviation from the table", v.label),
        };
        let (strip, area) = frame(root, &heading)?;
        let mut legend = vec![
            (Mark::Dot(palette::BLUE), "this run".to_owned()),
            (
                Mark::Line(palette::ORANGE),
                "± this run's mean |dev|".to_owned(),
            ),
        ];
        if let Some((figure, _)) = self.paper {
            legend.push((
                Mark::Dashed(palette::BLACK),
                format!("± the paper's mean |dev| ({figure})"),
            ));
        }
        legend_row(&strip, &legend)?;
        let n = v.positions.len() as i32;
        let panels = area.split_evenly((3, 1));
        let stats = [v.yaw, v.pitch, v.roll];
        for (axis, (panel, name)) in panels.iter().zip(["yaw", "pitch", "roll"]).enumerate() {
            let values: Vec<f64> = v.positions.iter().map(|p| p.deviation_deg[axis]).collect();
            let paper = self.paper.map(|(_, p)| p[axis]);
            let mean = stats[axis].mean_abs_deg;
            let half = padded_range(
                values.iter().map(|d| d.abs()).chain([mean]).chain(paper),
                0.15,
            )
            .end
            .max(1e-9);
            let mut caption = format!(
                "{name}: mean |dev| {mean:.4}°, max {:.4}°",
                stats[axis].max_abs_deg
            );
            if let Some(p) = paper {
                caption.push_str(&format!(" (paper mean |dev| {p:.4}°)"));
            }
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, ("sans-serif", LABEL_PX))
                .margin(10)
                .x_label_area_size(if axis == 2 { 50 } else { 30 })
                .y_label_area_size(95)
                .build_cartesian_2d(0..n + 1, -half..half)
                .drawn()?;
            let labels = value_labels(2.0 * half);
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(format!("{name} [deg]"))
                .x_label_formatter(&index_label)
                .y_label_formatter(&labels)
                .label_style(("sans-serif", TICK_PX))
                .axis_desc_style(("sans-serif", LABEL_PX));
            if axis == 2 {
                mesh.x_desc("verification position");
            }
            mesh.draw().drawn()?;
            let points: Vec<(i32, f64)> = values
                .iter()
                .enumerate()
                .map(|(k, d)| (k as i32 + 1, *d))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    points.clone(),
                    palette::SKY.stroke_width(1),
                ))
                .drawn()?;
            chart
                .draw_series(
                    points
                        .into_iter()
                        .map(|p| Circle::new(p, 4, palette::BLUE.filled())),
                )
                .drawn()?;
            for sign in [-1.0, 1.0] {
                horizontal(&mut chart, 0..n + 1, sign * mean, palette::ORANGE, false)?;
                if let Some(p) = paper {
                    horizontal(&mut chart, 0..n + 1, sign * p, palette::BLACK, true)?;
                }
            }
        }
        Ok(())
    }
}
