//! The running gear's layout in the side plane: where the sprocket, road
//! wheels, idler and support rollers sit, and the envelope loop they form.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::envelope::{self, Circle, Envelope, EnvelopeError, Role};
use crate::error::{self, ParamError};
use crate::tensioner::TensionerParams;

/// Number of road wheels a side.
pub const ROAD_WHEELS: usize = 6;
/// Number of support rollers a side.
pub const ROLLERS: usize = 4;

/// Wheel positions and radii of one track system in the design position, in
/// the side frame of `vehicle.md` (x forward, z up, origin under the middle of
/// the road-wheel group on the track's running surface). `Default` is the
/// reference vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunningGearParams {
    /// Sprocket centre `[x, z]` (m); rear drive.
    pub sprocket_centre: [f64; 2],
    /// Sprocket pitch radius (m), p / (2 sin(π/11)) for 11 teeth.
    pub sprocket_radius: f64,
    /// Sprocket teeth. vehicle.md: 11.
    pub sprocket_teeth: usize,
    /// Road-wheel centres `[x, z]` in the design position, wheel 1 (front) to
    /// wheel 6 (rear) (m).
    pub road_wheel_centres: [[f64; 2]; ROAD_WHEELS],
    /// Road-wheel running radius (m).
    pub road_wheel_radius: f64,
    /// Idler running radius (m); its centre is on the tensioner arm.
    pub idler_radius: f64,
    /// Support-roller centres `[x, z]`, roller 1 (rear, by the sprocket) to
    /// roller 4 (front) (m).
    pub roller_centres: [[f64; 2]; ROLLERS],
    /// Support-roller running radius (m).
    pub roller_radius: f64,
}

impl Default for RunningGearParams {
    fn default() -> Self {
        Self {
            sprocket_centre: [-3.30, 0.86],
            sprocket_radius: 0.327,
            sprocket_teeth: 11,
            road_wheel_centres: [
                [2.15, 0.33],
                [1.29, 0.33],
                [0.43, 0.33],
                [-0.43, 0.33],
                [-1.29, 0.33],
                [-2.15, 0.33],
            ],
            road_wheel_radius: 0.33,
            idler_radius: 0.32,
            roller_centres: [[-2.00, 1.13], [-0.68, 1.13], [0.68, 1.13], [2.00, 1.13]],
            roller_radius: 0.125,
        }
    }
}

/// Index of each part in the loop that [`RunningGearParams::loop_circles`]
/// builds: sprocket, road wheels 6 … 1, idler, rollers 4 … 1.
pub mod loop_index {
    use super::{ROAD_WHEELS, ROLLERS};
    /// The sprocket.
    pub const SPROCKET: usize = 0;
    /// Road wheel `k` (1 = front … 6 = rear).
    pub const fn road_wheel(k: usize) -> usize {
        1 + ROAD_WHEELS - k
    }
    /// The idler.
    pub const IDLER: usize = 1 + ROAD_WHEELS;
    /// Support roller `k` (1 = rear … 4 = front).
    pub const fn roller(k: usize) -> usize {
        IDLER + 1 + ROLLERS - k
    }
    /// Circles in the loop.
    pub const LEN: usize = 2 + ROAD_WHEELS + ROLLERS;
}

impl RunningGearParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        error::finite("running_gear.sprocket_centre[0]", self.sprocket_centre[0])?;
        error::finite("running_gear.sprocket_centre[1]", self.sprocket_centre[1])?;
        error::positive("running_gear.sprocket_radius", self.sprocket_radius)?;
        if self.sprocket_teeth < 3 {
            return Err(error::out_of_range(
                "running_gear.sprocket_teeth",
                self.sprocket_teeth as f64,
                "a sprocket needs at least 3 teeth",
            ));
        }
        for (k, c) in self.road_wheel_centres.iter().enumerate() {
            error::finite(&format!("running_gear.road_wheel_centres[{k}][0]"), c[0])?;
            error::finite(&format!("running_gear.road_wheel_centres[{k}][1]"), c[1])?;
        }
        error::positive("running_gear.road_wheel_radius", self.road_wheel_radius)?;
        error::positive("running_gear.idler_radius", self.idler_radius)?;
        for (k, c) in self.roller_centres.iter().enumerate() {
            error::finite(&format!("running_gear.roller_centres[{k}][0]"), c[0])?;
            error::finite(&format!("running_gear.roller_centres[{k}][1]"), c[1])?;
        }
        error::positive("running_gear.roller_radius", self.roller_radius)?;
        Ok(())
    }

    /// The envelope loop, counter-clockwise: sprocket, road wheels rear to
    /// front at `road_wheel_centres` (front to rear, as in the params; m),
    /// the idler at `idler_centre` (m), rollers front to rear. Index it with
    /// [`loop_index`].
    pub fn loop_circles(
        &self,
        road_wheel_centres: &[Vector2<f64>; ROAD_WHEELS],
        idler_centre: Vector2<f64>,
    ) -> [Circle; loop_index::LEN] {
        let guide = |c: Vector2<f64>, r: f64| Circle {
            centre: c,
            radius: r,
            role: Role::Guide,
        };
        let mut circles = [guide(idler_centre, self.idler_radius); loop_index::LEN];
        circles[loop_index::SPROCKET] =
            Circle::new(self.sprocket_centre, self.sprocket_radius, Role::Guide);
        for k in 1..=ROAD_WHEELS {
            circles[loop_index::road_wheel(k)] = Circle {
                centre: road_wheel_centres[k - 1],
                radius: self.road_wheel_radius,
                role: Role::RoadWheel,
            };
        }
        for k in 1..=ROLLERS {
            circles[loop_index::roller(k)] =
                Circle::new(self.roller_centres[k - 1], self.roller_radius, Role::Guide);
        }
        circles
    }

    /// The road-wheel centres of the design position (m).
    pub fn design_road_wheels(&self) -> [Vector2<f64>; ROAD_WHEELS] {
        self.road_wheel_centres.map(|c| Vector2::new(c[0], c[1]))
    }

    /// The envelope with the road wheels at `road_wheel_centres` and the
    /// tensioner arm at `theta` (rad).
    pub fn envelope(
        &self,
        tensioner: &TensionerParams,
        road_wheel_centres: &[Vector2<f64>; ROAD_WHEELS],
        theta: f64,
    ) -> Result<Envelope, EnvelopeError> {
        envelope::envelope(&self.loop_circles(road_wheel_centres, tensioner.idler_centre(theta)))
    }

    /// θref (rad): the arm angle within the tensioner's travel at which the
    /// envelope with the road wheels at `road_wheel_centres` has length
    /// `target` (m), eq. 17.
    pub fn theta_ref(
        &self,
        tensioner: &TensionerParams,
        road_wheel_centres: &[Vector2<f64>; ROAD_WHEELS],
        target: f64,
    ) -> Result<f64, EnvelopeError> {
        let (lo, hi) = tensioner.theta_range();
        envelope::solve_theta(
            |theta| Ok(self.envelope(tensioner, road_wheel_centres, theta)?.length),
            target,
            lo,
            hi,
        )
    }
}
