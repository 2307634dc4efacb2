//! Parameter files: defaults, partial files, round trips and clear errors.

use env_core::VehicleParams;
use env_core::env::EnvConfig;
use env_core::env::config::MAX_BUMPS;
use env_core::params::LoadError;
use env_core::vehicle::params::MIN_STEP;

#[test]
fn defaults_are_valid_and_round_trip_through_toml_and_json() {
    let p = VehicleParams::default();
    p.validate().unwrap();
    let toml_text = toml::to_string(&p).unwrap();
    assert_eq!(VehicleParams::from_toml(&toml_text).unwrap(), p);
    let json_text = serde_json::to_string(&p).unwrap();
    assert_eq!(VehicleParams::from_json(&json_text).unwrap(), p);
}

#[test]
fn a_partial_file_changes_only_what_it_names() {
    let p = VehicleParams::from_toml("[hydraulics]\nleakage_coeff = 9e-10\n").unwrap();
    assert_eq!(p.hydraulics.leakage_coeff, 9e-10);
    assert_eq!(p.hydraulics.flow_gain, 2.4);
    assert_eq!(p.tensioner, VehicleParams::default().tensioner);
}

#[test]
fn bad_files_name_the_field() {
    let e = VehicleParams::from_toml("[tensioner]\narm_length = -0.3\n").unwrap_err();
    assert!(matches!(e, LoadError::Invalid(_)));
    assert_eq!(
        e.to_string(),
        "invalid parameters: tensioner.arm_length = -0.3: must be positive"
    );
    let e = VehicleParams::from_toml("[hydraulics]\nflow_gian = 2.0\n").unwrap_err();
    assert!(e.to_string().contains("flow_gian"), "{e}");
    let e = VehicleParams::from_json(r#"{"running_gear": {"roller_radius": "big"}}"#).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "cannot parse JSON parameters at running_gear.roller_radius: invalid type"
        ),
        "{e}"
    );
    let e = VehicleParams::from_toml("[running_gear]\nroller_radius = \"big\"\n").unwrap_err();
    assert!(e.to_string().contains("roller_radius"), "{e}");
}

#[test]
fn steps_and_counts_that_ask_for_unbounded_work_are_rejected() {
    // 1e-12 s would take 1e12 force evaluations a simulated second.
    let e = VehicleParams::from_toml("[integration]\nstep = 1e-12\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("integration.step = 0.000000000001: below 1e-6 s"),
        "{e}"
    );
    let finest = format!("[integration]\nstep = {MIN_STEP}\n");
    assert_eq!(
        VehicleParams::from_toml(&finest).unwrap().integration.step,
        MIN_STEP
    );

    let e = EnvConfig::from_json(&format!(
        r#"{{"scenario": {{"kind": "train", "max_bumps": {}}}}}"#,
        MAX_BUMPS + 1
    ))
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("scenario.max_bumps = 101: at most 100"),
        "{e}"
    );
    let most = format!(r#"{{"scenario": {{"kind": "train", "max_bumps": {MAX_BUMPS}}}}}"#);
    EnvConfig::from_json(&most).unwrap();
}

#[test]
fn contact_and_track_limits_name_the_field() {
    for (text, expected) in [
        (
            "[contact]\nfriction_max_slope = 0\n",
            "contact.friction_max_slope = 0",
        ),
        (
            "[contact]\nfriction_max_slope = nan\n",
            "contact.friction_max_slope",
        ),
        (
            "[contact]\nderail_gap = -0.01\n",
            "contact.derail_gap = -0.01",
        ),
        (
            "[track]\nshoes = 70000\n",
            "track.shoes = 70000: at most 1000",
        ),
    ] {
        let e = VehicleParams::from_toml(text).unwrap_err();
        assert!(e.to_string().contains(expected), "{text}: {e}");
    }
}
