//! The physics-rate controller interface.

mod common;

use env_core::Side;
use env_core::control::{ControlContext, Locked, TensionerController};
use env_core::hydraulics::Valve;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::params::Scheme;
use env_core::vehicle::run::Run;

/// Holds θ0 with a proportional valve plus the leakage bias.
struct HoldTheta0 {
    gain: f64,
}

impl TensionerController for HoldTheta0 {
    fn valves(&mut self, c: &ControlContext<'_>) -> [Valve; 2] {
        let p = c.vehicle.params();
        [Side::Left, Side::Right].map(|side| Valve::Open {
            spool_command: p.hydraulics.holding_spool(c.load_pressure(side))
                + self.gain * (c.idler_angle(side) - p.tensioner.theta0),
        })
    }
}

fn spec() -> ScenarioSpec {
    ScenarioSpec::flat(20.0, 3.0)
}

/// Opens both valves by a fixed spool.
struct Constant(f64);

impl TensionerController for Constant {
    fn valves(&mut self, _: &ControlContext<'_>) -> [Valve; 2] {
        [Valve::Open {
            spool_command: self.0,
        }; 2]
    }
}

#[test]
fn a_controller_sets_the_valves_for_the_step() {
    // Through the controller or set by hand, the same valves give the same
    // run, bit for bit; and an open valve is not the locked one.
    let mut a = Run::new(common::params(Scheme::Symplectic, 1e-4), &spec()).unwrap();
    let (mut b, mut locked) = (a.clone(), a.clone());
    b.valve = [Valve::Open {
        spool_command: 2e-3,
    }; 2];
    for _ in 0..5000 {
        a.step_with(&mut Constant(2e-3)).unwrap();
        b.step().unwrap();
        locked.step_with(&mut Locked).unwrap();
    }
    assert_ne!(a.data().state(), locked.data().state());
    assert_eq!(common::state_bits(&a), common::state_bits(&b));
}

#[test]
fn the_context_reads_the_state_the_measurements_do() {
    let mut run = Run::new(common::params(Scheme::Symplectic, 1e-4), &spec()).unwrap();
    for _ in 0..3000 {
        run.step().unwrap();
    }
    let m = run.measure();
    let vehicle = run.vehicle().clone();
    let c = ControlContext {
        vehicle: &vehicle,
        state: run.data().state(),
        time: run.data().time(),
        step: 1e-4,
    };
    for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
        assert_eq!(c.idler_angle(side), m.sides[s].idler_angle);
        assert_eq!(c.load_pressure(side), m.sides[s].load_pressure);
        assert_eq!(c.arm_angle(side, 3), Some(m.sides[s].arm_angles[2]));
        assert_eq!(c.arm_angle(side, 0), None);
        assert_eq!(c.arm_angle(side, 7), None);
        let theta_ref = c.theta_ref(side).unwrap();
        assert!((theta_ref - m.sides[s].theta_ref).abs() < 1e-12);
    }
}

#[test]
fn a_controller_that_holds_theta0_holds_it_better_than_the_locked_valve() {
    let drift = |controller: &mut dyn TensionerController| {
        let mut run = Run::new(common::params(Scheme::Symplectic, 1e-4), &spec()).unwrap();
        let theta0 = run.vehicle().params().tensioner.theta0;
        // Mean of θ − θ0 over the last second: the slow drift a servo
        // removes (the 30 Hz shoe-passing ripple is beyond its bandwidth).
        let (mut sum, mut count) = (0.0, 0);
        let mut k = 0;
        while !run.finished() {
            run.step_with(controller).unwrap();
            k += 1;
            if k % 100 == 0 && run.data().time() > 2.0 {
                sum += run.measure().sides[0].idler_angle - theta0;
                count += 1;
            }
        }
        (sum / count as f64).abs()
    };
    let (locked, held) = (drift(&mut Locked), drift(&mut HoldTheta0 { gain: 5e-3 }));
    eprintln!("mean |θ − θ0| over the last second: locked {locked:.4e} rad, held {held:.4e} rad");
    assert!(
        held < 0.5 * locked,
        "held {held} rad vs locked {locked} rad"
    );
}
