//! Tensioners that look only at the first road wheel (station 1, the one
//! next to the idler): the M1A1-style road-wheel link and a Huh-style
//! estimated-tension controller. Both reduce the first arm's motion to what
//! it does to the envelope, from the envelope's sensitivities at the design
//! position, and hand an idler-angle reference to the idler servo.

use env_core::Side;
use env_core::control::{ControlContext, TensionerController};
use env_core::envelope::EnvelopeError;
use env_core::hydraulics::Valve;
use env_core::vehicle::{SIDES, Vehicle};
use nalgebra::Vector2;

use env_core::control::servo::{IdlerServo, TUNED};

/// The envelope's sensitivities at the design position (central
/// differences of eqs 10–17 over ±0.01 rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensitivities {
    /// ∂L/∂φ1, to the first road arm's angle, wheel down positive (m/rad).
    pub first_arm: f64,
    /// ∂L/∂θ, to the idler-arm angle (m/rad).
    pub idler: f64,
}

impl Sensitivities {
    /// Of `vehicle`'s geometry.
    pub fn of(vehicle: &Vehicle) -> Result<Self, EnvelopeError> {
        let p = vehicle.params();
        let com = Vector2::new(p.hull.centre_of_mass[0], p.hull.centre_of_mass[1]);
        let t = &p.tensioner;
        let gear = &p.running_gear;
        let wheels = |phi: f64| {
            let mut w = gear.design_road_wheels();
            let a = vehicle.arm_design_angle + phi;
            w[0] = com
                + vehicle.arm_pivots[0]
                + vehicle.road_arm.length * Vector2::new(a.cos(), a.sin());
            w
        };
        let d = 0.01;
        let length = |phi: f64, theta: f64| -> Result<f64, EnvelopeError> {
            Ok(gear.envelope(t, &wheels(phi), theta)?.length)
        };
        Ok(Self {
            first_arm: (length(d, t.theta0)? - length(-d, t.theta0)?) / (2.0 * d),
            idler: (length(0.0, t.theta0 + d)? - length(0.0, t.theta0 - d)?) / (2.0 * d),
        })
    }

    /// The idler angle change that undoes a first-arm angle change:
    /// −(∂L/∂φ1) / (∂L/∂θ) (rad/rad).
    pub fn link_ratio(&self) -> f64 {
        -self.first_arm / self.idler
    }
}

/// The M1A1-style road-wheel link: the idler angle is the fixed function
/// θ* = θ0 + G φ1 of the first road arm's angle φ1 (from design), with
/// G = −(∂L/∂φ1)/(∂L/∂θ), the ratio that holds L to first order as that one
/// wheel moves; the idler servo stands in for the mechanical link.
#[derive(Debug, Clone)]
pub struct Link {
    servo: IdlerServo,
    theta0: f64,
    /// G (rad/rad).
    pub ratio: f64,
}

impl Link {
    /// The link of `vehicle`.
    pub fn new(vehicle: &Vehicle) -> Result<Self, EnvelopeError> {
        Ok(Self {
            servo: IdlerServo::new(vehicle, [TUNED; 2]),
            theta0: vehicle.params().tensioner.theta0,
            ratio: Sensitivities::of(vehicle)?.link_ratio(),
        })
    }

    /// θ* for first-arm angle `phi` (rad).
    pub fn reference(&self, phi: f64) -> f64 {
        self.theta0 + self.ratio * phi
    }
}

fn first_arm(context: &ControlContext<'_>, side: Side) -> f64 {
    context.arm_angle(side, 1).unwrap_or(0.0)
}

impl TensionerController for Link {
    fn valves(&mut self, context: &ControlContext<'_>) -> [Valve; 2] {
        SIDES.map(|side| {
            let reference = self.reference(first_arm(context, side));
            Valve::Open {
                spool_command: self.servo.spool(context, side, reference, 0.0),
            }
        })
    }
}

/// Huh-style estimated-tension control (after the idea of Huh et al. 2004,
/// whose paper is not available here; this is our reading of it). Only the
/// first road wheel's arm and the idler are sensed:
///
/// - estimate: T̂ = T_set + k_loop [(∂L/∂φ1) φ1 + (∂L/∂θ)(θ − θ0)], the
///   pretension plus the loop's stiffness times the envelope change that
///   the first wheel and the idler make, low-passed with `filter` seconds
///   (the arm sensor's noise in a real vehicle); k_loop = bushing stiffness
///   / shoes, the chain's stiffness per metre of loop length;
/// - control: a PI on T̂ − T_set moves the idler reference,
///   θ* = θ0 + Kp (T̂ − T_set) + Ki ∫ (T̂ − T_set) dt, and the idler servo
///   tracks it. Kp = −1 / (k_loop ∂L/∂θ) undoes half of an estimated
///   error at once; the integral takes out the rest in `integral_time`.
///
/// What it cannot see: the other five wheels, and any tension that the
/// road or the drive puts in the track.
#[derive(Debug, Clone)]
pub struct HuhEstimated {
    servo: IdlerServo,
    sens: Sensitivities,
    theta0: f64,
    /// k_loop (N/m).
    loop_stiffness: f64,
    /// Estimate filter time constant (s).
    pub filter: f64,
    /// Integral time of the tension PI (s).
    pub integral_time: f64,
    /// Filtered estimate of T̂ − T_set per side (N).
    excess: [f64; 2],
    /// ∫ (T̂ − T_set) dt per side (N s).
    integral: [f64; 2],
    step: f64,
}

impl HuhEstimated {
    /// The controller of `vehicle`, holding its rest tension.
    pub fn new(vehicle: &Vehicle) -> Result<Self, EnvelopeError> {
        let p = vehicle.params();
        Ok(Self {
            servo: IdlerServo::new(vehicle, [TUNED; 2]),
            sens: Sensitivities::of(vehicle)?,
            theta0: p.tensioner.theta0,
            loop_stiffness: p.track.bushing_stiffness / p.track.shoes as f64,
            filter: 0.05,
            integral_time: 0.2,
            excess: [0.0; 2],
            integral: [0.0; 2],
            step: p.integration.step,
        })
    }

    /// The filtered estimate of T̂ − T_set, left then right (N).
    pub fn estimated_excess(&self) -> [f64; 2] {
        self.excess
    }
}

impl TensionerController for HuhEstimated {
    fn valves(&mut self, context: &ControlContext<'_>) -> [Valve; 2] {
        // ∂L/∂θ < 0 here, so Kp > 0: a high estimate turns the arm to a
        // larger θ, which shortens the envelope. Signed, so that another
        // geometry stays negative feedback.
        let kp = -1.0 / (self.loop_stiffness * self.sens.idler);
        let alpha = self.step / (self.filter + self.step);
        SIDES.map(|side| {
            let s = side as usize;
            let envelope_change = self.sens.first_arm * first_arm(context, side)
                + self.sens.idler * (context.idler_angle(side) - self.theta0);
            let raw = self.loop_stiffness * envelope_change;
            self.excess[s] += alpha * (raw - self.excess[s]);
            self.integral[s] += self.excess[s] * self.step;
            let reference =
                self.theta0 + kp * (self.excess[s] + self.integral[s] / self.integral_time);
            Valve::Open {
                spool_command: self.servo.spool(context, side, reference, 0.0),
            }
        })
    }
}
