//! Parameter files: defaults, partial files, round trips and clear errors.

use env_core::VehicleParams;
use env_core::params::LoadError;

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
