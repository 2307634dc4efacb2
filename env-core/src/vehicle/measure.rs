//! What the vehicle's state says, in SI units: the quantities listed under
//! "Measurements" in DESIGN.md. Pure functions of the state (and of one
//! probing force evaluation, for forces and accelerations).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::data::{Data, Probe};
use super::forces::IDLER_CIRCLE;
use super::layout::{HULL_PITCH, HULL_ROLL, HULL_X, HULL_Z};
use super::{SIDES, Vehicle};
use crate::Side;
use crate::ride::RideIntegrals;
use crate::running_gear::{ROAD_WHEELS, ROLLERS};

type V2 = Vector2<f64>;

/// Upper spans whose tension is reported: sprocket | roller 1 | … | roller 4 |
/// idler.
pub const UPPER_SPANS: usize = ROLLERS + 1;

/// A road wheel whose gap to the track exceeds this is out of contact (m).
pub const CONTACT_GAP: f64 = 1e-3;

/// Measurements of one track system.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SideMeasurements {
    /// L, the wheel envelope perimeter from the wheels' current positions in
    /// the hull frame and the idler-arm angle (m, eqs 10–17).
    pub envelope_length: f64,
    /// L − L0 (m).
    pub envelope_error: f64,
    /// θref, the arm angle that would restore L0 (rad); NaN when no angle
    /// in the travel does.
    pub theta_ref: f64,
    /// θ, idler-arm angle from the hull's +x (rad).
    pub idler_angle: f64,
    /// dθ/dt (rad/s).
    pub idler_rate: f64,
    /// L1, cylinder length (m, eq. 1).
    pub cylinder_length: f64,
    /// l_ef, the cylinder's lever about P0 (m, eq. 4).
    pub lever: f64,
    /// p_L, load pressure (Pa).
    pub load_pressure: f64,
    /// F_p, cylinder force (N, eq. 7).
    pub cylinder_force: f64,
    /// Spool displacement acting now (m).
    pub spool: f64,
    /// Road-arm angles from their design angles, stations 1 … 6, positive
    /// with the wheel moving down (rad).
    pub arm_angles: [f64; ROAD_WHEELS],
    /// Their rates (rad/s).
    pub arm_rates: [f64; ROAD_WHEELS],
    /// Tension of the five upper spans, sprocket | roller 1 | … | idler: the
    /// mean chain-wise bushing force over the joints in the middle 60 % of
    /// each span (N).
    pub span_tensions: [f64; UPPER_SPANS],
    /// Tension of the lower run between road wheels 3 and 4, likewise (N).
    pub lower_tension: f64,
    /// Chain length: the sum of the distances between successive pins (m).
    pub chain_length: f64,
    /// Gap between each road wheel's rim and the nearest running surface (m;
    /// negative is contact penetration).
    pub wheel_gaps: [f64; ROAD_WHEELS],
    /// Whether each road wheel touches the track (gap below [`CONTACT_GAP`]).
    pub wheel_contact: [bool; ROAD_WHEELS],
    /// Gap between the idler and the track (m).
    pub idler_gap: f64,
    /// Pins seated in a sprocket tooth gap.
    pub engaged_pins: usize,
    /// Pins riding on a tooth tip instead of in a gap: the sprocket has
    /// lost engagement there (a tooth disengagement).
    pub pins_on_tips: usize,
    /// Pins the teeth push on (non-zero contact force).
    pub loaded_pins: usize,
    /// Torque the track puts on the sprocket (N m).
    pub sprocket_torque: f64,
    /// Peel-off: some road wheel is out of contact with the track.
    pub peel_off: bool,
    /// Derailment: a road wheel or the idler has lifted off the track by more
    /// than the guide horns' height (`contact.derail_gap`), so that nothing
    /// holds the track on the wheels sideways (the planar model cannot show
    /// the sideways slip itself).
    pub derailed: bool,
    /// Ground force on this track, (x, z) (N).
    pub ground_force: [f64; 2],
}

/// Measurements of the whole vehicle.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Measurements {
    /// Left, then right.
    pub sides: [SideMeasurements; 2],
    /// Hull forward speed (m/s).
    pub speed: f64,
    /// Hull centre-of-mass x (m).
    pub x: f64,
    /// Heave: the centre of mass's height above its design height (m).
    pub heave: f64,
    /// Pitch, nose up (rad).
    pub pitch: f64,
    /// Pitch rate (rad/s).
    pub pitch_rate: f64,
    /// Roll, left side up (rad).
    pub roll: f64,
    /// Vertical acceleration of the centre of mass (m/s²).
    pub vertical_acceleration: f64,
    /// Integrals of the ISO 2631-1 W_k-weighted vertical acceleration of
    /// the centre of mass since the run began, from every physics step
    /// ([`crate::ride`]); filled by [`super::run::Run::measure`], zero from
    /// [`Vehicle::measure`], which sees no history.
    pub ride: RideIntegrals,
}

impl Vehicle {
    /// Measures `data` now: probes it ([`Vehicle::probe`]) and reads the
    /// state, its rates and what the probe found.
    pub fn measure(&self, data: &mut Data) -> Measurements {
        self.probe(data);
        let (y, dy, probe) = (data.state(), data.rates(), data.probe());
        let layout = self.layout();
        let nq = layout.nq();
        let (q, v) = (&y[..nq], &y[nq..2 * nq]);
        let p = self.params();
        let com = V2::new(p.hull.centre_of_mass[0], p.hull.centre_of_mass[1]);
        let sides = SIDES.map(|side| self.measure_side(side, y, probe));
        Measurements {
            sides,
            speed: v[HULL_X],
            x: q[HULL_X],
            heave: q[HULL_Z] - com.y,
            pitch: q[HULL_PITCH],
            pitch_rate: v[HULL_PITCH],
            roll: q[HULL_ROLL],
            vertical_acceleration: dy[nq + HULL_Z],
            ride: RideIntegrals::default(),
        }
    }

    /// Road-wheel centres of `side` in the hull frame (design side-frame
    /// coordinates, m), station 1 … 6.
    pub fn wheel_centres_in_hull_frame(&self, y: &[f64], side: Side) -> [V2; ROAD_WHEELS] {
        let q = &y[..self.layout().nq()];
        let [ax, az, aa] = self.layout().arms(side);
        let arm = &self.road_arm;
        std::array::from_fn(|k| {
            let dir = V2::new(q[aa + k].cos(), q[aa + k].sin());
            let centre = V2::new(q[ax + k], q[az + k]) + (arm.length - arm.pivot_to_cm) * dir;
            self.to_design_frame(q, side, centre)
        })
    }

    /// World → hull frame (design side-frame coordinates) for `side`.
    fn to_design_frame(&self, q: &[f64], side: Side, point: V2) -> V2 {
        let p = self.params();
        let half_gauge = 0.5 * p.hull.gauge * super::side_sign(side);
        let origin = V2::new(q[HULL_X], q[HULL_Z] + half_gauge * q[HULL_ROLL].sin());
        let (s, c) = q[HULL_PITCH].sin_cos();
        let r = point - origin;
        V2::new(c * r.x + s * r.y, -s * r.x + c * r.y)
            + V2::new(p.hull.centre_of_mass[0], p.hull.centre_of_mass[1])
    }

    fn measure_side(&self, side: Side, y: &[f64], probe: &Probe) -> SideMeasurements {
        let layout = self.layout();
        let nq = layout.nq();
        let (q, v) = (&y[..nq], &y[nq..2 * nq]);
        let p = self.params();
        let s = side as usize;
        let t = &p.tensioner;
        let pitch = q[HULL_PITCH];

        let [_, _, aa] = layout.arms(side);
        let wheels = self.wheel_centres_in_hull_frame(y, side);
        let mut arm_angles = [0.0; ROAD_WHEELS];
        let mut arm_rates = [0.0; ROAD_WHEELS];
        for k in 0..ROAD_WHEELS {
            arm_angles[k] = q[aa + k] - pitch - self.arm_design_angle;
            arm_rates[k] = v[aa + k] - v[HULL_PITCH];
        }
        let [_, _, ia] = layout.idler(side);
        let theta = q[ia] - pitch;
        let envelope_length = p
            .running_gear
            .envelope(t, &wheels, theta)
            .map_or(f64::NAN, |e| e.length);
        let theta_ref = p
            .running_gear
            .theta_ref(t, &wheels, self.l0)
            .unwrap_or(f64::NAN);

        // Pins (joint midpoints) in the hull frame, and the tension along the
        // chain at each.
        let [sx, sz, sa] = layout.shoes(side);
        let n = layout.shoes;
        let half_pitch = 0.5 * p.track.pitch;
        // Joints (pin midpoints) in the world, where the bushing forces are,
        // and in the hull frame, where the spans are.
        let world_joints: Vec<V2> = (0..n)
            .map(|i| {
                let j = (i + 1) % n;
                let front = V2::new(q[sx + i], q[sz + i])
                    + half_pitch * V2::new(q[sa + i].cos(), q[sa + i].sin());
                let rear = V2::new(q[sx + j], q[sz + j])
                    - half_pitch * V2::new(q[sa + j].cos(), q[sa + j].sin());
                0.5 * (front + rear)
            })
            .collect();
        let joints: Vec<V2> = world_joints
            .iter()
            .map(|&w| self.to_design_frame(q, side, w))
            .collect();
        let chain_length = (0..n)
            .map(|i| (joints[(i + 1) % n] - joints[i]).norm())
            .sum();
        let tension = |i: usize| {
            let along = (world_joints[(i + 1) % n] - world_joints[(i + n - 1) % n]).normalize();
            probe.bushing_force[s]
                .get(i)
                .map_or(f64::NAN, |f| f.dot(&along))
        };
        // A span's tension: the mean chain-wise bushing force over the joints
        // on the run (upper or lower) within the middle 60 % of the span's x
        // range, clear of the wheels at its ends; the mean filters the
        // shoe-by-shoe ripple of a single joint.
        let gear = &p.running_gear;
        let split = 0.5 * (gear.roller_centres[0][1] + gear.road_wheel_centres[0][1]);
        let span_tension = |a: f64, b: f64, upper: bool| {
            let (lo, hi) = (a.min(b), a.max(b));
            let (lo, hi) = (lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo));
            let (sum, count) = (0..n)
                .filter(|&i| (joints[i].y > split) == upper && joints[i].x > lo && joints[i].x < hi)
                .fold((0.0, 0usize), |(s, c), i| (s + tension(i), c + 1));
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        };
        let mut stations = vec![gear.sprocket_centre[0]];
        stations.extend(gear.roller_centres.iter().map(|c| c[0]));
        stations.push(t.idler_centre(t.theta0).x);
        let mut span_tensions = [f64::NAN; UPPER_SPANS];
        for (k, pair) in stations.windows(2).enumerate() {
            span_tensions[k] = span_tension(pair[0], pair[1], true);
        }
        let lower_tension = span_tension(
            gear.road_wheel_centres[2][0],
            gear.road_wheel_centres[3][0],
            false,
        );

        let mut wheel_gaps = [f64::INFINITY; ROAD_WHEELS];
        wheel_gaps.copy_from_slice(&probe.wheel_gap[s][..ROAD_WHEELS]);
        let wheel_contact = wheel_gaps.map(|g| g < CONTACT_GAP);
        let idler_gap = probe.wheel_gap[s][IDLER_CIRCLE];
        let derail = p.contact.derail_gap;
        let load_pressure = p.hydraulics.load_pressure(y[layout.oil_column(side)]);
        SideMeasurements {
            envelope_length,
            envelope_error: envelope_length - self.l0,
            theta_ref,
            idler_angle: theta,
            idler_rate: v[ia] - v[HULL_PITCH],
            cylinder_length: t.cylinder_length(theta),
            lever: t.lever(theta),
            load_pressure,
            cylinder_force: p.hydraulics.cylinder_force(load_pressure),
            spool: probe.spool[s],
            arm_angles,
            arm_rates,
            span_tensions,
            lower_tension,
            chain_length,
            wheel_gaps,
            wheel_contact,
            idler_gap,
            engaged_pins: probe.engaged_pins[s],
            pins_on_tips: probe.pins_on_tips[s],
            loaded_pins: probe.loaded_pins[s],
            sprocket_torque: probe.sprocket_torque[s],
            peel_off: wheel_contact.iter().any(|c| !c),
            derailed: wheel_gaps.iter().any(|g| *g > derail) || idler_gap > derail,
            ground_force: [probe.ground_force[s].x, probe.ground_force[s].y],
        }
    }
}
