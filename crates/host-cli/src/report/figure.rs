//! What every figure shares: drawing once for SVG and once for PNG, the bundled font, the
//! colour-blind-safe palette, legends in a strip outside the data, and index axes with integer
//! ticks.
//!
//! The PNG is drawn through a wrapper of the bitmap backend that places each glyph at its own
//! left side bearing: plotters 0.3.7's `ab_glyph` text drops it, so narrow digits ("1") leave
//! gaps ("0.001 8°").

use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _, point};
use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

/// Text sizes, px, chosen to read at 100 % zoom on a figure about 1000 px wide.
pub const TITLE_PX: u32 = 26;
/// Axis descriptions and panel titles, px.
pub const LABEL_PX: u32 = 21;
/// Tick labels and legends, px.
pub const TICK_PX: u32 = 19;

/// The Okabe–Ito palette (Okabe & Ito 2008), distinguishable with every common colour-vision
/// deficiency.
pub mod palette {
    use plotters::style::RGBColor;
    /// Blue.
    pub const BLUE: RGBColor = RGBColor(0, 114, 178);
    /// Orange.
    pub const ORANGE: RGBColor = RGBColor(230, 159, 0);
    /// Bluish green.
    pub const GREEN: RGBColor = RGBColor(0, 158, 115);
    /// Vermillion.
    pub const VERMILLION: RGBColor = RGBColor(213, 94, 0);
    /// Reddish purple.
    pub const PURPLE: RGBColor = RGBColor(204, 121, 167);
    /// Sky blue.
    pub const SKY: RGBColor = RGBColor(86, 180, 233);
    /// Grey for reference lines (not one of the eight, but neutral for every reader).
    pub const GREY: RGBColor = RGBColor(110, 110, 110);
    /// Black.
    pub const BLACK: RGBColor = RGBColor(0, 0, 0);
}

/// One drawn figure, in both formats.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// File stem (`spot_residuals`).
    pub name: String,
    /// Its size, px.
    pub size: (u32, u32),
    /// What it shows, one sentence (the HTML caption and `alt` text).
    pub caption: String,
    /// The SVG document.
    pub svg: String,
    /// The PNG file (RGB, 8 bits).
    pub png: Vec<u8>,
}

/// A figure that draws on any plotters backend.
pub trait Figure {
    /// File stem of the figure.
    fn name(&self) -> String;
    /// Its size, px.
    fn size(&self) -> (u32, u32);
    /// One sentence on what it shows.
    fn caption(&self) -> String;
    /// Draws it on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// Turns a plotters error into an `anyhow` one.
pub trait Drawn<T> {
    /// The result, with plotters' error as an `anyhow::Error`.
    fn drawn(self) -> anyhow::Result<T>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Drawn<T>
    for Result<T, DrawingAreaErrorKind<E>>
{
    fn drawn(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::anyhow!("{e}"))
    }
}

/// Draws `figure` as SVG and as PNG, in memory.
pub fn render<F: Figure>(figure: &F) -> anyhow::Result<Rendered> {
    register_fonts()?;
    let (width, height) = figure.size();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        figure
            .draw(&root)
            .with_context(|| format!("drawing {}.svg", figure.name()))?;
        root.present().drawn()?;
    }
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let backend = GlyphBackend {
            inner: BitMapBackend::with_buffer(&mut pixels, (width, height)),
            font: noto_sans()?,
        };
        let root = backend.into_drawing_area();
        figure
            .draw(&root)
            .with_context(|| format!("drawing {}.png", figure.name()))?;
        root.present().drawn()?;
    }
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut writer| writer.write_image_data(&pixels))
        .with_context(|| format!("encoding {}.png", figure.name()))?;
    Ok(Rendered {
        name: figure.name(),
        size: (width, height),
        caption: figure.caption(),
        svg,
        png,
    })
}

/// Makes Noto Sans the figures' "sans-serif", regular and bold (once per process).
fn register_fonts() -> anyhow::Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, notosans::REGULAR_TTF)
            .is_ok()
            && plotters::style::register_font("sans-serif", FontStyle::Bold, notosans::BOLD_TTF)
                .is_ok()
    });
    anyhow::ensure!(ok, "the bundled Noto Sans font could not be loaded");
    Ok(())
}

fn noto_sans() -> anyhow::Result<FontRef<'static>> {
    FontRef::try_from_slice(notosans::REGULAR_TTF)
        .context("the bundled Noto Sans font could not be parsed")
}

/// The bitmap backend with text drawn glyph by glyph at each glyph's own bounds (see the
/// module's doc); everything else is the bitmap backend's.
struct GlyphBackend<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl DrawingBackend for GlyphBackend<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: plotters_backend::BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    /// The text's box and anchor as plotters lays them out; each glyph at its pixel bounds.
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let size = style.size() as f32;
        let scale = PxScale::from(size);
        let font = self.font.as_scaled(scale);
        // The baseline sits at the ascent (scaled to plotters' box height of size / 1.24).
        let baseline = font.ascent() / 1.24 * 1.07;
        let mut coverage: Vec<(i32, i32, f32)> = Vec::new();
        let mut caret = 0.0f32;
        let mut previous = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = previous {
                caret += font.kern(p, id);
            }
            previous = Some(id);
            let glyph = id.with_scale_and_position(scale, point(caret, baseline));
            if let Some(outlined) = self.font.outline_glyph(glyph) {
                let bounds = outlined.px_bounds();
                let (x0, y0) = (bounds.min.x as i32, bounds.min.y as i32);
                outlined.draw(|x, y, c| coverage.push((x0 + x as i32, y0 + y as i32, c)));
            }
            caret += font.h_advance(id);
        }
        let transform = style.transform();
        let (w, h) = self.get_size();
        for (x, y, c) in coverage {
            let (x, y) = transform.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                self.inner.draw_pixel(
                    (x, y),
                    BackendColor {
                        alpha: color.alpha * f64::from(c.min(1.0)),
                        rgb: color.rgb,
                    },
                )?;
            }
        }
        Ok(())
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (iw, ih): (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, (iw, ih), src)
    }
}

/// How a legend entry is marked.
#[derive(Debug, Clone, Copy)]
pub enum Mark {
    /// A filled circle.
    Dot(RGBColor),
    /// A filled triangle pointing up.
    Triangle(RGBColor),
    /// A cross.
    Cross(RGBColor),
    /// An open square.
    Square(RGBColor),
    /// A filled square (a bar of a bar chart).
    Block(RGBColor),
    /// A solid line.
    Line(RGBColor),
    /// A dashed line.
    Dashed(RGBColor),
    /// An arrow of this many px (a scale arrow).
    Arrow(RGBColor, i32),
}

/// Draws `items` in a row across `area` (a strip outside the data), left to right.
pub fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[(Mark, String)],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (_, height) = area.dim_in_pixel();
    let y = height as i32 / 2;
    let font = ("sans-serif", TICK_PX)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut x = 10;
    for (mark, label) in items {
        let width = draw_mark(area, *mark, (x, y))?;
        x += width + 8;
        area.draw(&Text::new(label.clone(), (x, y), font.clone()))
            .drawn()?;
        let (text_width, _) = area.estimate_text_size(label, &font).drawn()?;
        x += text_width as i32 + 28;
    }
    Ok(())
}

/// Draws a legend mark with its left end at `at`; returns its width, px.
fn draw_mark<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    mark: Mark,
    (x, y): (i32, i32),
) -> anyhow::Result<i32>
where
    DB::ErrorType: 'static,
{
    match mark {
        Mark::Dot(c) => area.draw(&Circle::new((x + 6, y), 5, c.filled())).drawn()?,
        Mark::Triangle(c) => area
            .draw(&TriangleMarker::new((x + 6, y), 7, c.filled()))
            .drawn()?,
        Mark::Cross(c) => area
            .draw(&Cross::new((x + 6, y), 6, c.stroke_width(3)))
            .drawn()?,
        Mark::Square(c) => area
            .draw(&Rectangle::new(
                [(x, y - 6), (x + 12, y + 6)],
                c.stroke_width(2),
            ))
            .drawn()?,
        Mark::Block(c) => area
            .draw(&Rectangle::new([(x, y - 7), (x + 12, y + 7)], c.filled()))
            .drawn()?,
        Mark::Line(c) => {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 34, y)],
                c.stroke_width(3),
            ))
            .drawn()?;
            return Ok(34);
        }
        Mark::Dashed(c) => {
            for k in 0..3 {
                area.draw(&PathElement::new(
                    vec![(x + 13 * k, y), (x + 13 * k + 8, y)],
                    c.stroke_width(3),
                ))
                .drawn()?;
            }
            return Ok(34);
        }
        Mark::Arrow(c, length) => {
            arrow(area, (x, y), (x + length, y), c, 10)?;
            return Ok(length);
        }
    }
    Ok(12)
}

/// An arrow from `from` to `to` on a pixel area, head `head` px long.
pub fn arrow<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    from: (i32, i32),
    to: (i32, i32),
    colour: RGBColor,
    head: i32,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    area.draw(&PathElement::new(vec![from, to], colour.stroke_width(2)))
        .drawn()?;
    let (dx, dy) = (f64::from(to.0 - from.0), f64::from(to.1 - from.1));
    let n = dx.hypot(dy);
    if n > 0.0 {
        let (ux, uy) = (dx / n, dy / n);
        let h = f64::from(head);
        let wing = |s: f64| {
            (
                to.0 - (h * ux - s * 0.5 * h * uy).round() as i32,
                to.1 - (h * uy + s * 0.5 * h * ux).round() as i32,
            )
        };
        area.draw(&Polygon::new(
            vec![to, wing(1.0), wing(-1.0)],
            colour.filled(),
        ))
        .drawn()?;
    }
    Ok(())
}

/// The figure's title across the top strip `area`.
pub fn title<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (width, height) = area.dim_in_pixel();
    let font = ("sans-serif", TITLE_PX, FontStyle::Bold)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        text.to_owned(),
        (width as i32 / 2, height as i32 / 2),
        font,
    ))
    .drawn()
}

/// Fills `root` white, writes `heading` across its top, and splits the rest into a legend
/// strip (for [`legend_row`]) and the chart's area below it.
pub fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    heading: &str,
) -> anyhow::Result<(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>)>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).drawn()?;
    let (top, rest) = root.split_vertically(46);
    title(&top, heading)?;
    Ok(rest.split_vertically(36))
}

/// Tick labels for a value axis spanning `span`: as many decimals as ticks about an eighth of
/// the span apart need, and "0" rather than "-0.000".
pub fn value_labels(span: f64) -> impl Fn(&f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        ((-(span / 8.0).log10()).ceil().max(0.0) as usize).min(9)
    } else {
        1
    };
    move |v: &f64| {
        let text = format!("{v:.decimals$}");
        if text
            .trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            "0".to_owned()
        } else {
            text
        }
    }
}

/// A tick label for an index axis: the integer, or nothing between integers.
pub fn index_label(x: &i32) -> String {
    x.to_string()
}

/// An axis range around `values` with `margin` (a fraction of the span) on each side, never
/// empty.
pub fn padded_range(values: impl IntoIterator<Item = f64>, margin: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return -1.0..1.0;
    }
    let span = (hi - lo).max(hi.abs().max(lo.abs()) * 1e-3).max(1e-12);
    (lo - margin * span)..(hi + margin * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_labels_have_the_decimals_their_span_needs() {
        let deg = value_labels(0.016);
        assert_eq!(deg(&0.004), "0.004");
        assert_eq!(deg(&-1e-18), "0");
        let px = value_labels(1280.0);
        assert_eq!(px(&200.0), "200");
    }

    #[test]
    fn a_padded_range_holds_its_values_and_is_never_empty() {
        let r = padded_range([1.0, 3.0], 0.1);
        assert!(r.start < 1.0 && r.end > 3.0, "{r:?}");
        let one = padded_range([2.0], 0.1);
        assert!(one.start < 2.0 && one.end > 2.0, "{one:?}");
        let none = padded_range([f64::NAN], 0.1);
        assert!(none.start < none.end);
    }

    /// The PNG's text is drawn at each glyph's bounds: the ink of "1" starts at its left side
    /// bearing, and that of "8" in "18" one advance of "1" further (plotters' own text starts
    /// every glyph's ink at the caret, which leaves the gaps of "0.001 8").
    #[test]
    fn digits_are_drawn_at_their_bearings() {
        struct Digits(&'static str);
        impl Figure for Digits {
            fn name(&self) -> String {
                "digits".to_owned()
            }
            fn size(&self) -> (u32, u32) {
                (300, 120)
            }
            fn caption(&self) -> String {
                String::new()
            }
            fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
            where
                DB::ErrorType: 'static,
            {
                root.fill(&WHITE).drawn()?;
                root.draw(&Text::new(self.0, (ORIGIN, 10), ("sans-serif", SIZE)))
                    .drawn()
            }
        }
        const ORIGIN: i32 = 20;
        const SIZE: u32 = 80;
        // The starts of the inked column runs, left to right.
        let ink_starts = |text| {
            let png = render(&Digits(text)).expect("drawn").png;
            let mut reader = png::Decoder::new(std::io::Cursor::new(png))
                .read_info()
                .expect("PNG header");
            let mut pixels = vec![0; reader.output_buffer_size().expect("size")];
            let info = reader.next_frame(&mut pixels).expect("PNG data");
            let (w, h) = (info.width as usize, info.height as usize);
            let inked: Vec<bool> = (0..w)
                .map(|x| (0..h).any(|y| pixels[(y * w + x) * 3] < 160))
                .collect();
            (1..w)
                .filter(|&x| inked[x] && !inked[x - 1])
                .map(|x| x as f32)
                .collect::<Vec<f32>>()
        };
        let font = noto_sans().expect("font");
        let scaled = font.as_scaled(PxScale::from(SIZE as f32));
        let bearing = |c| {
            let g = scaled
                .glyph_id(c)
                .with_scale_and_position(SIZE as f32, point(0.0, 0.0));
            font.outline_glyph(g).expect("outline").px_bounds().min.x
        };
        let one = ink_starts("1");
        let expected_one = ORIGIN as f32 + bearing('1');
        assert!(
            (one[0] - expected_one).abs() <= 1.5,
            "{one:?} vs {expected_one}"
        );
        let one_eight = ink_starts("18");
        let expected_eight =
            expected_one - bearing('1') + scaled.h_advance(scaled.glyph_id('1')) + bearing('8');
        assert!(
            (one_eight[1] - expected_eight).abs() <= 1.5,
            "{one_eight:?} vs {expected_eight}"
        );
    }
}
