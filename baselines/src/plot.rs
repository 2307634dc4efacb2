//! A small PNG chart writer for the benchmark figures: line charts (time
//! series) and overlaid histograms, laid out as a grid of panels in one image.
//!
//! Drawing goes through tiny-skia (already built for env-core) and text uses
//! the pre-rasterised Noto Sans Mono glyphs of `noto-sans-mono-bitmap`, so no
//! system font library is needed and the new dependencies cost next to no
//! build time. Axis ranges, ticks, layout and legends are done here.
//!
//! Callers pass labels with their units; nothing here knows about units.

use std::path::{Path, PathBuf};

use noto_sans_mono_bitmap::{FontWeight, RasterHeight, RasterizedChar, get_raster};
use tiny_skia::{Color, LineJoin, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash, Transform};

/// One line of a [`LineChart`]: `(x, y)` points joined in the given order.
/// A point with a NaN or infinite coordinate is skipped and breaks the line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Lines over shared axes. Series `i` is drawn in [`PALETTE`]`[i % 8]`, and
/// dashed from the ninth series on, so that series sharing a colour differ.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Overlaid histograms of value groups over shared bins, each normalised to a
/// probability density (its bars integrate to 1) and drawn as a translucent
/// filled outline, so that overlaps stay visible. NaN and infinite values
/// are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    pub title: String,
    pub x_label: String,
    /// `(legend label, values)`; group `i` is drawn in [`PALETTE`]`[i % 8]`.
    pub groups: Vec<(String, Vec<f64>)>,
    /// Number of equal-width bins spanning all groups' finite values,
    /// 1 ..= [`MAX_BINS`].
    pub bins: usize,
}

/// One panel of a figure.
#[derive(Debug, Clone, PartialEq)]
pub enum Chart {
    Line(LineChart),
    Histogram(Histogram),
}

impl From<LineChart> for Chart {
    fn from(chart: LineChart) -> Self {
        Chart::Line(chart)
    }
}

impl From<Histogram> for Chart {
    fn from(chart: Histogram) -> Self {
        Chart::Histogram(chart)
    }
}

/// Why a figure was not written. Every chart is checked before anything is
/// drawn, so an error leaves no file behind (except a failed write itself).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    #[error("no charts to plot")]
    NoCharts,
    #[error("columns = 0: a figure needs at least one column")]
    ZeroColumns,
    #[error(
        "a {width}x{height} px figure of {columns} columns and {rows} rows has \
         {panel_width}x{panel_height} px panels: each needs at least \
         {MIN_PANEL_WIDTH}x{MIN_PANEL_HEIGHT} px, and the figure at most {MAX_SIDE} px a side"
    )]
    Size {
        width: u32,
        height: u32,
        columns: usize,
        rows: usize,
        panel_width: u32,
        panel_height: u32,
    },
    #[error("chart {index} (\"{title}\") has no finite data to plot")]
    Empty { index: usize, title: String },
    #[error("chart {index} (\"{title}\"): the {axis} range of its data does not fit in f64")]
    NonFiniteRange {
        index: usize,
        title: String,
        axis: char,
    },
    #[error("histogram {index} (\"{title}\"): bins = {bins}, must be 1 ..= {MAX_BINS}")]
    Bins {
        index: usize,
        title: String,
        bins: usize,
    },
    #[error("cannot encode the PNG for {}: {message}", path.display())]
    Encode { path: PathBuf, message: String },
    /// The I/O error is the [`std::error::Error::source`], not in the message.
    #[error("cannot write {}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The Okabe–Ito colour-blind-safe palette (sRGB), in the order series and
/// groups take it. Yellow is last because it is faint on white.
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],   // blue
    [213, 94, 0],    // vermillion
    [0, 158, 115],   // bluish green
    [204, 121, 167], // reddish purple
    [230, 159, 0],   // orange
    [86, 180, 233],  // sky blue
    [0, 0, 0],       // black
    [240, 228, 66],  // yellow
];

/// The colour of series or group `i`.
fn colour(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// Largest figure side, in pixels (16k × 16k RGBA is already 1 GiB).
pub const MAX_SIDE: u32 = 16_384;
/// Smallest panel width, in pixels: room for tick labels and a plot.
pub const MIN_PANEL_WIDTH: u32 = 200;
/// Smallest panel height, in pixels.
pub const MIN_PANEL_HEIGHT: u32 = 150;
/// Most bins of a [`Histogram`].
pub const MAX_BINS: usize = 10_000;

const TEXT: [u8; 3] = [30, 30, 30];
const TICK_TEXT: [u8; 3] = [70, 70, 70];
const FRAME: [u8; 3] = [110, 110, 110];
const GRID: [u8; 3] = [225, 225, 225];
const LEGEND_FRAME: [u8; 3] = [180, 180, 180];
const WHITE: [u8; 3] = [255, 255, 255];
/// Alpha of histogram fills.
const FILL_ALPHA: u8 = 64;
const MARGIN: f32 = 10.0;
const TICK: f32 = 4.0;
/// Fraction of the data span added on each side of an axis.
const PAD: f64 = 0.04;

/// Writes `charts` as a grid of panels, `columns` wide, into one PNG of
/// `width`×`height` pixels. Panels fill rows left to right; with fewer charts
/// than `columns`, the charts share the width.
pub fn write_png(
    path: &Path,
    charts: &[Chart],
    columns: usize,
    width: u32,
    height: u32,
) -> Result<(), PlotError> {
    if charts.is_empty() {
        return Err(PlotError::NoCharts);
    }
    if columns == 0 {
        return Err(PlotError::ZeroColumns);
    }
    let columns = columns.min(charts.len());
    let rows = charts.len().div_ceil(columns);
    let panel_width = width / u32::try_from(columns).unwrap_or(u32::MAX);
    let panel_height = height / u32::try_from(rows).unwrap_or(u32::MAX);
    let size_error = || PlotError::Size {
        width,
        height,
        columns,
        rows,
        panel_width,
        panel_height,
    };
    if width > MAX_SIDE
        || height > MAX_SIDE
        || panel_width < MIN_PANEL_WIDTH
        || panel_height < MIN_PANEL_HEIGHT
    {
        return Err(size_error());
    }
    let panels = charts
        .iter()
        .enumerate()
        .map(|(index, chart)| prepare(index, chart))
        .collect::<Result<Vec<_>, _>>()?;

    let mut pixmap = Pixmap::new(width, height).ok_or_else(size_error)?;
    pixmap.fill(Color::WHITE);
    let (w, h) = (panel_width as f32, panel_height as f32);
    for (i, panel) in panels.iter().enumerate() {
        let (col, row) = ((i % columns) as f32, (i / columns) as f32);
        draw_panel(&mut pixmap, panel, Area::new(col * w, row * h, w, h));
    }
    let bytes = pixmap.encode_png().map_err(|e| PlotError::Encode {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    std::fs::write(path, bytes).map_err(|source| PlotError::Io {
        path: path.to_owned(),
        source,
    })
}

// ---------------------------------------------------------------- data ----

/// A checked chart: its axis ranges and, for a histogram, the densities.
struct Panel<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: (f64, f64),
    y: (f64, f64),
    body: Body<'a>,
}

enum Body<'a> {
    Line(&'a [Series]),
    /// Bin `k` spans `lo + k*width .. lo + (k+1)*width`; a group without
    /// finite values has no densities.
    Hist {
        lo: f64,
        width: f64,
        groups: Vec<(&'a str, Vec<f64>)>,
    },
}

fn prepare(index: usize, chart: &Chart) -> Result<Panel<'_>, PlotError> {
    let title = match chart {
        Chart::Line(c) => &c.title,
        Chart::Histogram(h) => &h.title,
    };
    let title_owned = || title.clone();
    let empty = || PlotError::Empty {
        index,
        title: title_owned(),
    };
    let too_wide = |axis| PlotError::NonFiniteRange {
        index,
        title: title_owned(),
        axis,
    };
    match chart {
        Chart::Line(c) => {
            let finite = c
                .series
                .iter()
                .flat_map(|s| &s.points)
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            let x = min_max(finite.clone().map(|p| p.0)).ok_or_else(empty)?;
            let y = min_max(finite.map(|p| p.1)).ok_or_else(empty)?;
            Ok(Panel {
                title,
                x_label: &c.x_label,
                y_label: &c.y_label,
                x: padded(widen(x)).ok_or_else(|| too_wide('x'))?,
                y: padded(widen(y)).ok_or_else(|| too_wide('y'))?,
                body: Body::Line(&c.series),
            })
        }
        Chart::Histogram(h) => {
            if h.bins == 0 || h.bins > MAX_BINS {
                let (title, bins) = (title_owned(), h.bins);
                return Err(PlotError::Bins { index, title, bins });
            }
            let all = h.groups.iter().flat_map(|g| &g.1).copied();
            let (lo, hi) = widen(min_max(all).ok_or_else(empty)?);
            let width = (hi - lo) / h.bins as f64;
            if !(width.is_finite() && width > 0.0) {
                return Err(too_wide('x'));
            }
            let groups: Vec<_> = h
                .groups
                .iter()
                .map(|(label, values)| (label.as_str(), densities(values, lo, width, h.bins)))
                .collect();
            let top = groups
                .iter()
                .flat_map(|g| &g.1)
                .fold(0.0, |m: f64, &d| m.max(d));
            // Densities start at zero, so only the top is padded.
            let y_top = top * (1.0 + 2.0 * PAD);
            if !(y_top.is_finite() && y_top > 0.0) {
                return Err(too_wide('y'));
            }
            Ok(Panel {
                title,
                x_label: &h.x_label,
                y_label: "density",
                x: padded((lo, hi)).ok_or_else(|| too_wide('x'))?,
                y: (0.0, y_top),
                body: Body::Hist { lo, width, groups },
            })
        }
    }
}

/// The smallest and largest finite values, if any.
fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Opens a zero span (or one of a few ulps, too fine for ticks) so that
/// constant data still gets an axis: by 10 % of its magnitude, or by 1
/// around zero.
fn widen((lo, hi): (f64, f64)) -> (f64, f64) {
    let scale = lo.abs().max(hi.abs());
    if hi - lo > scale * 1e-14 {
        return (lo, hi);
    }
    let d = if scale > 0.0 { scale * 0.1 } else { 1.0 };
    (lo - d, hi + d)
}

/// Adds [`PAD`] on both sides; `None` when the result leaves f64.
fn padded((lo, hi): (f64, f64)) -> Option<(f64, f64)> {
    let pad = (hi - lo) * PAD;
    let (lo, hi) = (lo - pad, hi + pad);
    let finite = lo.is_finite() && hi.is_finite() && (hi - lo).is_finite();
    (finite && hi > lo).then_some((lo, hi))
}

/// Per-bin densities of `values` (count / (n × bin width)); empty when the
/// group has no finite value.
fn densities(values: &[f64], lo: f64, width: f64, bins: usize) -> Vec<f64> {
    let mut counts = vec![0usize; bins];
    let mut n = 0usize;
    for v in values.iter().filter(|v| v.is_finite()) {
        // `as` saturates, and the top edge belongs to the last bin.
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
        n += 1;
    }
    if n == 0 {
        return Vec::new();
    }
    let norm = n as f64 * width;
    counts.iter().map(|&c| c as f64 / norm).collect()
}

// --------------------------------------------------------------- ticks ----

/// About `target` tick values at multiples of a 1, 2 or 5 × 10^k step
/// inside `lo..=hi`, with their labels.
fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, Vec<String>) {
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    // The 1-2-5 multiple nearest to `raw` on a log scale.
    let step = match raw / mag {
        f if f < 1.5 => mag,
        f if f < 3.2 => 2.0 * mag,
        f if f < 7.0 => 5.0 * mag,
        _ => 10.0 * mag,
    };
    // A hair of slack keeps ticks that rounding puts just outside.
    let slack = |q: f64| 1e-9 + q.abs() * 1e-12;
    let (lo_q, hi_q) = (lo / step, hi / step);
    let (first, last) = ((lo_q - slack(lo_q)).ceil(), (hi_q + slack(hi_q)).floor());
    let usable = step.is_finite() && step > 0.0 && first.is_finite() && last.is_finite();
    if !usable || last < first {
        return (Vec::new(), Vec::new());
    }
    // Capped: at extreme magnitudes rounding can give odd counts.
    let n = ((last - first) as usize + 1).min(50);
    let values: Vec<f64> = (0..n)
        .map(|i| (first + i as f64) * step)
        // Rounding noise such as 1e-17 (or -0) becomes a clean zero.
        .map(|v| if v.abs() < step * 1e-6 { 0.0 } else { v })
        .collect();
    let labels = tick_labels(&values, step);
    (values, labels)
}

/// Labels with as many decimals as the step needs: fixed-point for
/// magnitudes from 10^-3 to 10^6, scientific otherwise.
fn tick_labels(values: &[f64], step: f64) -> Vec<String> {
    let exp = |v: f64| (v.log10() + 1e-9).floor() as i32;
    let step_exp = exp(step);
    let max_exp = exp(values.iter().fold(0.0, |m: f64, v| m.max(v.abs())));
    if (-3..6).contains(&max_exp) && step_exp >= -10 {
        let decimals = (-step_exp).max(0) as usize;
        return values.iter().map(|v| format!("{v:.decimals$}")).collect();
    }
    let digits = (max_exp - step_exp).clamp(0, 15) as usize;
    let sci = |v: f64| match v {
        0.0 => "0".to_owned(),
        _ => format!("{v:.digits$e}"),
    };
    values.iter().map(|&v| sci(v)).collect()
}

// ---------------------------------------------------------------- text ----

/// A pre-rasterised monospace font: every glyph is `w()` × `h()` pixels.
#[derive(Clone, Copy)]
struct Font {
    weight: FontWeight,
    size: RasterHeight,
}

impl Font {
    fn w(self) -> f32 {
        noto_sans_mono_bitmap::get_raster_width(self.weight, self.size) as f32
    }

    fn h(self) -> f32 {
        self.size.val() as f32
    }

    fn width_of(self, text: &str) -> f32 {
        text.chars().count() as f32 * self.w()
    }

    /// Characters outside the built-in ranges show as U+FFFD.
    fn glyph(self, c: char) -> Option<RasterizedChar> {
        let (weight, size) = (self.weight, self.size);
        get_raster(c, weight, size).or_else(|| get_raster('\u{FFFD}', weight, size))
    }

    /// `text` cut to at most `max_px` wide, ending in "..." when cut.
    fn fit(self, text: &str, max_px: f32) -> String {
        let max = (max_px / self.w()).max(0.0) as usize;
        if text.chars().count() <= max {
            text.to_owned()
        } else if max > 3 {
            text.chars().take(max - 3).chain("...".chars()).collect()
        } else {
            text.chars().take(max).collect()
        }
    }

    /// Draws `text` with its box's top-left corner at `at`.
    fn draw(self, pixmap: &mut Pixmap, text: &str, at: (f32, f32), rgb: [u8; 3]) {
        self.blend(pixmap, text, at, rgb, false);
    }

    /// Draws `text` reading bottom to top (turned 90° anticlockwise); its
    /// box, `h()` wide and the text's width tall, has its top-left at `at`.
    fn draw_up(self, pixmap: &mut Pixmap, text: &str, at: (f32, f32), rgb: [u8; 3]) {
        self.blend(pixmap, text, at, rgb, true);
    }

    fn blend(self, pixmap: &mut Pixmap, text: &str, at: (f32, f32), rgb: [u8; 3], up: bool) {
        let (pw, ph) = (i64::from(pixmap.width()), i64::from(pixmap.height()));
        let (x0, y0) = (at.0.round() as i64, at.1.round() as i64);
        let cw = self.w() as i64;
        let len = text.chars().count() as i64 * cw;
        let src = [rgb[0], rgb[1], rgb[2], 255];
        let data = pixmap.data_mut();
        for (i, c) in text.chars().enumerate() {
            let Some(glyph) = self.glyph(c) else { continue };
            for (gy, row) in glyph.rows().enumerate() {
                for (gx, &coverage) in row.iter().enumerate() {
                    // Distance along the text, and down from the glyph top.
                    let (along, down) = (i as i64 * cw + gx as i64, gy as i64);
                    let (x, y) = if up {
                        (x0 + down, y0 + len - 1 - along)
                    } else {
                        (x0 + along, y0 + down)
                    };
                    if coverage == 0 || x < 0 || y < 0 || x >= pw || y >= ph {
                        continue;
                    }
                    // Source-over of opaque `rgb` at this coverage onto
                    // premultiplied RGBA.
                    let a = u32::from(coverage);
                    let at = ((y * pw + x) * 4) as usize;
                    for (dst, s) in data[at..at + 4].iter_mut().zip(src) {
                        let mixed = u32::from(s) * a + u32::from(*dst) * (255 - a);
                        *dst = ((mixed + 127) / 255) as u8;
                    }
                }
            }
        }
    }
}

/// Body and title fonts, larger for large panels so that they stay legible.
fn fonts(area: Area) -> (Font, Font) {
    let large = area.w >= 800.0 && area.h >= 560.0;
    let (body, title) = match large {
        true => (RasterHeight::Size20, RasterHeight::Size24),
        false => (RasterHeight::Size16, RasterHeight::Size20),
    };
    let font = |weight, size| Font { weight, size };
    (
        font(FontWeight::Regular, body),
        font(FontWeight::Bold, title),
    )
}

/// `px` of room for a text line, or none when there is no text.
fn room(text: &str, px: f32) -> f32 {
    if text.is_empty() { 0.0 } else { px }
}

// ------------------------------------------------------------- drawing ----

/// A rectangle in the figure, in pixels.
#[derive(Clone, Copy)]
struct Area {
    x: f32,
    y: f32,
    w: f32,
    h: f32,
}

impl Area {
    const fn new(x: f32, y: f32, w: f32, h: f32) -> Self {
        Area { x, y, w, h }
    }

    fn contains(&self, (x, y): (f32, f32)) -> bool {
        x >= self.x && x <= self.x + self.w && y >= self.y && y <= self.y + self.h
    }
}

/// Maps data to pixels inside the plot rectangle.
struct Frame {
    plot: Area,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn px(&self, x: f64) -> f32 {
        let right = (x - self.x.0) / (self.x.1 - self.x.0) * f64::from(self.plot.w);
        self.plot.x + right as f32
    }

    fn py(&self, y: f64) -> f32 {
        let up = (y - self.y.0) / (self.y.1 - self.y.0) * f64::from(self.plot.h);
        self.plot.y + self.plot.h - up as f32
    }
}

fn paint(rgb: [u8; 3], alpha: u8) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(rgb[0], rgb[1], rgb[2], alpha);
    paint
}

fn fill_rect(pixmap: &mut Pixmap, r: Area, rgb: [u8; 3], alpha: u8) {
    if let Some(rect) = Rect::from_xywh(r.x, r.y, r.w, r.h) {
        pixmap.fill_rect(rect, &paint(rgb, alpha), Transform::identity(), None);
    }
}

/// A 1 px outline on whole pixels, so that it stays crisp.
fn outline(pixmap: &mut Pixmap, r: Area, rgb: [u8; 3]) {
    let (x, y, w, h) = (r.x.round(), r.y.round(), r.w.round(), r.h.round());
    for side in [
        Area::new(x, y, w, 1.0),
        Area::new(x, y + h - 1.0, w, 1.0),
        Area::new(x, y, 1.0, h),
        Area::new(x + w - 1.0, y, 1.0, h),
    ] {
        fill_rect(pixmap, side, rgb, 255);
    }
}

/// Series past the palette's length are dashed, so that they differ from the
/// series sharing their colour.
fn series_stroke(i: usize) -> Stroke {
    let dash = (i >= PALETTE.len()).then(|| StrokeDash::new(vec![8.0, 4.0], 0.0));
    Stroke {
        width: 2.0,
        line_join: LineJoin::Round,
        dash: dash.flatten(),
        ..Stroke::default()
    }
}

fn polyline(points: &[(f32, f32)]) -> Option<tiny_skia::Path> {
    let mut path = PathBuilder::new();
    for (k, &(x, y)) in points.iter().enumerate() {
        match k {
            0 => path.move_to(x, y),
            _ => path.line_to(x, y),
        }
    }
    path.finish()
}

fn stroke_line(pixmap: &mut Pixmap, points: &[(f32, f32)], paint: &Paint, stroke: &Stroke) {
    if let Some(path) = polyline(points) {
        pixmap.stroke_path(&path, paint, stroke, Transform::identity(), None);
    }
}

fn draw_panel(pixmap: &mut Pixmap, panel: &Panel, area: Area) {
    let (body, bold) = fonts(area);
    let title = bold.fit(panel.title, area.w - 2.0 * MARGIN);
    let x_label = body.fit(panel.x_label, area.w - 2.0 * MARGIN);
    if !title.is_empty() {
        let x = area.x + (area.w - bold.width_of(&title)) / 2.0;
        bold.draw(pixmap, &title, (x, area.y + MARGIN), TEXT);
    }

    // Vertical layout first: the y ticks set the left margin, and with it
    // the room for the x ticks.
    let top = area.y + MARGIN + room(&title, bold.h() + 6.0);
    let x_ticks_h = TICK + 2.0 + body.h();
    let bottom = area.y + area.h - MARGIN - room(&x_label, body.h() + 4.0) - x_ticks_h;
    let (y_ticks, y_labels) = ticks(panel.y.0, panel.y.1, target(bottom - top, 2.5 * body.h()));
    let y_label = body.fit(panel.y_label, bottom - top);
    let y_ticks_w = y_labels
        .iter()
        .map(|l| body.width_of(l))
        .fold(0.0, f32::max);
    let left = area.x + MARGIN + room(&y_label, body.h() + 6.0) + y_ticks_w + TICK + 4.0;
    // Room on the right for half of the last x tick label.
    let right = area.x + area.w - MARGIN - 2.0 * body.w();
    if right - left < 20.0 || bottom - top < 20.0 {
        return; // Labels ate the panel: leave it with its title only.
    }
    let (left, top) = (left.round(), top.round());
    let plot = Area::new(left, top, (right - left).round(), (bottom - top).round());
    let frame = Frame {
        plot,
        x: panel.x,
        y: panel.y,
    };

    // Fewer x ticks until their labels no longer touch.
    let mut n = target(plot.w, 7.0 * body.w());
    let (x_ticks, x_labels) = loop {
        let (values, labels) = ticks(panel.x.0, panel.x.1, n);
        let widest = labels.iter().map(|l| body.width_of(l)).fold(0.0, f32::max);
        let gap = match values.as_slice() {
            [a, b, ..] => frame.px(*b) - frame.px(*a),
            _ => f32::INFINITY,
        };
        if widest + 2.0 * body.w() <= gap || n <= 2 {
            break (values, labels);
        }
        n -= 1;
    };

    // Grid and tick marks; a label that would overlap the previous one is
    // left out (only possible in cramped panels).
    let mut free_above = f32::INFINITY;
    for (&v, label) in y_ticks.iter().zip(&y_labels) {
        let y = frame.py(v).round();
        fill_rect(pixmap, Area::new(plot.x, y, plot.w, 1.0), GRID, 255);
        fill_rect(pixmap, Area::new(plot.x - TICK, y, TICK, 1.0), FRAME, 255);
        let x = plot.x - TICK - 3.0 - body.width_of(label);
        let y = y - body.h() / 2.0;
        if y + body.h() <= free_above {
            body.draw(pixmap, label, (x, y), TICK_TEXT);
            free_above = y;
        }
    }
    let mut free_from = f32::NEG_INFINITY;
    for (&v, label) in x_ticks.iter().zip(&x_labels) {
        let x = frame.px(v).round();
        fill_rect(pixmap, Area::new(x, plot.y, 1.0, plot.h), GRID, 255);
        fill_rect(pixmap, Area::new(x, plot.y + plot.h, 1.0, TICK), FRAME, 255);
        let x = x - body.width_of(label) / 2.0;
        if x >= free_from {
            body.draw(pixmap, label, (x, plot.y + plot.h + TICK + 1.0), TICK_TEXT);
            free_from = x + body.width_of(label) + body.w();
        }
    }
    if !x_label.is_empty() {
        let x = plot.x + (plot.w - body.width_of(&x_label)) / 2.0;
        let y = area.y + area.h - MARGIN - body.h();
        body.draw(pixmap, &x_label, (x, y), TEXT);
    }
    if !y_label.is_empty() {
        let y = plot.y + (plot.h - body.width_of(&y_label)) / 2.0;
        body.draw_up(pixmap, &y_label, (area.x + MARGIN, y), TEXT);
    }

    let legend = Legend::new(panel, body, plot);
    let mut ink = Ink::new(legend.as_ref().map(|l| l.corners));
    match &panel.body {
        Body::Line(series) => {
            for (i, s) in series.iter().enumerate() {
                draw_series(pixmap, &frame, i, s, &mut ink);
            }
        }
        Body::Hist { lo, width, groups } => {
            for (i, (_, density)) in groups.iter().enumerate() {
                let edge = |k: usize| frame.px(lo + k as f64 * width);
                draw_hist(pixmap, &frame, i, edge, density, &mut ink);
            }
        }
    }
    outline(pixmap, plot, FRAME);
    if let Some(legend) = legend {
        legend.draw(pixmap, ink.emptiest());
    }
}

/// About one tick per `spacing` pixels, 2 ..= 10.
fn target(length: f32, spacing: f32) -> usize {
    (length / spacing).clamp(2.0, 10.0) as usize
}

fn draw_series(pixmap: &mut Pixmap, frame: &Frame, i: usize, series: &Series, ink: &mut Ink) {
    // Runs of finite points become polylines; a lone point becomes a dot.
    let mut runs: Vec<Vec<(f32, f32)>> = Vec::new();
    let mut open = false;
    for &(x, y) in &series.points {
        if !(x.is_finite() && y.is_finite()) {
            open = false;
            continue;
        }
        let p = (frame.px(x), frame.py(y));
        match runs.last_mut() {
            Some(run) if open => {
                if let Some(&q) = run.last() {
                    ink.segment(q, p);
                }
                run.push(p);
            }
            _ => {
                runs.push(vec![p]);
                open = true;
            }
        }
    }
    let paint = paint(colour(i), 255);
    let stroke = series_stroke(i);
    for run in &runs {
        match run.as_slice() {
            [p] => {
                ink.segment(*p, *p);
                if let Some(dot) = PathBuilder::from_circle(p.0, p.1, 2.5) {
                    let fill = Default::default();
                    pixmap.fill_path(&dot, &paint, fill, Transform::identity(), None);
                }
            }
            points => stroke_line(pixmap, points, &paint, &stroke),
        }
    }
}

/// One group as a step outline over its bins (left edges from `edge`),
/// filled translucently.
fn draw_hist(
    pixmap: &mut Pixmap,
    frame: &Frame,
    i: usize,
    edge: impl Fn(usize) -> f32,
    density: &[f64],
    ink: &mut Ink,
) {
    if density.is_empty() {
        return;
    }
    let base = frame.py(0.0);
    let mut points = vec![(edge(0), base)];
    for (k, &d) in density.iter().enumerate() {
        let (x0, x1, y) = (edge(k), edge(k + 1), frame.py(d));
        points.extend([(x0, y), (x1, y)]);
        // The bar's top and body, for the legend placement.
        ink.segment((x0, y), (x1, y));
        ink.segment(((x0 + x1) / 2.0, y), ((x0 + x1) / 2.0, base));
    }
    points.push((edge(density.len()), base));

    let rgb = colour(i);
    // Filling closes the outline along the baseline.
    if let Some(path) = polyline(&points) {
        let (fill, identity) = (Default::default(), Transform::identity());
        pixmap.fill_path(&path, &paint(rgb, FILL_ALPHA), fill, identity, None);
    }
    let stroke = Stroke {
        width: 1.5,
        ..Stroke::default()
    };
    stroke_line(pixmap, &points, &paint(rgb, 255), &stroke);
}

/// Counts how much drawn data falls under each candidate legend position.
struct Ink {
    corners: Option<[Area; 4]>,
    hits: [usize; 4],
}

impl Ink {
    fn new(corners: Option<[Area; 4]>) -> Self {
        Ink {
            corners,
            hits: [0; 4],
        }
    }

    /// Samples the segment every few pixels.
    fn segment(&mut self, a: (f32, f32), b: (f32, f32)) {
        let Some(corners) = &self.corners else { return };
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 3.0).clamp(1.0, 256.0) as usize;
        for k in 0..=n {
            let t = k as f32 / n as f32;
            let p = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            for (hits, corner) in self.hits.iter_mut().zip(corners) {
                *hits += usize::from(corner.contains(p));
            }
        }
    }

    /// The corner covering the least data; the earliest on ties.
    fn emptiest(&self) -> usize {
        (0..4).min_by_key(|&i| self.hits[i]).unwrap_or(0)
    }
}

/// What a legend row shows beside its text.
#[derive(Clone, Copy)]
enum Swatch {
    Line(usize),
    Hist(usize),
    None,
}

/// A framed legend sized to its entries, for one of the plot's corners.
struct Legend {
    entries: Vec<(String, Swatch)>,
    font: Font,
    /// Top right, top left, bottom right, bottom left.
    corners: [Area; 4],
}

impl Legend {
    const PAD: f32 = 6.0;
    const SWATCH: f32 = 22.0;

    /// `None` when there are no labels, or no room.
    fn new(panel: &Panel, font: Font, plot: Area) -> Option<Self> {
        let mut entries: Vec<(String, Swatch)> = match &panel.body {
            Body::Line(series) => series
                .iter()
                .enumerate()
                .map(|(i, s)| (s.label.clone(), Swatch::Line(i)))
                .collect(),
            Body::Hist { groups, .. } => groups
                .iter()
                .enumerate()
                .map(|(i, g)| (g.0.to_owned(), Swatch::Hist(i)))
                .collect(),
        };
        entries.retain(|e| !e.0.is_empty());
        let row = font.h() + 2.0;
        let rows = ((plot.h - 2.0 * Self::PAD - 12.0) / row).max(0.0) as usize;
        let max_text = plot.w * 0.6 - 2.0 * Self::PAD - Self::SWATCH - 6.0;
        if entries.is_empty() || rows == 0 || max_text < 4.0 * font.w() {
            return None;
        }
        if entries.len() > rows {
            let more = entries.len() - (rows - 1);
            entries.truncate(rows - 1);
            entries.push((format!("+{more} more"), Swatch::None));
        }
        for entry in &mut entries {
            entry.0 = font.fit(&entry.0, max_text);
        }
        let text_w = entries
            .iter()
            .map(|e| font.width_of(&e.0))
            .fold(0.0, f32::max);
        let (w, h) = (
            2.0 * Self::PAD + Self::SWATCH + 6.0 + text_w,
            2.0 * Self::PAD + entries.len() as f32 * row,
        );
        let (l, r) = (plot.x + 6.0, plot.x + plot.w - 6.0 - w);
        let (t, b) = (plot.y + 6.0, plot.y + plot.h - 6.0 - h);
        let at = |x: f32, y: f32| Area::new(x.round(), y.round(), w.round(), h.round());
        Some(Legend {
            entries,
            font,
            corners: [at(r, t), at(l, t), at(r, b), at(l, b)],
        })
    }

    fn draw(&self, pixmap: &mut Pixmap, corner: usize) {
        let area = self.corners[corner.min(3)];
        let row = self.font.h() + 2.0;
        fill_rect(pixmap, area, WHITE, 225);
        outline(pixmap, area, LEGEND_FRAME);
        for (k, (text, swatch)) in self.entries.iter().enumerate() {
            let (x, y) = (area.x + Self::PAD, area.y + Self::PAD + k as f32 * row);
            let mid = (y + row / 2.0).round();
            match *swatch {
                Swatch::Line(i) => {
                    let (paint, stroke) = (paint(colour(i), 255), series_stroke(i));
                    let ends = [(x, mid), (x + Self::SWATCH, mid)];
                    stroke_line(pixmap, &ends, &paint, &stroke);
                }
                Swatch::Hist(i) => {
                    let swatch = Area::new(x, mid - 5.0, Self::SWATCH, 10.0);
                    fill_rect(pixmap, swatch, colour(i), FILL_ALPHA);
                    outline(pixmap, swatch, colour(i));
                }
                Swatch::None => {}
            }
            let text_x = x + Self::SWATCH + 6.0;
            self.font.draw(pixmap, text, (text_x, y + 1.0), TEXT);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_inside() {
        let (values, labels) = ticks(-0.13, 1.07, 5);
        assert_eq!(values.len(), 6);
        assert_eq!(labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let (_, labels) = ticks(1200.0, 8900.0, 4);
        assert_eq!(labels, ["2000", "4000", "6000", "8000"]);
        let (_, labels) = ticks(-3e-7, 3e-7, 3);
        assert_eq!(labels, ["-2e-7", "0", "2e-7"]);
        let (_, labels) = ticks(2.0e7, 3.1e7, 3);
        assert_eq!(labels, ["2.0e7", "2.5e7", "3.0e7"]);
        let (_, labels) = ticks(1.0, 1.0 + 2e-9, 2);
        assert_eq!(labels, ["1.000000000", "1.000000001", "1.000000002"]);
    }

    #[test]
    fn degenerate_ranges_do_not_break() {
        assert!(widen((3.0, 3.0)).0 < 3.0 && widen((3.0, 3.0)).1 > 3.0);
        assert_eq!(widen((0.0, 0.0)), (-1.0, 1.0));
        assert_eq!(widen((1e15, 1e15 + 50.0)), (1e15, 1e15 + 50.0));
        assert_eq!(padded((-f64::MAX, f64::MAX)), None);
        assert!(ticks(0.0, f64::MIN_POSITIVE * 1e-10, 5).0.len() <= 50);
        assert!(ticks(1e300, 1e300, 5).0.is_empty());
    }

    #[test]
    fn densities_integrate_to_one() {
        let values = [0.0, 0.1, 0.5, 0.9, 1.0, f64::NAN];
        let d = densities(&values, 0.0, 0.25, 4);
        assert_eq!(d.len(), 4);
        let area: f64 = d.iter().map(|d| d * 0.25).sum();
        assert!((area - 1.0).abs() < 1e-12, "{area}");
        assert_eq!(d[3], 2.0 / (5.0 * 0.25), "the top edge is in the last bin");
        assert!(densities(&[f64::INFINITY], 0.0, 1.0, 3).is_empty());
    }
}
