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
