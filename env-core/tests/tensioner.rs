//! Tensioner kinematics (eqs 1–4, 18) against independent re-computations.

use env_core::ParamError;
use env_core::tensioner::TensionerParams;

fn cross(a: nalgebra::Vector2<f64>, b: nalgebra::Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

#[test]
fn reference_values_match_vehicle_md() {
    // vehicle.md: L1 ≈ 0.537 m, β ≈ 76°, l_ef ≈ 0.29 m at θ0; P3 ≈ (2.79, 1.14);
    // the idler at ≈ (3.31, 0.88); stroke over θ0 ± 20° ≈ 0.2 m.
    let t = TensionerParams::default();
    t.validate().unwrap();
    assert!((t.cylinder_length(t.theta0) - 0.537).abs() < 1e-3);
    assert!((t.cylinder_arm_angle(t.theta0).to_degrees() - 76.0).abs() < 0.5);
    assert!((t.lever(t.theta0) - 0.29).abs() < 0.005);
    assert!((t.hull_hinge() - nalgebra::Vector2::new(2.79, 1.14)).norm() < 0.005);
    assert!((t.idler_centre(t.theta0) - nalgebra::Vector2::new(3.31, 0.88)).norm() < 0.005);
    let (lo, hi) = t.theta_range();
    let stroke = t.cylinder_length(lo) - t.cylinder_length(hi);
    assert!((stroke - 0.2).abs() < 0.01, "stroke {stroke}");
}

#[test]
fn cylinder_length_is_the_distance_between_its_hinges() {
    let t = TensionerParams::default();
    for k in 0..50 {
        let theta = -1.0 + 0.06 * k as f64;
        let direct = (t.arm_hinge(theta) - t.hull_hinge()).norm();
        assert!((t.cylinder_length(theta) - direct).abs() < 1e-14);
    }
}

#[test]
fn cylinder_velocity_matches_a_finite_difference() {
    let t = TensionerParams::default();
    let (lo, hi) = t.theta_range();
    let h = 1e-6;
    for k in 0..=20 {
        let theta = lo + (hi - lo) * k as f64 / 20.0;
        let theta_dot = 0.7;
        let fd =
            (t.cylinder_length(theta + h) - t.cylinder_length(theta - h)) / (2.0 * h) * theta_dot;
        let v = t.cylinder_velocity(theta, theta_dot);
        assert!((v - fd).abs() < 1e-8, "θ = {theta}: {v} vs {fd}");
        // In this geometry the cylinder shortens as θ grows (dL1/dθ < 0).
        assert!(v < 0.0);
    }
}

#[test]
fn lever_is_the_moment_arm_by_cross_product() {
    // Moment arm of the cylinder's line of action about P0: |(P2 − P0) × u|
    // with u the unit vector P3 → P2.
    let t = TensionerParams::default();
    let (lo, hi) = t.theta_range();
    for k in 0..=20 {
        let theta = lo + (hi - lo) * k as f64 / 20.0;
        let p0 = t.pivot();
        let (p2, p3) = (t.arm_hinge(theta), t.hull_hinge());
        let u = (p2 - p3).normalize();
        let arm = cross(p2 - p0, u).abs();
        assert!((t.lever(theta) - arm).abs() < 1e-12, "θ = {theta}");
        // eq. 18 with its sign: a pushing cylinder (force along u at P2)
        // gives torque (P2 − P0) × F about P0.
        let force = 1234.5;
        let torque = cross(p2 - p0, force * u);
        assert!((t.arm_torque(theta, force) - torque).abs() < 1e-9);
        assert!(torque < 0.0, "a pushing cylinder tightens the track");
    }
}

#[test]
fn bad_geometry_is_rejected_naming_the_field() {
    let t = TensionerParams {
        arm_length: -0.3,
        ..TensionerParams::default()
    };
    assert_eq!(
        t.validate(),
        Err(ParamError::NotPositive {
            field: "tensioner.arm_length".into(),
            value: -0.3
        })
    );
    let t = TensionerParams {
        hinge_distance: f64::NAN,
        ..TensionerParams::default()
    };
    assert!(
        t.validate()
            .unwrap_err()
            .to_string()
            .starts_with("tensioner.hinge_distance = NaN")
    );

    // The hull hinge in line with the arm's travel: dead centre.
    let t = TensionerParams {
        hinge_angle: TensionerParams::default().theta0 + 0.1,
        ..TensionerParams::default()
    };
    let msg = t.validate().unwrap_err().to_string();
    assert!(msg.contains("dead centre"), "{msg}");

    // A cylinder too short to reach the lower stop.
    let t = TensionerParams {
        cylinder_max_length: 0.60,
        ..TensionerParams::default()
    };
    let msg = t.validate().unwrap_err().to_string();
    assert!(
        msg.starts_with("tensioner.cylinder_max_length = 0.6"),
        "{msg}"
    );
    assert!(msg.contains("0.0338 m longer than it can"), "{msg}");

    let t = TensionerParams {
        cylinder_min_length: 0.45,
        ..TensionerParams::default()
    };
    let msg = t.validate().unwrap_err().to_string();
    assert!(msg.contains("shorter than it can"), "{msg}");
}
