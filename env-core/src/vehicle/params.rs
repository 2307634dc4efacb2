//! Parameters of the multibody vehicle beyond the running-gear layout and
//! the tensioner: masses, suspension, track, contacts, drive and integration.
//! `Default` is the reference vehicle of `vehicle.md`; values marked *tune*
//! there come from the static solve ([`super::settle::tune`]) and are recorded
//! in the README.

use serde::{Deserialize, Serialize};

use super::drive_line::{DriveLine, FinalDriveParams};
use super::rubber::{RubberParams, RunningGear};
use crate::error::{self, ParamError};
pub use crate::vehicle::forces::{ToothArcs, ToothProfile};

/// The hull: one rigid body with longitudinal position, heave, pitch and roll.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HullParams {
    /// Mass carried as the hull: the sprung 26 000 kg of vehicle.md plus the
    /// two sprockets (150 kg each) and eight support rollers (20 kg each),
    /// which ride rigidly on it here (kg).
    pub mass: f64,
    /// Pitch inertia about the centre of mass (kg m²). vehicle.md: 1.0e5.
    pub pitch_inertia: f64,
    /// Roll inertia about the centre of mass (kg m²). vehicle.md: 1.4e4.
    pub roll_inertia: f64,
    /// Centre of mass `[x, z]` in the design side frame (m). vehicle.md: (0, 1.20).
    pub centre_of_mass: [f64; 2],
    /// Distance between the two track systems' centre planes (m). vehicle.md: 2.80.
    pub gauge: f64,
    /// Gravitational acceleration (m/s²).
    pub gravity: f64,
}

impl Default for HullParams {
    fn default() -> Self {
        Self {
            mass: 26_000.0 + 2.0 * 150.0 + 8.0 * 20.0,
            pitch_inertia: 1.0e5,
            roll_inertia: 1.4e4,
            centre_of_mass: [0.0, 1.20],
            gauge: crate::road::REFERENCE_TRACK_WIDTH,
            gravity: 9.81,
        }
    }
}

/// Road arms, torsion bars, dampers and stops, alike on all six stations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuspensionParams {
    /// Arm pivot relative to its wheel centre in the design position `[x, z]`
    /// (m). vehicle.md: (0.39, 0.225), trailing arms 30° below horizontal.
    pub pivot_offset: [f64; 2],
    /// Road-wheel pair mass (kg). vehicle.md: 110.
    pub wheel_mass: f64,
    /// Road-arm mass, as a uniform rod from pivot to wheel (kg). vehicle.md: 75.
    pub arm_mass: f64,
    /// Torsion-bar stiffness (N m/rad). vehicle.md: 4.0e4.
    pub torsion_stiffness: f64,
    /// Torsion-bar preload torque at the design angle, per station 1 (front)
    /// … 6 (rear), positive pushing the wheel down (N m). *tune*: it holds the
    /// arms at their design angles under the static load.
    pub torsion_preload: [f64; 6],
    /// Torsion-bar damping (N m s/rad). vehicle.md: 500.
    pub torsion_damping: f64,
    /// Shock-absorber damping, at the wheel (N s/m). vehicle.md: 1.8e4.
    pub shock_damping: f64,
    /// Stations 1 … 6 that carry a shock absorber. vehicle.md: 1, 2 and 6.
    pub shock_stations: [bool; 6],
    /// Bump stop: wheel travel up from the design position (m). vehicle.md:
    /// 0.25.
    pub bump_travel: f64,
    /// Rebound stop: wheel travel down from the design position (m).
    /// vehicle.md's 0.25 is out of reach (a 0.45 m arm 30° below horizontal
    /// drops the wheel 0.225 m at most, hanging straight down); 0.15 m is
    /// chosen here.
    pub rebound_travel: f64,
    /// Stop stiffness beyond that travel, at the wheel (N/m).
    pub stop_stiffness: f64,
    /// Stiffness of the bushing that pins each arm (and the idler arm) to the
    /// hull, radial (N/m). Chosen stiff enough to act as a revolute joint
    /// (0.4 mm under a 40 kN load) and soft enough for the 1e-4 s step.
    pub pivot_stiffness: f64,
    /// Damping of that bushing (N s/m).
    pub pivot_damping: f64,
}

impl Default for SuspensionParams {
    fn default() -> Self {
        Self {
            pivot_offset: [0.39, 0.225],
            wheel_mass: 110.0,
            arm_mass: 75.0,
            torsion_stiffness: 4.0e4,
            // From `tensiongym-sim static` (the static solve), rounded.
            torsion_preload: [15117.0, 10709.0, 10184.0, 9005.0, 9754.0, 13781.0],
            torsion_damping: 500.0,
            shock_damping: 1.8e4,
            shock_stations: [true, true, false, false, false, true],
            bump_travel: 0.25,
            rebound_travel: 0.15,
            stop_stiffness: 2.0e7,
            pivot_stiffness: 1.0e8,
            pivot_damping: 2.0e4,
        }
    }
}

/// Masses of the tensioner's moving parts and its stroke stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdlerArmParams {
    /// Idler mass, at the idler centre (kg). vehicle.md: 120.
    pub idler_mass: f64,
    /// Torsion-arm mass, as a uniform rod from P0 to the idler centre (kg).
    /// vehicle.md: 60.
    pub arm_mass: f64,
    /// Stiffness of the stroke end stops beyond θ0 ± Δθmax (N m/rad).
    pub stop_stiffness: f64,
}

impl Default for IdlerArmParams {
    fn default() -> Self {
        Self {
            idler_mass: 120.0,
            arm_mass: 60.0,
            stop_stiffness: 2.0e6,
        }
    }
}

/// The track: a chain of rigid shoes joined by rubber bushings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// Shoes a side. Paper: 84.
    pub shoes: usize,
    /// Shoe mass (kg). Paper: 28.1.
    pub shoe_mass: f64,
    /// Shoe inertia about its centre, in the side plane (kg m²). Paper: 0.12.
    pub shoe_inertia: f64,
    /// Pin-to-pin pitch (m). Paper: 0.1843.
    pub pitch: f64,
    /// e: from the pin line in to the running surface the wheels roll on (m).
    /// *tune*: it sets the pretension.
    pub running_offset: f64,
    /// From the pin line out to the ground face (m). vehicle.md: 0.05.
    pub ground_offset: f64,
    /// Bushing radial stiffness (N/m). vehicle.md: 5e7.
    pub bushing_stiffness: f64,
    /// Bushing radial damping (N s/m). vehicle.md: 2e3.
    pub bushing_damping: f64,
    /// Bushing torsional stiffness (N m/rad). vehicle.md: 500.
    pub bushing_torsion_stiffness: f64,
    /// Bushing torsional damping (N m s/rad). vehicle.md: 10.
    pub bushing_torsion_damping: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            shoes: 84,
            shoe_mass: 28.1,
            shoe_inertia: 0.12,
            pitch: 0.1843,
            // From `tensiongym-sim static` (model version 3: arc teeth, rubber
            // pads); vehicle.md guessed ≈ 0.0125 m.
            running_offset: 0.003655,
            ground_offset: 0.05,
            bushing_stiffness: 5e7,
            bushing_damping: 2e3,
            bushing_torsion_stiffness: 500.0,
            bushing_torsion_damping: 10.0,
        }
    }
}

/// Penalty contacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Wheel or roller on a shoe's running surface, normal stiffness (N/m).
    /// vehicle.md: 2e7.
    pub wheel_stiffness: f64,
    /// Wheel–shoe and tooth–pin damping, as a fraction of critical for a
    /// shoe on the contact's spring. vehicle.md: 0.3.
    pub wheel_damping_ratio: f64,
    /// Sprocket tooth flank on a pin, normal stiffness (N/m). vehicle.md: 5e7.
    pub tooth_stiffness: f64,
    /// Tooth height above the pitch circle: a pin pushed out beyond it has
    /// jumped the tooth (m).
    pub tooth_height: f64,
    /// Flank angle from the radial direction (rad): a loaded pin is pushed
    /// out along the flank by tan(angle) of the load.
    pub flank_angle: f64,
    /// Half-width of a tooth gap's flat bottom, along the pitch circle (m):
    /// the play that lets the pins of a stretched chain (a few mm over the
    /// wrap) seat without climbing the flanks.
    pub tooth_clearance: f64,
    /// Tooth-gap shape: `"notch"` (the V notch above) or `"arcs"`
    /// (`tooth_arcs`).
    pub tooth_profile: ToothProfile,
    /// The arc profile's dimensions, read when `tooth_profile = "arcs"`.
    pub tooth_arcs: ToothArcs,
    /// Shoe ground face on the road, stiffness per contact point (N/m), two
    /// points a shoe. vehicle.md: 1e7.
    pub ground_stiffness: f64,
    /// Ground damping as a fraction of critical for half a shoe on that
    /// spring. vehicle.md: 0.3.
    pub ground_damping_ratio: f64,
    /// Where the two ground points sit along the shoe, ± from its centre (m).
    pub ground_point_offset: f64,
    /// Coulomb friction coefficient of the ground. vehicle.md: 0.8.
    pub friction: f64,
    /// Sliding speed over which friction is regularised: it grows linearly to
    /// its Coulomb value at this speed (m/s). vehicle.md: 0.05.
    pub friction_regularisation: f64,
    /// Ceiling on friction's slope at zero slip, μ F_n / regularisation, per
    /// point (N s/m). Under a heavily loaded point the regularisation widens
    /// so the slope stays below this. Chosen here: 1e5 keeps that stiff
    /// viscous term resolved by the explicit schemes at the 1e-4 s step
    /// (h · slope / m ≈ 0.6 for a shoe's ground point); without it
    /// semi-implicit Euler sustains a 700 Hz rocking of loaded shoes. It acts
    /// from about 6 kN a point, a sixth of a road wheel's static load.
    pub friction_max_slope: f64,
    /// Tangential stiffness of a sticking ground point, for the elastic
    /// friction ([`FrictionUpdate::Elastic`]) (N/m). Mindlin's ratio of
    /// tangential to normal stiffness of an elastic contact, 2(1 − ν)/(2 − ν)
    /// = 0.82 at ν = 0.3 (Mindlin 1949, J. Appl. Mech. 16), times
    /// `ground_stiffness`: 8.2e6.
    pub friction_stiffness: f64,
    /// Guide-horn height: a wheel lifted off the track by more than this is
    /// no longer held on it sideways, and the track counts as derailed (m).
    pub derail_gap: f64,
    /// The running gear's contact laws: `steel` (the wheel and ground
    /// penalties above, the default) or `rubber` (rubber road-wheel tyres
    /// and track pads from `rubber`, [`super::rubber`]).
    pub running_gear: RunningGear,
    /// The tyre and pad rubber, read when `running_gear` is `rubber`.
    pub rubber: RubberParams,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            wheel_stiffness: 2e7,
            wheel_damping_ratio: 0.3,
            tooth_stiffness: 5e7,
            tooth_height: 0.05,
            flank_angle: 15f64.to_radians(),
            tooth_clearance: 0.012,
            tooth_profile: ToothProfile::Arcs,
            tooth_arcs: ToothArcs::default(),
            ground_stiffness: 1e7,
            ground_damping_ratio: 0.3,
            ground_point_offset: 0.075,
            friction: 0.8,
            friction_regularisation: 0.05,
            friction_max_slope: 1e5,
            friction_stiffness: 8.2e6,
            derail_gap: 0.08,
            running_gear: RunningGear::Rubber,
            rubber: RubberParams::default(),
        }
    }
}

/// The sprocket drive and its speed controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriveParams {
    /// Sprocket inertia about its axle, including the final drive reflected
    /// to it (kg m²).
    pub sprocket_inertia: f64,
    /// Torque limit per sprocket (N m). vehicle.md: 40 kN m.
    pub max_torque: f64,
    /// Engine power shared by both sprockets (W). vehicle.md: 735 kW.
    pub max_power: f64,
    /// Speed controller: sprocket torque per m/s of speed error (N m s/m).
    /// Chosen: 4e4, tuned on the rigid line's 15 kg m² sprocket. With the
    /// compliant line it rings the drive against the hull at 10 km/h (8.2
    /// Hz, sprocket speed std 10 %); 2e4 would calm it but overshoots
    /// 30 km/h by 1.3 km/h, 5 s after the start (README, "Drive line").
    pub speed_kp: f64,
    /// Speed controller: sprocket torque per metre of integrated error (N m/m).
    pub speed_ki: f64,
    /// Drive line between the controller and the sprockets: "rigid" or
    /// "compliant" ([`super::drive_line`]).
    pub line: DriveLine,
    /// The compliant drive line's inertias, ratios and final drive.
    pub final_drive: FinalDriveParams,
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            sprocket_inertia: 15.0,
            max_torque: 40e3,
            max_power: 735e3,
            speed_kp: 4e4,
            speed_ki: 1e4,
            line: DriveLine::Compliant,
            final_drive: FinalDriveParams::default(),
        }
    }
}

/// The time-stepping scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Classic fourth-order Runge–Kutta, the paper's scheme.
    Rk4,
    /// Semi-implicit (symplectic) Euler: velocities first, then positions
    /// with the new velocities; one force evaluation a step.
    Symplectic,
}

/// How the ground friction's viscous slope meets the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionUpdate {
    /// The slope s as it is: stable only while h s / m stays below about
    /// one for a shoe's ground point, hence the 1.5e-4 s step limit. The
    /// default up to model version 2.
    Explicit,
    /// Locally implicit: each ground point's slope is s / (1 + 2 h s / m_t),
    /// m_t the shoe's mass seen along the road tangent at the point (its
    /// mass and inertia; both points of a shoe share it, hence the 2). That
    /// is the slope of backward Euler on the friction alone, so a point that
    /// slips stops within the step instead of overshooting, whatever s. It
    /// tends to s as h → 0, and allows steps up to [`MAX_STEP_IMPLICIT`].
    /// It softens the law's slope to about m_t / 2h at 1/3000 s, so its
    /// figures move by up to 14 % from the explicit update's (README, "A
    /// 3.3× larger step").
    Implicit,
    /// Elastic sticking: each ground point in contact carries a tangential
    /// deflection z (m), the slip since it stuck, stepped with the point's
    /// new velocity (z += h v_t, as positions are) and held within the
    /// Coulomb limit |k_t z| ≤ μ F_n, where it slides; the friction is
    /// −(k_t z + c_t v_t) within ±μ F_n, k_t `contact.friction_stiffness`,
    /// c_t the ground's damping. A spring instead of a stiff damper: a point
    /// sticks to within μ F_n / k_t (about 1.5 mm) at any step up to
    /// [`MAX_STEP_IMPLICIT`]. The deflections are state (in snapshots).
    /// The default from model version 3: at 1/3000 s its bench figures are
    /// within 4.1 % of its own at 1e-4 s.
    #[default]
    Elastic,
}

/// The largest step accepted with the implicit friction update (s): the
/// bushings' fastest mode (ω ≈ 3,800 rad/s, linearised from the
/// parameters) is resolved by semi-implicit Euler while ω h < 2.
pub const MAX_STEP_IMPLICIT: f64 = 4e-4;

/// Integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrationParams {
    /// Scheme.
    pub scheme: Scheme,
    /// The ground friction's update: explicit or locally implicit.
    pub friction: FrictionUpdate,
    /// Fixed step (s). Default 1/3000 (30 steps a 0.01 s control period;
    /// the paper's 1e-4 s suits the explicit friction). At least
    /// [`MIN_STEP`]: a simulated second costs 1 / step force evaluations
    /// (RK4: four times that).
    pub step: f64,
    /// Steps between refreshes of the contact-candidate lists. The lists
    /// carry 0.15 m of margin: at 80 km/h a shoe moves 8.9 cm relative to a
    /// wheel in the default 12 steps of 1/3000 s (4 ms).
    pub candidate_refresh: usize,
}

/// The finest integration step accepted (s), 100× finer than the paper's
/// 1e-4 s: a simulated second costs 1 / step force evaluations, so a step
/// typed with the wrong exponent (1e-12) would run for days.
pub const MIN_STEP: f64 = 1e-6;

impl Default for IntegrationParams {
    fn default() -> Self {
        Self {
            scheme: Scheme::Symplectic,
            friction: FrictionUpdate::Elastic,
            step: 1.0 / 3000.0,
            candidate_refresh: 12,
        }
    }
}

impl HullParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("hull.mass", self.mass)?;
        error::positive("hull.pitch_inertia", self.pitch_inertia)?;
        error::positive("hull.roll_inertia", self.roll_inertia)?;
        error::finite("hull.centre_of_mass[0]", self.centre_of_mass[0])?;
        error::finite("hull.centre_of_mass[1]", self.centre_of_mass[1])?;
        error::positive("hull.gauge", self.gauge)?;
        error::positive("hull.gravity", self.gravity)
    }
}

impl SuspensionParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::finite("suspension.pivot_offset[0]", self.pivot_offset[0])?;
        error::finite("suspension.pivot_offset[1]", self.pivot_offset[1])?;
        let arm = (self.pivot_offset[0].powi(2) + self.pivot_offset[1].powi(2)).sqrt();
        if arm < 0.05 {
            return Err(error::out_of_range(
                "suspension.pivot_offset",
                arm,
                "the arm must be at least 0.05 m long",
            ));
        }
        error::positive("suspension.wheel_mass", self.wheel_mass)?;
        error::positive("suspension.arm_mass", self.arm_mass)?;
        error::positive("suspension.torsion_stiffness", self.torsion_stiffness)?;
        for (k, p) in self.torsion_preload.iter().enumerate() {
            error::finite(&format!("suspension.torsion_preload[{k}]"), *p)?;
        }
        error::non_negative("suspension.torsion_damping", self.torsion_damping)?;
        error::non_negative("suspension.shock_damping", self.shock_damping)?;
        error::positive("suspension.bump_travel", self.bump_travel)?;
        error::positive("suspension.rebound_travel", self.rebound_travel)?;
        // The arm model (signs of angles, preload, stops) is that of trailing
        // arms: the pivot ahead of and above the wheel.
        if !(self.pivot_offset[0] > 0.0 && self.pivot_offset[1] > 0.0) {
            return Err(error::out_of_range(
                "suspension.pivot_offset",
                self.pivot_offset[0],
                "only trailing arms are modelled: the pivot must sit ahead of (x > 0) and above (z > 0) the wheel",
            ));
        }
        let drop = arm * (1.0 - self.pivot_offset[1] / arm);
        if self.rebound_travel >= drop {
            return Err(error::out_of_range(
                "suspension.rebound_travel",
                self.rebound_travel,
                format!("the wheel can drop only {drop:.4} m before its arm hangs straight down"),
            ));
        }
        error::positive("suspension.stop_stiffness", self.stop_stiffness)?;
        error::positive("suspension.pivot_stiffness", self.pivot_stiffness)?;
        error::non_negative("suspension.pivot_damping", self.pivot_damping)
    }
}

impl IdlerArmParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("idler_arm.idler_mass", self.idler_mass)?;
        error::positive("idler_arm.arm_mass", self.arm_mass)?;
        error::positive("idler_arm.stop_stiffness", self.stop_stiffness)
    }
}

/// Most shoes a track may have (far below the `u16` the contact candidate
/// lists index them with).
pub const MAX_SHOES: usize = 1000;

impl TrackParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.shoes < 10 {
            return Err(error::out_of_range(
                "track.shoes",
                self.shoes as f64,
                "a loop needs at least 10 shoes",
            ));
        }
        if self.shoes > MAX_SHOES {
            return Err(error::out_of_range(
                "track.shoes",
                self.shoes as f64,
                format!(
                    "at most {MAX_SHOES}: tracked vehicles have about 60–120 a side, and the \
                     work of every physics step grows with the count"
                ),
            ));
        }
        error::positive("track.shoe_mass", self.shoe_mass)?;
        error::positive("track.shoe_inertia", self.shoe_inertia)?;
        error::positive("track.pitch", self.pitch)?;
        error::non_negative("track.running_offset", self.running_offset)?;
        error::non_negative("track.ground_offset", self.ground_offset)?;
        error::positive("track.bushing_stiffness", self.bushing_stiffness)?;
        error::non_negative("track.bushing_damping", self.bushing_damping)?;
        error::positive(
            "track.bushing_torsion_stiffness",
            self.bushing_torsion_stiffness,
        )?;
        error::non_negative(
            "track.bushing_torsion_damping",
            self.bushing_torsion_damping,
        )
    }
}

impl ContactParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("contact.wheel_stiffness", self.wheel_stiffness)?;
        error::non_negative("contact.wheel_damping_ratio", self.wheel_damping_ratio)?;
        error::positive("contact.tooth_stiffness", self.tooth_stiffness)?;
        error::positive("contact.tooth_height", self.tooth_height)?;
        error::non_negative("contact.flank_angle", self.flank_angle)?;
        error::non_negative("contact.tooth_clearance", self.tooth_clearance)?;
        if self.flank_angle >= std::f64::consts::FRAC_PI_2 {
            return Err(error::out_of_range(
                "contact.flank_angle",
                self.flank_angle,
                "must be below π/2 rad",
            ));
        }
        error::positive("contact.ground_stiffness", self.ground_stiffness)?;
        error::non_negative("contact.ground_damping_ratio", self.ground_damping_ratio)?;
        error::non_negative("contact.ground_point_offset", self.ground_point_offset)?;
        error::non_negative("contact.friction", self.friction)?;
        error::positive(
            "contact.friction_regularisation",
            self.friction_regularisation,
        )?;
        error::positive("contact.friction_max_slope", self.friction_max_slope)?;
        error::positive("contact.friction_stiffness", self.friction_stiffness)?;
        error::positive("contact.derail_gap", self.derail_gap)?;
        self.rubber.validate()
    }
}

impl DriveParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("drive.sprocket_inertia", self.sprocket_inertia)?;
        error::positive("drive.max_torque", self.max_torque)?;
        error::positive("drive.max_power", self.max_power)?;
        error::non_negative("drive.speed_kp", self.speed_kp)?;
        error::non_negative("drive.speed_ki", self.speed_ki)?;
        self.final_drive.validate()
    }

    /// With the compliant line, checks that the integration step `step` (s)
    /// resolves the final-drive mode ([`FinalDriveParams::check_step`]).
    pub fn check_step(&self, step: f64) -> Result<(), ParamError> {
        match self.line {
            DriveLine::Rigid => Ok(()),
            DriveLine::Compliant => self.final_drive.check_step(self.sprocket_inertia, step),
        }
    }
}

impl IntegrationParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("integration.step", self.step)?;
        if self.step < MIN_STEP {
            return Err(error::out_of_range(
                "integration.step",
                self.step,
                format!(
                    "below {MIN_STEP:e} s (100× finer than the paper's 1e-4 s): a simulated second \
                     costs 1 / step force evaluations, {:.0e} at this step",
                    1.0 / self.step
                ),
            ));
        }
        // Measured on this model with the defaults: above these steps the
        // loaded shoes' rocking on the regularised ground friction is no
        // longer resolved and the vehicle does not settle.
        let limit = match (self.friction, self.scheme) {
            (FrictionUpdate::Explicit, Scheme::Symplectic) => 1.5e-4,
            (FrictionUpdate::Explicit, Scheme::Rk4) => 2e-4,
            (FrictionUpdate::Implicit | FrictionUpdate::Elastic, _) => MAX_STEP_IMPLICIT,
        };
        if self.step > limit {
            return Err(error::out_of_range(
                "integration.step",
                self.step,
                format!(
                    "above {limit} s this scheme does not resolve the stiff ground-friction and \
                     contact modes (see integration.friction and contact.friction_max_slope)"
                ),
            ));
        }
        if self.candidate_refresh == 0 {
            return Err(error::out_of_range(
                "integration.candidate_refresh",
                0.0,
                "must be at least 1 step",
            ));
        }
        Ok(())
    }
}
