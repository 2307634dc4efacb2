//! The sprocket's tooth gap as circular arcs, and a pin (a circle) on it.
//!
//! Frame: a gap's own frame in the sprocket's side plane, hub at the
//! origin, y radially out through the gap's centre, x along the pitch
//! circle (towards increasing sprocket angle); metres. The gap is mirror
//! symmetric about x = 0. Its right half is, from the bottom up:
//!
//! - the root (seating) arc, concave, radius r_i about the pitch point
//!   O = (0, R_p) where a seated pin's centre sits, spanning ±α/2 about −y;
//! - the flank arc, convex, radius r_e, tangent to the root arc where it
//!   ends (E = O + r_i û, û = (sin α/2, −cos α/2)), so its centre is
//!   F = O + (r_i + r_e) û;
//! - the tooth's tip land, the circle of radius R_t = R_p + h − r_pin about
//!   the hub, met by the flank at the corner T, so that a pin clears the
//!   tip when its centre is h above the pitch circle, as with the notch.
//!
//! This is ISO 606:2015's roller-chain sprocket tooth form (seating curve
//! r_i, seating angle α, flank radius r_e, tip diameter), as tabulated in
//! GB/T 1243 and used by Wang et al. 2023 (Multibody System Dynamics,
//! "Dynamics of double pin caterpillar platform…"), who discretise the
//! groove into arcs with a pin-in-arc cylindrical contact. A pin touches a
//! concave arc from inside (penetration |P − C| + r_pin − r), a convex arc
//! or the tip from outside (r + r_pin − |P − C|), the corner as a point
//! (r_pin − |P − T|); the normal is along the centres' line, and the force
//! is the penalty law [`super::frame::penalty`].

use std::f64::consts::PI;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::frame::{cross, penalty, perp};
use crate::error::{self, ParamError};

type V2 = Vector2<f64>;

/// Which shape a sprocket tooth gap has (`contact.tooth_profile`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToothProfile {
    /// A V notch: a flat bottom ±`contact.tooth_clearance`, straight flanks
    /// at `contact.flank_angle`, a tip land at `contact.tooth_height`. The
    /// default up to model version 2: its pins rattle in the ±12 mm play.
    Notch,
    /// Circular arcs ([`ToothArcs`]): root, flanks and tip, a pin of finite
    /// radius seated in them. The default from model version 3.
    #[default]
    Arcs,
}

/// The arc profile's dimensions (`contact.tooth_arcs`), used when
/// `contact.tooth_profile = "arcs"`. The defaults are ISO 606's tooth form
/// for a pin of d1 = 2 r_pin = 30 mm on the reference vehicle's 11 teeth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ToothArcs {
    /// Radius of the pin where the teeth bear on it (m). Chrono::Vehicle's
    /// Marder shoe (`Marder_TrackShoeSinglePin::m_cyl_radius`, pitch 0.17 m
    /// against our 0.1843 m): 0.015.
    pub pin_radius: f64,
    /// Root (seating-curve) radius, a little above the pin's (m); the
    /// difference is the pin's radial play, twice it the tangential play
    /// (backlash) of a seated pin. ISO 606 r_i,max = 0.505 d1 + 0.069 d1^⅓
    /// (mm) at d1 = 30 mm: 15.364 mm, 0.364 mm of play (0.73 mm backlash).
    pub root_radius: f64,
    /// Seating angle α, the angle the root arc subtends at its centre (rad).
    /// ISO 606 α_max = 140° − 90°/z at z = 11: 131.82°.
    pub seating_angle: f64,
    /// Flank radius r_e (m). ISO 606 r_e,max = 0.008 d1 (z² + 180) at
    /// d1 = 30 mm, z = 11: 72.24 mm (r_e,min = 0.12 d1 (z + 2) = 46.8 mm
    /// would not reach a tip land 35 mm above the pitch circle).
    pub flank_radius: f64,
}

impl Default for ToothArcs {
    fn default() -> Self {
        let d1: f64 = 30.0; // mm
        let z: f64 = 11.0;
        Self {
            pin_radius: 0.015,
            root_radius: (0.505 * d1 + 0.069 * d1.cbrt()) * 1e-3,
            seating_angle: (140.0 - 90.0 / z).to_radians(),
            flank_radius: 0.008 * d1 * (z * z + 180.0) * 1e-3,
        }
    }
}

impl ToothArcs {
    /// Checks the dimensions on their own and against a sprocket of pitch
    /// radius `pitch_radius` (m) with `teeth` teeth whose pins clear the
    /// tips `tooth_height` (m) above the pitch circle.
    pub fn validate(
        &self,
        pitch_radius: f64,
        teeth: usize,
        tooth_height: f64,
    ) -> Result<(), ParamError> {
        error::positive("contact.tooth_arcs.pin_radius", self.pin_radius)?;
        error::positive("contact.tooth_arcs.root_radius", self.root_radius)?;
        error::positive("contact.tooth_arcs.seating_angle", self.seating_angle)?;
        error::positive("contact.tooth_arcs.flank_radius", self.flank_radius)?;
        if self.root_radius <= self.pin_radius {
            return Err(error::out_of_range(
                "contact.tooth_arcs.root_radius",
                self.root_radius,
                format!(
                    "must exceed contact.tooth_arcs.pin_radius = {} m (the pin must fit its seat)",
                    self.pin_radius
                ),
            ));
        }
        if self.seating_angle >= PI {
            return Err(error::out_of_range(
                "contact.tooth_arcs.seating_angle",
                self.seating_angle,
                "must be below π rad (the root arc is less than a half circle)",
            ));
        }
        if tooth_height <= self.pin_radius {
            return Err(error::out_of_range(
                "contact.tooth_height",
                tooth_height,
                format!(
                    "must exceed contact.tooth_arcs.pin_radius = {} m: the tip land sits at \
                     tooth_height − pin_radius above the pitch circle",
                    self.pin_radius
                ),
            ));
        }
        let g = self.geometry_unchecked(pitch_radius, tooth_height);
        let Some(corner) = g.corner else {
            return Err(error::out_of_range(
                "contact.tooth_arcs.flank_radius",
                self.flank_radius,
                format!(
                    "the flank arc does not reach the tip land {:.4} m from the hub",
                    g.tip_radius
                ),
            ));
        };
        // The flank must rise from E to T, and the gap's mouth stay inside
        // half the tooth spacing.
        let mouth = corner.x.atan2(corner.y);
        if cross(-g.seat_dir, corner - g.flank_centre) >= 0.0 || corner.x <= 0.0 {
            return Err(error::out_of_range(
                "contact.tooth_arcs.flank_radius",
                self.flank_radius,
                "the flank meets the tip land below the root arc's end: no flank left",
            ));
        }
        if mouth >= PI / teeth as f64 {
            return Err(error::out_of_range(
                "contact.tooth_arcs.seating_angle",
                self.seating_angle,
                format!(
                    "the gap's mouth spans ±{:.4} rad, wider than the teeth's ±{:.4} rad spacing",
                    mouth,
                    PI / teeth as f64
                ),
            ));
        }
        Ok(())
    }

    /// The profile's construction points for a sprocket of pitch radius
    /// `pitch_radius` (m) whose pins clear the tips `tooth_height` (m) above
    /// the pitch circle. The dimensions must have passed [`Self::validate`].
    pub fn geometry(&self, pitch_radius: f64, tooth_height: f64) -> ArcGeometry {
        let g = self.geometry_unchecked(pitch_radius, tooth_height);
        debug_assert!(g.corner.is_some(), "tooth arcs not validated");
        g
    }

    fn geometry_unchecked(&self, pitch_radius: f64, tooth_height: f64) -> ArcGeometry {
        let (s, c) = (0.5 * self.seating_angle).sin_cos();
        let seat_dir = V2::new(s, -c);
        let pitch_point = V2::new(0.0, pitch_radius);
        let flank_centre = pitch_point + (self.root_radius + self.flank_radius) * seat_dir;
        let tip_radius = pitch_radius + tooth_height - self.pin_radius;
        // Circle–circle intersection |P| = R_t, |P − F| = r_e: the point
        // a along F̂, ± b across it; + is the one towards the gap (x smaller).
        let d = flank_centre.norm();
        let a =
            (tip_radius * tip_radius - self.flank_radius * self.flank_radius + d * d) / (2.0 * d);
        let b2 = tip_radius * tip_radius - a * a;
        let unit = flank_centre / d;
        let corner = (b2 >= 0.0).then(|| a * unit + b2.sqrt() * perp(unit));
        ArcGeometry {
            pin_radius: self.pin_radius,
            root_radius: self.root_radius,
            flank_radius: self.flank_radius,
            pitch_point,
            seat_dir,
            flank_centre,
            tip_radius,
            corner,
        }
    }
}

/// The arc profile of one gap in the gap's frame (see the module doc).
#[derive(Debug, Clone, Copy)]
pub struct ArcGeometry {
    /// r_pin (m).
    pin_radius: f64,
    /// r_i (m).
    root_radius: f64,
    /// r_e (m).
    flank_radius: f64,
    /// O, the root arc's centre (m).
    pitch_point: V2,
    /// û, from O towards the root arc's right end E (unit).
    seat_dir: V2,
    /// F, the right flank arc's centre (m).
    flank_centre: V2,
    /// R_t, the tip land's radius about the hub (m).
    tip_radius: f64,
    /// T, where the right flank meets the tip land (m); `None` if it does
    /// not (refused by [`ToothArcs::validate`]).
    corner: Option<V2>,
}

/// Which part of the profile a pin faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The root (seating) arc.
    Root,
    /// A flank arc.
    Flank,
    /// A tooth's corner between flank and tip land.
    Corner,
    /// A tooth's tip land.
    Tip,
}

/// A pin against the profile, in the gap's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcContact {
    /// The feature nearest the pin.
    pub feature: Feature,
    /// Penetration of the pin into it (m; negative is a gap).
    pub depth: f64,
    /// Unit normal along which the profile pushes the pin, (x, y).
    pub normal: [f64; 2],
}

impl ArcContact {
    /// The pin sits on a tooth (its corner or tip land) rather than in the
    /// gap: the sprocket has lost engagement there.
    pub fn on_tip(&self) -> bool {
        matches!(self.feature, Feature::Corner | Feature::Tip)
    }
}

impl ArcGeometry {
    /// R_t, the tip land's radius about the hub (m).
    pub fn tip_radius(&self) -> f64 {
        self.tip_radius
    }

    /// The pin whose centre is at (x, y) in the gap's frame (m) against the
    /// profile. Regions, in the right half (x mirrored): the root where
    /// P − O is on the root side of the ray O→E (cross(û, P − O) ≤ 0), the
    /// flank between the rays F→E and F→T, then the corner, and the tip
    /// land once P is past the ray hub→T.
    pub fn contact(&self, x: f64, y: f64) -> ArcContact {
        let sign = if x < 0.0 { -1.0 } else { 1.0 };
        let p = V2::new(x.abs(), y);
        let corner = self.corner.unwrap_or(V2::new(0.0, self.tip_radius));
        let from_o = p - self.pitch_point;
        let from_f = p - self.flank_centre;
        let (feature, depth, normal) = if cross(self.seat_dir, from_o) <= 0.0 {
            let d = from_o.norm();
            (
                Feature::Root,
                d + self.pin_radius - self.root_radius,
                -from_o / d,
            )
        } else if cross(corner - self.flank_centre, from_f) >= 0.0 {
            let d = from_f.norm();
            (
                Feature::Flank,
                self.flank_radius + self.pin_radius - d,
                from_f / d,
            )
        } else if cross(corner, p) <= 0.0 {
            let d = p.norm();
            (Feature::Tip, self.tip_radius + self.pin_radius - d, p / d)
        } else {
            let from_t = p - corner;
            let d = from_t.norm();
            (Feature::Corner, self.pin_radius - d, from_t / d)
        };
        ArcContact {
            feature,
            depth,
            normal: [sign * normal.x, normal.y],
        }
    }

    /// The contact force on a pin whose centre is `dist` (m) from the hub,
    /// `offset` (rad) round from its gap's centre, moving at `relative`
    /// (m/s, world) against the sprocket's surface there; `radial` is the
    /// world unit vector hub → pin. Returns the force on the pin (N, world),
    /// the energy stored in the contact ½ k δ² (J), and whether the pin
    /// sits on a tooth. Penalty of `stiffness` (N/m) and `damping` (N s/m).
    pub(super) fn pin_force(
        &self,
        dist: f64,
        offset: f64,
        radial: V2,
        relative: V2,
        stiffness: f64,
        damping: f64,
    ) -> (V2, f64, bool) {
        let (s, c) = offset.sin_cos();
        let contact = self.contact(dist * s, dist * c);
        if contact.depth <= 0.0 {
            return (V2::zeros(), 0.0, contact.on_tip());
        }
        // The gap's centre line is the pin's radial turned back by offset.
        let gap = V2::new(c * radial.x + s * radial.y, c * radial.y - s * radial.x);
        let [nx, ny] = contact.normal;
        let normal = nx * perp(gap) + ny * gap;
        let magnitude = penalty(stiffness, damping, contact.depth, -relative.dot(&normal));
        (
            magnitude * normal,
            0.5 * stiffness * contact.depth * contact.depth,
            contact.on_tip(),
        )
    }
}
