//! Compliant running gear (issue 18): rubber road-wheel tyres and rubber
//! track pads, chosen by `contact.running_gear = "rubber"`; the default,
//! `"steel"`, keeps the stiff penalties of [`super::params::ContactParams`].
//!
//! # The laws
//! Both rubber layers are thin elastic layers on a rigid backing, modelled
//! as an elastic (Winkler) foundation: the pressure at a point is the
//! layer's constrained modulus over its thickness times the local
//! compression, p = (M / t) w, with M = E (1 − ν) / ((1 + ν)(1 − 2ν))
//! (Johnson, *Contact Mechanics*, CUP 1985, §4.3 "elastic foundation
//! model"; the constrained modulus is the foundation modulus of a thin
//! bonded layer of a compressible solid, ν well below ½).
//!
//! - **Tyre** (road wheels only), a cylinder of radius R sunk δ into a flat
//!   shoe: w(x) = δ − x²/(2R) over |x| < a = √(2Rδ), x along the shoe from
//!   the foot of the wheel centre. On one shoe the patch is cut to the
//!   shoe's running surface, so a wheel straddling two shoes gets from each
//!   the part of the patch that lies on it. The force is the gradient of the
//!   stored energy E = ½ q ∫w² dx: normal to the shoe F = ∂E/∂δ = q ∫w dx,
//!   and along it −∂E/∂u where the shoe's end cuts the patch (x = ±p/2 − u,
//!   u the wheel centre's offset along the shoe), both through the wheel
//!   centre, as on a frictionless wheel. On a continuous flat the load is
//!   F = q ∫w dx = (4/3) q √(2R) δ^{3/2}, q = b M / t the foundation
//!   stiffness per unit length of patch (N/m²), b the rubber width; the
//!   tangent stiffness is dF/dδ = 2 q a (N/m).
//! - **Pad** between shoe and ground: a uniformly compressed slab of area
//!   A, stiffness M A / t_p per shoe, shared by the shoe's two ground points
//!   (`contact.ground_point_offset`); the point law stays the linear penalty
//!   of [`super::forces`]' ground contact with this stiffness.
//!
//! Damping is rubber's hysteresis, loss factor η = tan δ, as the equivalent
//! viscous (Kelvin–Voigt) layer p = (M / t)(w + τ ẇ) with τ = η / ω₀: exact
//! at ω₀, the wheel-hop angular frequency of [`HopEstimate`], the mode the
//! compliance is for (Nashif, Jones & Henderson, *Vibration Damping*,
//! Wiley 1985, ch. 3: c_eq = η k / ω). At a resonance of ω₀ this is a
//! damping ratio ζ = η / 2. A viscous layer damps faster modes more than
//! hysteresis would: a shoe bouncing on its pads alone (92 Hz) gets
//! ζ ≈ 0.23 instead of 0.075.
//!
//! # Values and their sources
//! - E = 1e7 Pa, ν = 0.3: Project Chrono's M113 model, road-wheel contact
//!   material (`M113_RoadWheel.cpp`, `minfo.Y = 1e7`) and track-shoe pad
//!   materials, pad bottom and pad top (`data/vehicle/M113/track_shoe/
//!   M113_TrackShoeSinglePin.json`: Young 1e7, Poisson 0.3). M = 1.35e7 Pa.
//! - Tyre width b = 0.362 m: the M113 double road wheel of Chrono
//!   (`M113_RoadWheel.cpp`: two wheels of `m_wheel_width` 0.181 m).
//! - Tyre thickness t = 0.055 m: issue 18 (solid tyres of 50–60 mm on ~635 mm
//!   road wheels); not checked against a drawing.
//! - Pad 0.11 × 0.19 m, 0.03 m thick: Chrono's M113 pad-bottom collision
//!   box (`M113_TrackShoeSinglePin.json`, "pad bottom (ground contact)",
//!   dimensions [0.11, 0.19, 0.03]).
//! - η = 0.15: filled natural and styrene-butadiene rubbers at 10–100 Hz
//!   have tan δ 0.05–0.15 and 0.10–0.25 (materialmap.github.io,
//!   rubber_damping_reference, its table of tan δ by rubber type); carbon
//!   black raises it (Rubber News, "Sources of hysteresis in rubber
//!   compounds", 2017). 0.15 sits where the two ranges meet.
//!
//! What this gives at the reference vehicle's static wheel load (≈ 23 kN):
//! tyre deflection ≈ 3.9 mm, tangent stiffness ≈ 9e6 N/m (secant 6e6), pad
//! 9.4e6 N/m per shoe; see [`HopEstimate`] for the wheel-hop frequency.
//!
//! # Not modelled: wheel spin and rim friction
//! Road wheels, idlers and rollers carry no spin coordinate: the contacts
//! are frictionless tangentially. A spinning rubber-tyred wheel would add
//! a rolling resistance along the track from the tyre's hysteresis. Each
//! metre of tyre is squeezed to at most δ once a metre rolled, storing
//! ½ q δ² and losing of the order of π/2 η of that: F_rr ≈ (π/4) η q δ²,
//! an order-of-magnitude estimate. For a road wheel at 23 kN (δ = 3.9 mm,
//! q = 8.9e7 N/m²) that is ≈ 160 N (a rolling coefficient of 0.007), and
//! it acts on the lower run, which the ground and the sprocket load, not on
//! the upper spans whose tension the tensioner controls. The upper spans
//! meet only the support rollers, each carrying about 1.6 m of track
//! (152 kg/m, 2.4 kN): tyres of the same rubber would drag ≈ 20 N a roller,
//! 80 N over the four, against a 30 kN span tension (0.3 %) and a tension
//! ripple of kilonewtons at 30 km/h. Below what the controller and the
//! measurements resolve, so spin is not built.

use serde::{Deserialize, Serialize};

use super::ArmBody;
use crate::error::{self, ParamError};
use crate::params::VehicleParams;
use crate::running_gear::ROAD_WHEELS;

/// Which contact laws the running gear uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunningGear {
    /// Steel on steel and steel on road: the penalties of
    /// `contact.wheel_stiffness` and `contact.ground_stiffness`. The
    /// default up to model version 2.
    Steel,
    /// Rubber road-wheel tyres and rubber track pads ([`RubberParams`]).
    /// The default from model version 3.
    #[default]
    Rubber,
}

/// The rubber of the tyres and pads, read when `running_gear` is `rubber`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RubberParams {
    /// Young's modulus of the tyre and pad rubber (Pa). Chrono M113: 1e7.
    pub modulus: f64,
    /// Poisson's ratio, below ½ (the layer law needs a compressible
    /// solid). Chrono M113: 0.3.
    pub poisson_ratio: f64,
    /// Loss factor tan δ of the rubber (dimensionless). 0.15.
    pub loss_factor: f64,
    /// Radial thickness of the road-wheel tyre (m). Issue 18: 0.050–0.060.
    pub tyre_thickness: f64,
    /// Rubber width of a road-wheel pair, both tyres (m). Chrono M113:
    /// 2 × 0.181.
    pub tyre_width: f64,
    /// Pad length along the track (m). Chrono M113: 0.11.
    pub pad_length: f64,
    /// Pad width across the track (m). Chrono M113: 0.19.
    pub pad_width: f64,
    /// Pad thickness (m). Chrono M113: 0.03.
    pub pad_thickness: f64,
}

impl Default for RubberParams {
    fn default() -> Self {
        Self {
            modulus: 1e7,
            poisson_ratio: 0.3,
            loss_factor: 0.15,
            tyre_thickness: 0.055,
            tyre_width: 2.0 * 0.181,
            pad_length: 0.11,
            pad_width: 0.19,
            pad_thickness: 0.03,
        }
    }
}

impl RubberParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("contact.rubber.modulus", self.modulus)?;
        error::non_negative("contact.rubber.poisson_ratio", self.poisson_ratio)?;
        if self.poisson_ratio >= 0.5 {
            return Err(error::out_of_range(
                "contact.rubber.poisson_ratio",
                self.poisson_ratio,
                "must be below 0.5: the layer's constrained modulus is infinite for an \
                 incompressible solid",
            ));
        }
        error::non_negative("contact.rubber.loss_factor", self.loss_factor)?;
        error::positive("contact.rubber.tyre_thickness", self.tyre_thickness)?;
        error::positive("contact.rubber.tyre_width", self.tyre_width)?;
        error::positive("contact.rubber.pad_length", self.pad_length)?;
        error::positive("contact.rubber.pad_width", self.pad_width)?;
        error::positive("contact.rubber.pad_thickness", self.pad_thickness)
    }

    /// The layers' constrained modulus M = E (1 − ν) / ((1 + ν)(1 − 2ν)) (Pa).
    pub fn layer_modulus(&self) -> f64 {
        let nu = self.poisson_ratio;
        self.modulus * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))
    }

    /// Pad stiffness of one shoe on flat ground, M A / t_p (N/m).
    pub fn pad_stiffness(&self) -> f64 {
        self.layer_modulus() * self.pad_length * self.pad_width / self.pad_thickness
    }
}

/// A road wheel's rubber tyre on a flat shoe, as an elastic foundation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tyre {
    /// q = b M / t: pressure times width per metre of compression, i.e.
    /// force per unit patch length per unit compression (N/m²).
    pub foundation: f64,
    /// The wheel's outer radius R (m).
    pub radius: f64,
    /// τ = η / ω₀, the Kelvin–Voigt retardation time of the rubber (s).
    pub retardation: f64,
}

/// The part of a tyre's contact patch that lies on one shoe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Patch {
    /// ∫ w dx over the part (m²).
    area: f64,
    /// Its length x₂ − x₁ (m).
    length: f64,
    /// ∂E/∂u, the energy's change as the wheel moves along the shoe:
    /// ½ q (w(x₁)² − w(x₂)²), nonzero only where the shoe's end cuts the
    /// patch (N). The wheel is pushed by −∂E/∂u along the shoe.
    pub edge_push: f64,
    /// E = ½ q ∫ w² dx, the elastic energy stored in it (J).
    pub energy: f64,
}

impl Tyre {
    /// The patch of a tyre sunk `sink` = δ (m) into a surface that spans
    /// x ∈ [`from`, `to`] (m) about the foot of the wheel centre, or `None`
    /// if the two do not overlap: w = δ − x²/(2R) integrated over
    /// [max(from, −a), min(to, a)], a = √(2Rδ).
    pub fn patch(&self, sink: f64, from: f64, to: f64) -> Option<Patch> {
        if sink <= 0.0 {
            return None;
        }
        let half = (2.0 * self.radius * sink).sqrt();
        let (x1, x2) = (from.max(-half), to.min(half));
        if x2 <= x1 {
            return None;
        }
        let r = self.radius;
        let w = |x: f64| sink - x * x / (2.0 * r);
        // Antiderivatives of w and w².
        let integral = |x: f64| sink * x - x * x * x / (6.0 * r);
        let squares =
            |x: f64| sink * sink * x - sink * x.powi(3) / (3.0 * r) + x.powi(5) / (20.0 * r * r);
        let area = integral(x2) - integral(x1);
        if area <= 0.0 {
            return None;
        }
        let half_q = 0.5 * self.foundation;
        Some(Patch {
            area,
            length: x2 - x1,
            edge_push: half_q * (w(x1).powi(2) - w(x2).powi(2)),
            energy: half_q * (squares(x2) - squares(x1)),
        })
    }

    /// The normal force of a patch closing at `rate` (m/s): q (∫w dx + τ ẇ
    /// (x₂ − x₁)), never pulling (N).
    pub fn force(&self, patch: &Patch, rate: f64) -> f64 {
        (self.foundation * (patch.area + self.retardation * rate * patch.length)).max(0.0)
    }

    /// Deflection under `load` on a continuous flat, δ = (3F / (4 q √(2R)))^{2/3} (m).
    pub fn sink_under(&self, load: f64) -> f64 {
        (0.75 * load / (self.foundation * (2.0 * self.radius).sqrt())).powf(2.0 / 3.0)
    }

    /// Tangent stiffness under `load` on a continuous flat, 2 q √(2Rδ) (N/m).
    pub fn stiffness_under(&self, load: f64) -> f64 {
        2.0 * self.foundation * (2.0 * self.radius * self.sink_under(load)).sqrt()
    }
}

/// Stiffness added at a shoe's pin by a neighbour that rests on its two
/// pad points, as a fraction of one point's stiffness k_p: the neighbour is
/// a rigid bar on two springs at p/2 ∓ d from the pin (d the ground-point
/// offset, p the pitch), free to tilt, so its compliance at the pin is
/// 1/(2 k_p) + (p/2)² / (2 k_p d²).
fn neighbour_share(pitch: f64, point_offset: f64) -> f64 {
    let lever = 0.5 * pitch / point_offset;
    1.0 / (0.5 + 0.5 * lever * lever)
}

/// The linearised wheel-hop mode: one road wheel's unsprung mass on its
/// tyre and the pads under it in series, in parallel with the torsion bar,
/// the hull held still (it is 145 times heavier, and its 1.7 Hz bounce 17
/// times slower).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopEstimate {
    /// Arm and wheel reflected to vertical motion of the wheel centre,
    /// I_pivot / l², l the pivot's horizontal offset (kg).
    pub unsprung_mass: f64,
    /// Static load of one road wheel: hull and arms over the twelve wheels
    /// (the track's own weight lies on the ground) (N).
    pub wheel_load: f64,
    /// Tyre tangent stiffness at that load (N/m).
    pub tyre_stiffness: f64,
    /// Pads under the wheel: the shoe's two points, 2 k_p, and each of its
    /// two pinned neighbours', [`neighbour_share`] (N/m).
    pub pad_stiffness: f64,
    /// Torsion-bar rate at the wheel, k_bar / l² (N/m).
    pub bar_rate: f64,
    /// ω₀ = √((k_tyre k_pad / (k_tyre + k_pad) + k_bar / l²) / m) (rad/s).
    pub omega: f64,
}

impl HopEstimate {
    fn new(p: &VehicleParams, arm: &ArmBody, tyre_stiffness: impl Fn(f64) -> f64) -> Self {
        let lever = p.suspension.pivot_offset[0].abs();
        let pivot_inertia = arm.inertia + arm.mass * arm.pivot_to_cm * arm.pivot_to_cm;
        let unsprung_mass = pivot_inertia / (lever * lever);
        let wheels = (2 * ROAD_WHEELS) as f64;
        let wheel_load = (p.hull.mass + wheels * arm.mass) * p.hull.gravity / wheels;
        let point = 0.5 * p.contact.rubber.pad_stiffness();
        let pad_stiffness =
            point * (2.0 + 2.0 * neighbour_share(p.track.pitch, p.contact.ground_point_offset));
        let tyre_stiffness = tyre_stiffness(wheel_load);
        let bar_rate = p.suspension.torsion_stiffness / (lever * lever);
        let series = tyre_stiffness * pad_stiffness / (tyre_stiffness + pad_stiffness);
        Self {
            unsprung_mass,
            wheel_load,
            tyre_stiffness,
            pad_stiffness,
            bar_rate,
            omega: ((series + bar_rate) / unsprung_mass).sqrt(),
        }
    }
}

/// The rubber running gear's derived constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RubberModel {
    /// The road wheels' tyre law.
    pub tyre: Tyre,
    /// Pad stiffness per ground point, half a shoe's M A / t_p (N/m).
    pub pad_stiffness: f64,
    /// Pad damping per ground point, τ times its stiffness (N s/m).
    pub pad_damping: f64,
    /// The wheel-hop estimate that sets ω₀.
    pub hop: HopEstimate,
}

impl RubberModel {
    /// Derives the laws from `p.contact.rubber` for road arms `arm`.
    pub(super) fn new(p: &VehicleParams, arm: &ArmBody) -> Self {
        let r = &p.contact.rubber;
        let elastic = Tyre {
            foundation: r.tyre_width * r.layer_modulus() / r.tyre_thickness,
            radius: p.running_gear.road_wheel_radius,
            retardation: 0.0,
        };
        let hop = HopEstimate::new(p, arm, |load| elastic.stiffness_under(load));
        let retardation = r.loss_factor / hop.omega;
        let pad_stiffness = 0.5 * r.pad_stiffness();
        Self {
            tyre: Tyre {
                retardation,
                ..elastic
            },
            pad_stiffness,
            pad_damping: retardation * pad_stiffness,
            hop,
        }
    }
}
