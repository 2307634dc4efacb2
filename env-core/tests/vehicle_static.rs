//! The settled vehicle against vehicle.md's static targets.

mod common;

use std::sync::Arc;

use env_core::road;
use env_core::vehicle::rubber::RunningGear;
use env_core::vehicle::settle;
use env_core::vehicle::{Data, Inputs, SIDES, Vehicle};

#[test]
fn settled_vehicle_meets_the_static_targets() {
    meets_the_static_targets(&common::reference_vehicle());
}

/// The same targets with model version 2's steel running gear and its own
/// rest state, on version 3's tuned preloads and e (tuned with rubber).
#[test]
fn settled_steel_vehicle_meets_the_static_targets() {
    let mut p = env_core::VehicleParams::default();
    p.contact.running_gear = RunningGear::Steel;
    meets_the_static_targets(&Vehicle::new(p).unwrap());
}

/// Model version 2's reference vehicle, with its own tune.
#[test]
fn model_version_2_meets_the_static_targets() {
    meets_the_static_targets(&Vehicle::new(env_core::VehicleParams::model_version_2()).unwrap());
}

fn meets_the_static_targets(vehicle: &Vehicle) {
    let y = vehicle.rest_state().unwrap();
    let m = settle::measure_state(vehicle, y).unwrap();
    let weight = vehicle.total_mass() * vehicle.params().hull.gravity;
    let ground: f64 = m.sides.iter().map(|s| s.ground_force[1]).sum();
    assert!(
        (ground / weight - 1.0).abs() < 0.005,
        "ground {ground} N, weight {weight} N"
    );
    for s in &m.sides {
        for (k, a) in s.arm_angles.iter().enumerate() {
            assert!(
                a.to_degrees().abs() < 0.5,
                "arm {} at {:.3}° from design",
                k + 1,
                a.to_degrees()
            );
        }
        for (k, t) in s.span_tensions.iter().enumerate() {
            assert!(
                (t / 30e3 - 1.0).abs() < 0.10,
                "span {} tension {t} N",
                k + 1
            );
        }
        assert!(
            s.envelope_error.abs() < 0.005,
            "L − L0 = {}",
            s.envelope_error
        );
        assert!(
            s.wheel_contact.iter().all(|&c| c),
            "every road wheel on the track: {:?}",
            s.wheel_gaps
        );
        assert!(!s.derailed && !s.peel_off);
    }
    // Both sides alike on flat ground.
    assert!((m.sides[0].load_pressure - m.sides[1].load_pressure).abs() < 1e3);
}

#[test]
fn settled_vehicle_stays_put_for_a_second() {
    // Locked tensioners and the parking brake on the sprockets, as in the
    // settle (on a friction law with no sticking, nothing else stops the
    // slow creep of the chain towards the bottom of its cogging).
    let vehicle = common::reference_vehicle();
    let y0 = vehicle.rest_state().unwrap().to_vec();
    let mut data = Data::new(&vehicle, Arc::new(road::flat(100.0).unwrap()), y0.clone()).unwrap();
    let layout = vehicle.layout();
    let h = vehicle.params().integration.step;
    let brake = settle::parking_brake(&vehicle, &y0).unwrap();
    let mut worst: f64 = 0.0;
    let translational: Vec<usize> = {
        let mut v = vec![0, 1];
        for side in SIDES {
            let [sx, sz, _] = layout.shoes(side);
            v.extend((0..layout.shoes).flat_map(|i| [sx + i, sz + i]));
            let [ax, az, _] = layout.arms(side);
            v.extend((0..6).flat_map(|k| [ax + k, az + k]));
        }
        v
    };
    for _ in 0..(1.0 / h) as usize {
        data.inputs = Inputs {
            drive_torque: brake.torques(layout, data.state()),
            ..Inputs::default()
        };
        vehicle.step(&mut data).unwrap();
        let y = data.state();
        for &i in &translational {
            worst = worst.max((y[i] - y0[i]).abs());
        }
    }
    assert!(worst < 1e-4, "moved by {worst} m over 1 s");
}
