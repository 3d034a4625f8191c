//! The N-theodolite system's figures:
//!
//! - `ntheo_volume`: the measuring volume seen from above and from the side (the view of
//!   [W] Fig. 9), with the stations, the measured points, their bars, and each point's 1σ error
//!   ellipsoid projected into the view, drawn × an exaggeration chosen per dataset (see
//!   [`exaggeration`]) and printed on the plot, with a scale arrow;
//! - `ntheo_bar_deviations`: each bar's measured length − its nominal length per placement, with
//!   its 1σ, beside the paper's where the angles file carries them ([W] Table IV).

use nalgebra::{Matrix2, Matrix3, Vector3};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::figure::{
    Drawn as _, Figure, LABEL_PX, Mark, TICK_PX, frame, legend_row, padded_range, palette,
    value_labels,
};

/// How many times the error ellipsoids are drawn larger than they are: the 1-2-5 step that draws
/// the typical (median) point's largest semi-axis at most [`ELLIPSE_PX`] px long at the view's
/// scale of `mm_per_px` (the points' σ range from hundredths of a mm in [W]'s simulation to
/// tenths in its Table IV, too far apart for one fixed factor; a point far worse than the others
/// then shows as a large ellipse). It is printed in the title, and the scale arrow shows
/// a 1-2-5 step near the typical semi-axis at it.
pub fn exaggeration(typical_semi_axis_mm: f64, mm_per_px: f64) -> f64 {
    let ideal = ELLIPSE_PX * mm_per_px / typical_semi_axis_mm.max(f64::MIN_POSITIVE);
    let decade = 10f64.powf(ideal.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&e| e <= ideal)
        .unwrap_or(decade)
        .max(1.0)
}

/// The drawn length of a typical ellipsoid's largest semi-axis, px.
pub const ELLIPSE_PX: f64 = 30.0;

/// The volume figure's size, px, and its panels' plotting areas (each panel half of what the
/// title and legend strips leave, less its label areas and margins).
const VOLUME_SIZE: (u32, u32) = (1000, 1120);
const PANEL_PLOT_PX: (f64, f64) = (
    VOLUME_SIZE.0 as f64 - 95.0 - 30.0,
    (VOLUME_SIZE.1 as f64 - 46.0 - 36.0) / 2.0 - 55.0 - 30.0,
);

/// The scale arrow's length, mm of error: the 1-2-5 step nearest the typical semi-axis.
fn scale_arrow_mm(typical_semi_axis_mm: f64) -> f64 {
    let decade = 10f64.powf(typical_semi_axis_mm.max(1e-9).log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .min_by(|a, b| {
            (a - typical_semi_axis_mm)
                .abs()
                .total_cmp(&(b - typical_semi_axis_mm).abs())
        })
        .unwrap_or(decade)
}

/// A measured point with its covariance, in the first station's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumePoint {
    /// Its name.
    pub name: String,
    /// Its position, mm.
    pub x_mm: Vector3<f64>,
    /// Its covariance, mm².
    pub covariance_mm2: Matrix3<f64>,
}

/// What the volume figure shows, in the first station's frame.
#[derive(Debug, Clone, Copy)]
pub struct VolumeView<'a> {
    /// Each station's name and centre, mm.
    pub stations: &'a [(String, Vector3<f64>)],
    /// The vertical, a unit vector (the first station's vertical axis).
    pub up: Vector3<f64>,
    /// The measured points.
    pub points: &'a [VolumePoint],
    /// The bars between them (indices into `points`).
    pub bars: &'a [[usize; 2]],
    /// The calibration's bars, their ends (mm), drawn for reference.
    pub calibration_bars: &'a [[Vector3<f64>; 2]],
}

/// The figure of the measuring volume.
#[derive(Debug, Clone, Copy)]
pub struct VolumeFigure<'a>(pub VolumeView<'a>);

/// One bar's measured length against its nominal one.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BarDeviation {
    /// The bar's ends, "A–B".
    pub label: String,
    /// Measured − nominal length, mm.
    pub deviation_mm: f64,
    /// The measured length's 1σ, mm.
    pub sigma_mm: f64,
    /// The paper's measured − nominal length, mm, where the file carries it.
    pub paper_mm: Option<f64>,
}

/// The figure of the bar deviations per placement.
#[derive(Debug, Clone, Copy)]
pub struct BarFigure<'a>(pub &'a [BarDeviation]);

/// The view's horizontal axes: across (perpendicular to the line of sight to the points) and
/// depth (from the first station towards the points' centroid), both perpendicular to `up`.
fn view_axes(view: &VolumeView<'_>) -> (Vector3<f64>, Vector3<f64>) {
    let n = view.points.len().max(1) as f64;
    let centroid = view.points.iter().map(|p| p.x_mm).sum::<Vector3<f64>>() / n;
    let origin = view.stations.first().map_or(Vector3::zeros(), |s| s.1);
    let toward = centroid - origin;
    let flat = toward - view.up * view.up.dot(&toward);
    let depth = flat
        .try_normalize(1e-9)
        .or_else(|| view.up.cross(&Vector3::x()).try_normalize(1e-9))
        .unwrap_or_else(Vector3::y);
    (depth.cross(&view.up), depth)
}

/// The 1σ ellipse of `covariance` seen along the plane of `a` and `b`, as points around
/// `centre` (view coordinates), each offset × `scale`.
fn ellipse(
    covariance: &Matrix3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    centre: (f64, f64),
    scale: f64,
) -> Vec<(f64, f64)> {
    let m = Matrix2::new(
        a.dot(&(covariance * a)),
        a.dot(&(covariance * b)),
        b.dot(&(covariance * a)),
        b.dot(&(covariance * b)),
    );
    let eigen = m.symmetric_eigen();
    let (l0, l1) = (
        eigen.eigenvalues[0].max(0.0).sqrt(),
        eigen.eigenvalues[1].max(0.0).sqrt(),
    );
    let (e0, e1) = (eigen.eigenvectors.column(0), eigen.eigenvectors.column(1));
    (0..=48)
        .map(|k| {
            let t = f64::from(k) / 48.0 * std::f64::consts::TAU;
            let (c, s) = (t.cos() * l0 * scale, t.sin() * l1 * scale);
            (
                centre.0 + c * e0[0] + s * e1[0],
                centre.1 + c * e0[1] + s * e1[1],
            )
        })
        .collect()
}

impl VolumeView<'_> {
    /// The median over the points of each one's largest 1σ semi-axis, mm.
    fn typical_semi_axis_mm(&self) -> f64 {
        let mut largest: Vec<f64> = self
            .points
            .iter()
            .map(|p| {
                p.covariance_mm2
                    .symmetric_eigenvalues()
                    .max()
                    .max(0.0)
                    .sqrt()
            })
            .collect();
        largest.sort_by(f64::total_cmp);
        largest.get(largest.len() / 2).copied().unwrap_or(0.0)
    }

    /// The two panels: (vertical axis of the view, its name), the points' and stations' view
    /// coordinates, and their ranges (mm).
    fn panels(&self) -> Vec<ViewPanel> {
        let (across, depth) = view_axes(self);
        [(depth, "depth [mm]"), (self.up, "height [mm]")]
            .into_iter()
            .map(|(vertical, name)| {
                let all: Vec<(f64, f64)> = self
                    .points
                    .iter()
                    .map(|p| p.x_mm)
                    .chain(self.stations.iter().map(|s| s.1))
                    .chain(self.calibration_bars.iter().flatten().copied())
                    .map(|x| (across.dot(&x), vertical.dot(&x)))
                    .collect();
                ViewPanel {
                    across,
                    vertical,
                    name,
                    xs: padded_range(all.iter().map(|p| p.0), 0.1),
                    ys: padded_range(all.iter().map(|p| p.1), 0.15),
                }
            })
            .collect()
    }

    /// The scale, mm per px (one for both axes and both panels, so the ellipses keep their
    /// shape and the scale arrow holds for both), and the ellipsoids' exaggeration.
    pub fn scale(&self) -> (f64, f64) {
        let mm_per_px = self
            .panels()
            .iter()
            .map(|p| {
                ((p.xs.end - p.xs.start) / PANEL_PLOT_PX.0)
                    .max((p.ys.end - p.ys.start) / PANEL_PLOT_PX.1)
            })
            .fold(f64::MIN_POSITIVE, f64::max);
        (
            mm_per_px,
            exaggeration(self.typical_semi_axis_mm(), mm_per_px),
        )
    }
}

/// One panel of the volume figure.
#[derive(Debug, Clone)]
struct ViewPanel {
    /// The view's horizontal axis (across), a unit vector.
    across: Vector3<f64>,
    /// The view's vertical axis (depth or height), a unit vector.
    vertical: Vector3<f64>,
    /// The vertical axis's description.
    name: &'static str,
    /// Range across, mm.
    xs: std::ops::Range<f64>,
    /// Range of the vertical axis, mm.
    ys: std::ops::Range<f64>,
}

impl Figure for VolumeFigure<'_> {
    fn name(&self) -> String {
        "ntheo_volume".to_owned()
    }
    fn size(&self) -> (u32, u32) {
        VOLUME_SIZE
    }
    fn caption(&self) -> String {
        format!(
            "The measuring volume from above and from the side (the view of [W] Fig. 9): the stations, the {} measured points and their bars, each point's 1σ error ellipsoid projected into the view and drawn ×{:.0}.",
            self.0.points.len(),
            self.0.scale().1
        )
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let view = self.0;
        let (mm_per_px, times) = view.scale();
        let scale_mm = scale_arrow_mm(view.typical_semi_axis_mm());
        let (strip, area) = frame(
            root,
            &format!("Measuring volume: 1σ error ellipsoids drawn ×{times:.0}"),
        )?;
        let (hw, hh) = (
            mm_per_px * PANEL_PLOT_PX.0 / 2.0,
            mm_per_px * PANEL_PLOT_PX.1 / 2.0,
        );
        for (area, panel) in area.split_evenly((2, 1)).iter().zip(view.panels()) {
            let project = |x: &Vector3<f64>| (panel.across.dot(x), panel.vertical.dot(x));
            let centre = (
                (panel.xs.start + panel.xs.end) / 2.0,
                (panel.ys.start + panel.ys.end) / 2.0,
            );
            let mut chart = ChartBuilder::on(area)
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(95)
                .build_cartesian_2d(
                    (centre.0 - hw)..(centre.0 + hw),
                    (centre.1 - hh)..(centre.1 + hh),
                )
                .drawn()?;
            let millimetres = value_labels(2.0 * hw);
            chart
                .configure_mesh()
                .x_desc("across [mm]")
                .y_desc(panel.name)
                .x_label_formatter(&millimetres)
                .y_label_formatter(&millimetres)
                .label_style(("sans-serif", TICK_PX))
                .axis_desc_style(("sans-serif", LABEL_PX))
                .draw()
                .drawn()?;
            for [a, b] in view.calibration_bars {
                chart
                    .draw_series([PathElement::new(
                        vec![project(a), project(b)],
                        palette::GREY.stroke_width(3),
                    )])
                    .drawn()?;
            }
            for [a, b] in view.bars {
                if let (Some(a), Some(b)) = (view.points.get(*a), view.points.get(*b)) {
                    chart
                        .draw_series([PathElement::new(
                            vec![project(&a.x_mm), project(&b.x_mm)],
                            palette::SKY.stroke_width(2),
                        )])
                        .drawn()?;
                }
            }
            for p in view.points {
                let c = project(&p.x_mm);
                chart
                    .draw_series([PathElement::new(
                        ellipse(&p.covariance_mm2, &panel.across, &panel.vertical, c, times),
                        palette::VERMILLION.stroke_width(2),
                    )])
                    .drawn()?;
                chart
                    .draw_series([Circle::new(c, 3, palette::BLUE.filled())])
                    .drawn()?;
            }
            for (station, x) in view.stations {
                let c = project(x);
                chart
                    .draw_series([TriangleMarker::new(c, 9, palette::BLACK.filled())])
                    .drawn()?;
                chart
                    .draw_series([Text::new(
                        station.clone(),
                        (c.0 + 12.0 * mm_per_px, c.1),
                        ("sans-serif", TICK_PX),
                    )])
                    .drawn()?;
            }
        }
        let scale_px = (scale_mm * times / mm_per_px).round() as i32;
        let mut legend = vec![
            (Mark::Triangle(palette::BLACK), "station".to_owned()),
            (Mark::Dot(palette::BLUE), "measured point".to_owned()),
            (Mark::Line(palette::SKY), "bar".to_owned()),
        ];
        if !view.calibration_bars.is_empty() {
            legend.push((Mark::Line(palette::GREY), "calibration bar".to_owned()));
        }
        legend.extend([
            (Mark::Line(palette::VERMILLION), "1σ ellipsoid".to_owned()),
            (
                Mark::Arrow(palette::VERMILLION, scale_px),
                format!("scale: {scale_mm} mm of error"),
            ),
        ]);
        legend_row(&strip, &legend)
    }
}

impl Figure for BarFigure<'_> {
    fn name(&self) -> String {
        "ntheo_bar_deviations".to_owned()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 560)
    }
    fn caption(&self) -> String {
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let (s, n) = v.fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
            (s / n.max(1) as f64).sqrt()
        };
        let mut text = format!(
            "Measured − nominal length per bar placement with its 1σ; RMS {:.3} mm",
            rms(&mut self.0.iter().map(|b| b.deviation_mm))
        );
        if self.0.iter().any(|b| b.paper_mm.is_some()) {
            text.push_str(&format!(
                ", the paper's {:.3} mm ([W] Table IV)",
                rms(&mut self.0.iter().filter_map(|b| b.paper_mm))
            ));
        }
        text.push('.');
        text
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let bars = self.0;
        let (strip, area) = frame(root, "Bar length: measured − nominal, per placement")?;
        let n = bars.len() as i32;
        let half = padded_range(
            bars.iter().flat_map(|b| {
                [
                    b.deviation_mm.abs() + b.sigma_mm,
                    b.paper_mm.unwrap_or(0.0).abs(),
                ]
            }),
            0.15,
        )
        .end
        .max(1e-6);
        let mut chart = ChartBuilder::on(&area)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(95)
            .build_cartesian_2d(0..n + 1, -half..half)
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc("bar placement (its end points)")
            .y_desc("deviation [mm]")
            .y_label_formatter(&value_labels(2.0 * half))
            .x_label_formatter(&|k: &i32| {
                usize::try_from(*k - 1)
                    .ok()
                    .and_then(|k| bars.get(k))
                    .map_or_else(String::new, |b| b.label.clone())
            })
            .x_labels(n as usize + 2)
            .label_style(("sans-serif", TICK_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .draw()
            .drawn()?;
        let has_paper = bars.iter().any(|b| b.paper_mm.is_some());
        let (x_px, _) = chart.plotting_area().get_pixel_range();
        let width = ((x_px.end - x_px.start) / (n + 1) / 4).max(3);
        for (k, bar) in bars.iter().enumerate() {
            let x = k as i32 + 1;
            let (cx, zero) = chart.backend_coord(&(x, 0.0));
            let ours = chart.backend_coord(&(x, bar.deviation_mm)).1;
            let left = if has_paper {
                cx - width
            } else {
                cx - width / 2
            };
            root.draw(&Rectangle::new(
                [(left, zero), (left + width, ours)],
                palette::BLUE.filled(),
            ))
            .drawn()?;
            let (lo, hi) = (
                chart.backend_coord(&(x, bar.deviation_mm - bar.sigma_mm)).1,
                chart.backend_coord(&(x, bar.deviation_mm + bar.sigma_mm)).1,
            );
            let mid = left + width / 2;
            for path in [
                vec![(mid, lo), (mid, hi)],
                vec![(mid - 5, lo), (mid + 5, lo)],
                vec![(mid - 5, hi), (mid + 5, hi)],
            ] {
                root.draw(&PathElement::new(path, palette::BLACK.stroke_width(2)))
                    .drawn()?;
            }
            if let Some(paper) = bar.paper_mm {
                let theirs = chart.backend_coord(&(x, paper)).1;
                root.draw(&Rectangle::new(
                    [(cx, zero), (cx + width, theirs)],
                    palette::ORANGE.filled(),
                ))
                .drawn()?;
            }
        }
        chart
            .draw_series([PathElement::new(
                vec![(0, 0.0), (n + 1, 0.0)],
                palette::BLACK.stroke_width(1),
            )])
            .drawn()?;
        let mut legend = vec![
            (Mark::Block(palette::BLUE), "this run".to_owned()),
            (Mark::Line(palette::BLACK), "± 1σ".to_owned()),
        ];
        if has_paper {
            legend.push((
                Mark::Square(palette::ORANGE),
                "the paper ([W] Table IV)".to_owned(),
            ));
        }
        legend_row(&strip, &legend)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exaggeration_is_a_1_2_5_step_that_keeps_ellipsoids_small() {
        // 0.05 mm at 10 mm/px: at most 300 mm (30 px) drawn, so ×5000 (250 mm, 25 px).
        assert!((exaggeration(0.05, 10.0) - 5000.0).abs() < 1e-9);
        // 0.25 mm at 4 mm/px: at most 120 mm, so ×200 (50 mm).
        assert!((exaggeration(0.25, 4.0) - 200.0).abs() < 1e-9);
        assert!((scale_arrow_mm(0.23) - 0.2).abs() < 1e-12);
        assert!((scale_arrow_mm(0.04) - 0.05).abs() < 1e-12);
    }

    /// A covariance with σ 2 along `a` and 1 along `b` projects to an ellipse reaching 2·scale
    /// along the view's first axis and 1·scale along its second.
    #[test]
    fn an_ellipsoid_projects_to_its_marginal_ellipse() {
        let cov = Matrix3::from_diagonal(&Vector3::new(4.0, 9.0, 1.0));
        let (a, b) = (Vector3::x(), Vector3::z());
        let points = ellipse(&cov, &a, &b, (10.0, 20.0), 3.0);
        let reach =
            |f: fn(&(f64, f64)) -> f64| points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        assert!((reach(|p| p.0) - (10.0 + 6.0)).abs() < 1e-9);
        assert!((reach(|p| p.1) - (20.0 + 3.0)).abs() < 0.05);
    }
}
