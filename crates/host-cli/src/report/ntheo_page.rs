//! The N-theodolite system's one-page report: the verdict on the measurement, the figures
//! (the measuring volume with the error ellipsoids, the bar deviations per placement beside the
//! paper's), the stations' poses with σ, every point with its miss distance and ellipsoid, every
//! bar, the input files' identities and the tool's.

use nalgebra::Vector3;
use tscal_ntheo::files::{AimsData, SystemData};
use tscal_ntheo::relative::station_centre;
use tscal_ntheo::system::{MeasuredLength, MeasuredPoint};

use super::figure::{Rendered, render};
use super::html::{Page, Table, num, sci, text};
use super::ntheo::{BarDeviation, BarFigure, VolumeFigure, VolumePoint, VolumeView};
use super::{FileIdentity, Provenance};

/// One angles file measured with the system.
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// The angles.
    pub aims: &'a AimsData,
    /// Every target of the angles file, triangulated.
    pub points: &'a [MeasuredPoint],
    /// Each bar of the angles file, in its order: measured length and its 1σ.
    pub lengths: &'a [MeasuredLength],
}

impl Measurement<'_> {
    /// The bars' deviations from their nominal lengths (bars without one are left out).
    pub fn bar_deviations(&self) -> Vec<BarDeviation> {
        self.aims
            .bars
            .iter()
            .zip(self.lengths)
            .filter_map(|(bar, length)| {
                let nominal = bar.length_mm?;
                Some(BarDeviation {
                    label: self.bar_label(bar.ends),
                    deviation_mm: length.length_mm - nominal,
                    sigma_mm: length.sigma_mm,
                    paper_mm: bar.reference_mm.map(|r| r - nominal),
                })
            })
            .collect()
    }

    fn bar_label(&self, ends: [usize; 2]) -> String {
        let name = |k: usize| self.aims.targets.get(k).map_or("?", |t| t.0.as_str());
        format!("{}–{}", name(ends[0]), name(ends[1]))
    }

    /// Each bar's two measured ends, mm.
    fn bar_ends_mm(&self) -> Vec<[Vector3<f64>; 2]> {
        self.aims
            .bars
            .iter()
            .filter_map(|b| {
                let end = |k: usize| self.points.get(k).map(|p| p.intersection.point_mm);
                Some([end(b.ends[0])?, end(b.ends[1])?])
            })
            .collect()
    }

    /// A table of every bar: measured length with σ, nominal, the paper's.
    fn bar_table(&self, id: &str, caption: &str) -> Table {
        let mut table = Table::new(
            id,
            caption,
            &[
                "bar",
                "length [mm]",
                "σ [mm]",
                "nominal [mm]",
                "deviation [mm]",
                "paper [mm]",
                "paper deviation [mm]",
            ],
        );
        let optional = |v: Option<f64>| v.map_or_else(|| text("—"), |v| num(v, 3));
        for (bar, length) in self.aims.bars.iter().zip(self.lengths) {
            table.row(vec![
                text(self.bar_label(bar.ends)),
                num(length.length_mm, 3),
                num(length.sigma_mm, 3),
                optional(bar.length_mm),
                optional(bar.length_mm.map(|n| length.length_mm - n)),
                optional(bar.reference_mm),
                optional(bar.reference_mm.zip(bar.length_mm).map(|(r, n)| r - n)),
            ]);
        }
        table
    }
}

/// Everything the N-theodolite page shows.
#[derive(Debug, Clone, Copy)]
pub struct NtheoReport<'a> {
    /// Who wrote it, when.
    pub provenance: &'a Provenance,
    /// The input files (angles, system, calibration aims).
    pub files: &'a [FileIdentity],
    /// The calibrated system.
    pub system: &'a SystemData,
    /// The angles measured.
    pub measured: Measurement<'a>,
    /// The calibration's aims measured with the system, if given: its bars as the calibrated
    /// system sees them.
    pub calibration: Option<Measurement<'a>>,
}

impl super::Report for NtheoReport<'_> {
    fn figures(&self) -> anyhow::Result<Vec<Rendered>> {
        let stations: Vec<(String, Vector3<f64>)> = self
            .system
            .system
            .stations
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    s.pose.point_to_first(&station_centre(&s.station)),
                )
            })
            .collect();
        let up = self
            .system
            .system
            .stations
            .first()
            .map_or_else(Vector3::z, |s| s.station.vertical.direction.into_inner());
        let points: Vec<VolumePoint> = self
            .measured
            .points
            .iter()
            .zip(&self.measured.aims.targets)
            .map(|(p, (name, _))| VolumePoint {
                name: name.clone(),
                x_mm: p.intersection.point_mm,
                covariance_mm2: p.covariance_mm2,
            })
            .collect();
        let bars: Vec<[usize; 2]> = self.measured.aims.bars.iter().map(|b| b.ends).collect();
        let calibration_bars = self.calibration.map_or_else(Vec::new, |c| c.bar_ends_mm());
        let mut figures = vec![render(&VolumeFigure(VolumeView {
            stations: &stations,
            up,
            points: &points,
            bars: &bars,
            calibration_bars: &calibration_bars,
        }))?];
        let deviations = self.bar_deviations();
        if !deviations.is_empty() {
            figures.push(render(&BarFigure(&deviations))?);
        }
        Ok(figures)
    }

    fn html(&self, figures: &[Rendered]) -> String {
        let mut page = Page::new("N-theodolite measurement report", &self.provenance.line());
        self.verdict(&mut page);
        page.section("inputs", "Input files and stations");
        let mut items: Vec<(String, String)> = self
            .files
            .iter()
            .map(|f| ("file".to_owned(), f.line()))
            .collect();
        items.push((
            "stations".to_owned(),
            self.measured.aims.stations.join(", "),
        ));
        items.push((
            "stated angle σ".to_owned(),
            format!("{:.5}°", self.system.system.angle_sigma_rad.to_degrees()),
        ));
        page.definitions("instruments", &items);
        page.figures(figures);
        self.poses(&mut page);
        self.points_section(&mut page);
        self.bars_section(&mut page);
        if let Some(calibration) = self.calibration {
            page.section("calibration-bars", "Calibration bars");
            page.table(&calibration.bar_table(
                "calibration-bar-table",
                "The calibration's bars, measured with the calibrated system",
            ));
        }
        self.provenance.section(&mut page);
        page.finish()
    }
}

impl NtheoReport<'_> {
    /// The measured bars' deviations from their nominal lengths.
    pub fn bar_deviations(&self) -> Vec<BarDeviation> {
        self.measured.bar_deviations()
    }

    /// The verdict, from the measurement's records: the misses against the points' σ and the
    /// bars against their nominal lengths.
    fn verdict(&self, page: &mut Page) {
        page.section("verdict", "Verdict");
        let worst_miss = self
            .measured
            .points
            .iter()
            .map(|p| p.intersection.miss_mm)
            .fold(0.0, f64::max);
        let largest_sigma = self
            .measured
            .points
            .iter()
            .map(|p| p.ellipsoid.semi_axes_mm.iter().copied().fold(0.0, f64::max))
            .fold(0.0, f64::max);
        page.paragraph(&format!(
            "{} points measured; largest miss distance of the sight lines {worst_miss:.4} mm, largest 1σ semi-axis {largest_sigma:.4} mm.",
            self.measured.points.len()
        ));
        let deviations = self.bar_deviations();
        if !deviations.is_empty() {
            let worst = deviations
                .iter()
                .map(|b| b.deviation_mm.abs() / b.sigma_mm.max(f64::MIN_POSITIVE))
                .fold(0.0, f64::max);
            let largest = deviations
                .iter()
                .map(|b| b.deviation_mm.abs())
                .fold(0.0, f64::max);
            page.verdict(
                worst <= 3.0,
                &format!(
                    "Bars: largest |measured − nominal| {largest:.3} mm, {worst:.1} of its own σ (within 3σ: {}).",
                    if worst <= 3.0 { "yes" } else { "no" }
                ),
            );
        }
    }

    fn poses(&self, page: &mut Page) {
        page.section("poses", "Station poses");
        let mut table = Table::new(
            "pose-table",
            "first_from_station of every station: translation with σ (mm) and rotation σ (rad)",
            &[
                "station",
                "T x [mm]",
                "T y [mm]",
                "T z [mm]",
                "σ T x",
                "σ T y",
                "σ T z",
                "σ ω x [rad]",
                "σ ω y [rad]",
                "σ ω z [rad]",
            ],
        );
        let system = &self.system.system;
        for (k, s) in system.stations.iter().enumerate() {
            let t = s.pose.translation_mm;
            let mut cells = vec![text(s.name.clone()), num(t.x, 4), num(t.y, 4), num(t.z, 4)];
            match system.pose_covariance_block(k, k) {
                Some(c) => {
                    let sd = |i: usize| c[(i, i)].max(0.0).sqrt();
                    cells.extend([3, 4, 5].map(|i| num(sd(i), 4)));
                    cells.extend([0, 1, 2].map(|i| sci(sd(i), 2)));
                }
                None => cells.extend((0..6).map(|_| text("—"))),
            }
            table.row(cells);
        }
        page.table(&table);
    }

    fn points_section(&self, page: &mut Page) {
        page.section("points", "Points");
        let first = self
            .measured
            .aims
            .stations
            .first()
            .map_or("first", String::as_str);
        let mut table = Table::new(
            "point-table",
            &format!("Every target in {first}'s frame, with its miss distance and 1σ ellipsoid"),
            &[
                "point",
                "x [mm]",
                "y [mm]",
                "z [mm]",
                "miss [mm]",
                "σ x [mm]",
                "σ y [mm]",
                "σ z [mm]",
                "ellipsoid semi-axes [mm]",
            ],
        )
        .scrolling();
        for (p, (name, _)) in self.measured.points.iter().zip(&self.measured.aims.targets) {
            let x = p.intersection.point_mm;
            let sd = |i: usize| p.covariance_mm2[(i, i)].max(0.0).sqrt();
            let e = p.ellipsoid.semi_axes_mm;
            table.row(vec![
                text(name.clone()),
                num(x.x, 4),
                num(x.y, 4),
                num(x.z, 4),
                num(p.intersection.miss_mm, 4),
                num(sd(0), 4),
                num(sd(1), 4),
                num(sd(2), 4),
                text(format!("{:.4} × {:.4} × {:.4}", e[0], e[1], e[2])),
            ]);
        }
        page.table(&table);
    }

    fn bars_section(&self, page: &mut Page) {
        page.section("bars", "Bars");
        if self.measured.aims.bars.is_empty() {
            page.paragraph("The angles file names no bars.");
            return;
        }
        page.table(&self.measured.bar_table(
            "bar-table",
            "Every bar: measured length with σ, its nominal length and the paper's measured one",
        ));
    }
}
