//! A side-view picture of both track systems, as RGB bytes.
//!
//! The physics fills a [`Scene`] (world coordinates, metres); [`render`]
//! draws it. Keeping the two apart lets the picture be tested on scenes
//! built by hand.

/// What a wheel-like circle is, which sets its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WheelKind {
    Sprocket,
    RoadWheel,
    Idler,
    Roller,
}

/// One wheel or roller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelGlyph {
    /// Centre `[x, z]` (m).
    pub centre: [f64; 2],
    /// Running radius (m).
    pub radius: f64,
    /// What it is.
    pub kind: WheelKind,
    /// Whether the track touches it (road wheels that lose contact are marked).
    pub in_contact: bool,
}

/// One track shoe, drawn as a quadrilateral from its inner running surface to
/// its outer ground face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShoeGlyph {
    /// Rear pin `[x, z]` (m).
    pub rear_pin: [f64; 2],
    /// Front pin `[x, z]` (m).
    pub front_pin: [f64; 2],
    /// Distance from the pin line in to the running surface (m), towards the
    /// inside of the loop (the left of rear → front).
    pub inner_offset: f64,
    /// Distance from the pin line out to the ground face (m).
    pub outer_offset: f64,
    /// Tension of the joint at its front pin (N); sets its colour.
    pub tension: f64,
}

/// One track system's side view.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SideScene {
    /// Caption, e.g. "left".
    pub label: String,
    /// The hull's outline in this plane, a closed polygon (m).
    pub hull_outline: Vec<[f64; 2]>,
    /// Wheels and rollers.
    pub wheels: Vec<WheelGlyph>,
    /// Road arms and the idler arm, pivot → wheel centre (m).
    pub arms: Vec<([f64; 2], [f64; 2])>,
    /// The tensioner cylinder, hull hinge → arm hinge (m).
    pub cylinder: Option<([f64; 2], [f64; 2])>,
    /// The shoes, in loop order.
    pub shoes: Vec<ShoeGlyph>,
    /// The road surface under this track, a polyline (m).
    pub road: Vec<[f64; 2]>,
}

/// Both sides, over one window of the world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// Drawn top to bottom, each in its own panel.
    pub sides: Vec<SideScene>,
    /// World window shown in every panel: x from `x_min` to `x_max` (m).
    pub x_min: f64,
    pub x_max: f64,
    /// World window: z from `z_min` to `z_max` (m).
    pub z_min: f64,
    pub z_max: f64,
    /// Tension shown at full colour (N); 0 N is blue, this and above red.
    pub tension_full_scale: f64,
    /// Caption for the whole picture, e.g. the time and scenario.
    pub title: String,
}

/// The largest image side [`render`] accepts (px).
const MAX_SIDE: u32 = 8192;

/// Margin around the world window in each panel, as a fraction of the
/// panel's smaller side.
const MARGIN: f64 = 0.05;

const WHITE: [u8; 3] = [255, 255, 255];
const ROAD_LINE: [u8; 3] = [64, 64, 64];
const ROAD_FILL: [u8; 3] = [210, 210, 210];
const HULL_FILL: [u8; 3] = [176, 196, 222];
const HULL_LINE: [u8; 3] = [70, 90, 120];
const ARM: [u8; 3] = [40, 40, 40];
const CYLINDER: [u8; 3] = [235, 140, 20];
const SPROCKET: [u8; 3] = [20, 110, 40];
const ROAD_WHEEL: [u8; 3] = [90, 90, 90];
const IDLER: [u8; 3] = [30, 50, 140];
const ROLLER: [u8; 3] = [150, 150, 150];
const LOST_CONTACT: [u8; 3] = [220, 20, 20];
const SHOE_LINE: [u8; 3] = [30, 30, 30];
const ZERO_TENSION: [u8; 3] = [40, 80, 220];
const FULL_TENSION: [u8; 3] = [220, 40, 40];
const BAD_TENSION: [u8; 3] = [255, 0, 255];

/// An RGB image, row-major from the top-left, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// `width * height * 3` bytes: R, G, B of each pixel.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// The colour of pixel `(x, y)`, `y` counting down from the top.
    ///
    /// # Panics
    ///
    /// If `(x, y)` is outside the image or `data` is too short.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) is outside the {}×{} image",
            self.width,
            self.height
        );
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// The image as PNG file bytes (8-bit RGBA, fully opaque).
    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        let bad_data = || RenderError::ImageData {
            width: self.width,
            height: self.height,
            len: self.data.len(),
        };
        let expected = (self.width as usize)
            .checked_mul(self.height as usize)
            .and_then(|n| n.checked_mul(3));
        if expected != Some(self.data.len()) {
            return Err(bad_data());
        }
        let rgba = self
            .data
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        let size = tiny_skia::IntSize::from_wh(self.width, self.height).ok_or_else(bad_data)?;
        let pixmap = tiny_skia::Pixmap::from_vec(rgba, size).ok_or_else(bad_data)?;
        pixmap
            .encode_png()
            .map_err(|e| RenderError::Png(Box::new(e)))
    }
}

/// Why a picture could not be drawn or encoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// An image side is zero or larger than 8192 px.
    #[error("image {field} is {value} px; it must be 1..={MAX_SIDE}")]
    Size { field: &'static str, value: u32 },
    /// A window bound is NaN or infinite.
    #[error("window {field} is {value}; it must be finite")]
    NonFiniteWindow { field: &'static str, value: f64 },
    /// A window's upper bound is not above its lower bound.
    #[error("window {max_field} ({max}) must be greater than {min_field} ({min})")]
    EmptyWindow {
        min_field: &'static str,
        min: f64,
        max_field: &'static str,
        max: f64,
    },
    /// An [`RgbImage`]'s `data` length does not match its size.
    #[error("image data has {len} bytes; a {width}×{height} RGB image needs width × height × 3")]
    ImageData { width: u32, height: u32, len: usize },
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// Draws `scene` as a `width` × `height` picture.
///
/// The image is split into equal horizontal panels, one per entry of
/// `scene.sides`, top to bottom. Each panel shows the world window
/// `[x_min, x_max] × [z_min, z_max]` with z up, at equal scale on both axes,
/// fitted and centred with a small margin (see [`world_to_pixel`]); nothing
/// spills from one panel into another.
///
/// On a white background, each panel draws in order:
/// - the road: a dark grey `[64, 64, 64]` line, light grey `[210, 210, 210]`
///   below it down to the panel bottom;
/// - the hull: filled `[176, 196, 222]`, outlined `[70, 90, 120]`;
/// - arms: thick `[40, 40, 40]` lines; the cylinder: a thick orange
///   `[235, 140, 20]` line;
/// - wheels, filled by kind: sprocket `[20, 110, 40]`, road wheel
///   `[90, 90, 90]`, idler `[30, 50, 140]`, roller `[150, 150, 150]`; a road
///   wheel out of contact gets a red `[220, 20, 20]` outline;
/// - shoes on top, filled with [`tension_colour`] and outlined `[30, 30, 30]`.
///
/// Line widths grow with the panel size. A glyph with any non-finite
/// coordinate (or a non-positive radius) is skipped. Captions (`title`,
/// `label`) are not drawn.
pub fn render(scene: &Scene, width: u32, height: u32) -> Result<RgbImage, RenderError> {
    validate(scene, width, height)?;
    let mut data = vec![255; width as usize * height as usize * 3];
    let count = scene.sides.len();
    for (panel, side) in scene.sides.iter().enumerate() {
        let (top, bottom) = panel_rows(height, count, panel);
        // Panels less than a pixel tall (more sides than rows) are not drawn.
        let Some(mut pixmap) = tiny_skia::Pixmap::new(width, (bottom - top) as u32) else {
            continue;
        };
        pixmap.fill(colour(WHITE));
        let frame = Frame::new(scene, width, 0.0, bottom - top);
        draw_side(&mut pixmap, &frame, side, scene.tension_full_scale);
        let start = top as usize * width as usize * 3;
        let rgb = pixmap.pixels().iter().flat_map(|p| {
            let c = p.demultiply();
            [c.red(), c.green(), c.blue()]
        });
        for (dst, src) in data[start..].iter_mut().zip(rgb) {
            *dst = src;
        }
    }
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// World `(x, z)` of side panel `panel` to pixel coordinates `(x, y)`, `y`
/// down from the image top: the mapping [`render`] uses.
///
/// Pixel `(i, j)` covers `[i, i + 1) × [j, j + 1)`. The window's centre maps
/// to the panel's centre, one metre is the same number of pixels along both
/// axes, and the window fills the panel less a margin of 5 % of the panel's
/// smaller side. With an invalid window the result is meaningless (possibly
/// NaN); `panel` past the last side extrapolates downwards.
pub fn world_to_pixel(
    scene: &Scene,
    panel: usize,
    width: u32,
    height: u32,
    x: f64,
    z: f64,
) -> (f64, f64) {
    let (top, bottom) = panel_rows(height, scene.sides.len(), panel);
    Frame::new(scene, width, top, bottom - top).map([x, z])
}

/// The colour for a tension (N) on a scale where `full_scale` is full red.
///
/// 0 N and below is blue `[40, 80, 220]`, `full_scale` and above red
/// `[220, 40, 40]`, in between a linear blend. A non-finite tension or scale is
/// magenta `[255, 0, 255]`, so bad states stand out.
pub fn tension_colour(tension: f64, full_scale: f64) -> [u8; 3] {
    if !tension.is_finite() || !full_scale.is_finite() {
        return BAD_TENSION;
    }
    if tension <= 0.0 {
        return ZERO_TENSION;
    }
    if tension >= full_scale {
        return FULL_TENSION;
    }
    let f = tension / full_scale;
    std::array::from_fn(|i| {
        let (a, b) = (f64::from(ZERO_TENSION[i]), f64::from(FULL_TENSION[i]));
        (a + (b - a) * f).round() as u8
    })
}

/// Checks the image size and the world window.
fn validate(scene: &Scene, width: u32, height: u32) -> Result<(), RenderError> {
    for (field, value) in [("width", width), ("height", height)] {
        if !(1..=MAX_SIDE).contains(&value) {
            return Err(RenderError::Size { field, value });
        }
    }
    let axes = [
        ("x_min", scene.x_min, "x_max", scene.x_max),
        ("z_min", scene.z_min, "z_max", scene.z_max),
    ];
    for (min_field, min, max_field, max) in axes {
        for (field, value) in [(min_field, min), (max_field, max)] {
            if !value.is_finite() {
                return Err(RenderError::NonFiniteWindow { field, value });
            }
        }
        if max <= min {
            return Err(RenderError::EmptyWindow {
                min_field,
                min,
                max_field,
                max,
            });
        }
    }
    Ok(())
}

/// Pixel rows `[top, bottom)` of panel `panel` when `height` rows are shared
/// by `count` panels.
fn panel_rows(height: u32, count: usize, panel: usize) -> (f64, f64) {
    let row = |i: usize| (i as u128 * u128::from(height) / count.max(1) as u128) as f64;
    (row(panel), row(panel.saturating_add(1)))
}

/// The world → pixel mapping of one panel.
struct Frame {
    /// Pixels per metre, on both axes.
    scale: f64,
    /// World centre of the window `[x, z]`.
    world_mid: [f64; 2],
    /// Pixel centre of the panel `[x, y]`.
    pixel_mid: [f64; 2],
}

impl Frame {
    /// The mapping for a panel `width` wide and `rows` tall starting at pixel
    /// row `top`.
    fn new(scene: &Scene, width: u32, top: f64, rows: f64) -> Self {
        let width = f64::from(width);
        let margin = MARGIN * width.min(rows);
        let scale = ((width - 2.0 * margin) / (scene.x_max - scene.x_min))
            .min((rows - 2.0 * margin) / (scene.z_max - scene.z_min));
        Frame {
            scale,
            world_mid: [
                0.5 * (scene.x_min + scene.x_max),
                0.5 * (scene.z_min + scene.z_max),
            ],
            pixel_mid: [0.5 * width, top + 0.5 * rows],
        }
    }

    /// World `[x, z]` to pixel `(x, y)`.
    fn map(&self, [x, z]: [f64; 2]) -> (f64, f64) {
        (
            self.pixel_mid[0] + (x - self.world_mid[0]) * self.scale,
            self.pixel_mid[1] - (z - self.world_mid[1]) * self.scale,
        )
    }

    /// World `[x, z]` to a pixel point, or `None` if it is not finite.
    fn point(&self, p: [f64; 2]) -> Option<tiny_skia::Point> {
        let (x, y) = self.map(p);
        let point = tiny_skia::Point::from_xy(x as f32, y as f32);
        point.is_finite().then_some(point)
    }

    /// Every point mapped, or `None` if any is not finite.
    fn points(&self, world: &[[f64; 2]]) -> Option<Vec<tiny_skia::Point>> {
        world.iter().map(|&p| self.point(p)).collect()
    }
}

/// Draws one side's glyphs into its panel's pixmap.
fn draw_side(pixmap: &mut tiny_skia::Pixmap, frame: &Frame, side: &SideScene, full_scale: f64) {
    let bottom = pixmap.height() as f32;
    let unit = (pixmap.width().min(pixmap.height()) as f32 / 200.0).max(1.0);

    if let Some(road) = frame.points(&side.road) {
        if let (Some(first), Some(last)) = (road.first(), road.last()) {
            let mut below = road.clone();
            below.push(tiny_skia::Point::from_xy(last.x, bottom));
            below.push(tiny_skia::Point::from_xy(first.x, bottom));
            fill(pixmap, &below, ROAD_FILL);
        }
        stroke(pixmap, &road, false, ROAD_LINE, 1.5 * unit);
    }

    if let Some(hull) = frame.points(&side.hull_outline) {
        fill(pixmap, &hull, HULL_FILL);
        stroke(pixmap, &hull, true, HULL_LINE, unit);
    }

    for &(from, to) in &side.arms {
        if let Some(line) = frame.points(&[from, to]) {
            stroke(pixmap, &line, false, ARM, 4.0 * unit);
        }
    }
    if let Some(line) = side
        .cylinder
        .and_then(|(from, to)| frame.points(&[from, to]))
    {
        stroke(pixmap, &line, false, CYLINDER, 4.0 * unit);
    }

    for wheel in &side.wheels {
        draw_wheel(pixmap, frame, wheel, unit);
    }

    for shoe in &side.shoes {
        if let Some(quad) = frame.points(&shoe_corners(shoe)) {
            fill(pixmap, &quad, tension_colour(shoe.tension, full_scale));
            stroke(pixmap, &quad, true, SHOE_LINE, unit);
        }
    }
}

/// A filled wheel, outlined in red if it is a road wheel out of contact.
fn draw_wheel(pixmap: &mut tiny_skia::Pixmap, frame: &Frame, wheel: &WheelGlyph, unit: f32) {
    let Some(centre) = frame.point(wheel.centre) else {
        return;
    };
    let radius = (wheel.radius * frame.scale) as f32;
    let Some(circle) = tiny_skia::PathBuilder::from_circle(centre.x, centre.y, radius) else {
        return;
    };
    let body = match wheel.kind {
        WheelKind::Sprocket => SPROCKET,
        WheelKind::RoadWheel => ROAD_WHEEL,
        WheelKind::Idler => IDLER,
        WheelKind::Roller => ROLLER,
    };
    pixmap.fill_path(
        &circle,
        &paint(body),
        tiny_skia::FillRule::Winding,
        tiny_skia::Transform::identity(),
        None,
    );
    if wheel.kind == WheelKind::RoadWheel && !wheel.in_contact {
        let outline = tiny_skia::Stroke {
            width: 4.0 * unit,
            ..Default::default()
        };
        pixmap.stroke_path(
            &circle,
            &paint(LOST_CONTACT),
            &outline,
            tiny_skia::Transform::identity(),
            None,
        );
    }
}

/// A shoe's corners (world): rear and front on the running surface, then
/// front and rear on the ground face.
fn shoe_corners(shoe: &ShoeGlyph) -> [[f64; 2]; 4] {
    let [rx, rz] = shoe.rear_pin;
    let [fx, fz] = shoe.front_pin;
    let length = (fx - rx).hypot(fz - rz);
    // A zero-length shoe gives NaN here, so it is skipped when mapped.
    let (tx, tz) = ((fx - rx) / length, (fz - rz) / length);
    let (nx, nz) = (-tz, tx);
    let offset = |[x, z]: [f64; 2], d: f64| [x + d * nx, z + d * nz];
    [
        offset(shoe.rear_pin, shoe.inner_offset),
        offset(shoe.front_pin, shoe.inner_offset),
        offset(shoe.front_pin, -shoe.outer_offset),
        offset(shoe.rear_pin, -shoe.outer_offset),
    ]
}

/// The polyline through `points`, closed if `close`; `None` if it has fewer
/// than two points.
fn path(points: &[tiny_skia::Point], close: bool) -> Option<tiny_skia::Path> {
    let (first, rest) = points.split_first()?;
    let mut builder = tiny_skia::PathBuilder::new();
    builder.move_to(first.x, first.y);
    for p in rest {
        builder.line_to(p.x, p.y);
    }
    if close {
        builder.close();
    }
    builder.finish()
}

/// Fills the polygon through `points`.
fn fill(pixmap: &mut tiny_skia::Pixmap, points: &[tiny_skia::Point], rgb: [u8; 3]) {
    if let Some(path) = path(points, true) {
        pixmap.fill_path(
            &path,
            &paint(rgb),
            tiny_skia::FillRule::Winding,
            tiny_skia::Transform::identity(),
            None,
        );
    }
}

/// Strokes the polyline through `points`, `width` px wide with round ends.
fn stroke(
    pixmap: &mut tiny_skia::Pixmap,
    points: &[tiny_skia::Point],
    close: bool,
    rgb: [u8; 3],
    width: f32,
) {
    if let Some(path) = path(points, close) {
        let stroke = tiny_skia::Stroke {
            width,
            line_cap: tiny_skia::LineCap::Round,
            line_join: tiny_skia::LineJoin::Round,
            ..Default::default()
        };
        pixmap.stroke_path(
            &path,
            &paint(rgb),
            &stroke,
            tiny_skia::Transform::identity(),
            None,
        );
    }
}

/// An opaque anti-aliased paint.
fn paint(rgb: [u8; 3]) -> tiny_skia::Paint<'static> {
    let mut paint = tiny_skia::Paint::default();
    paint.set_color(colour(rgb));
    paint
}

/// An opaque colour.
fn colour([r, g, b]: [u8; 3]) -> tiny_skia::Color {
    tiny_skia::Color::from_rgba8(r, g, b, 255)
}
