//! The parameter presets shipped in `docs/presets/` against the presets in
//! code, so that neither goes stale.

use env_core::VehicleParams;
use env_core::hydraulics::HydraulicParams;

#[test]
fn the_model_version_2_file_is_the_model_version_2_preset() {
    let file = include_str!("../../docs/presets/model-version-2.toml");
    assert_eq!(
        VehicleParams::from_toml(file).unwrap(),
        VehicleParams::model_version_2()
    );
    // And it is not today's default: every group it names moved.
    assert_ne!(VehicleParams::model_version_2(), VehicleParams::default());
}

#[test]
fn the_paper_hydraulics_file_is_the_paper_preset_on_todays_vehicle() {
    let file = include_str!("../../docs/presets/paper-hydraulics.toml");
    let expected = VehicleParams {
        hydraulics: HydraulicParams::paper(),
        ..VehicleParams::default()
    };
    assert_eq!(VehicleParams::from_toml(file).unwrap(), expected);
}
