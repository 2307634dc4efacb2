//! The harness's names parse back to what they name.

use baselines::bench::{ControllerKind, ScenarioKind};

#[test]
fn every_name_parses_back() {
    for c in ControllerKind::ALL {
        assert_eq!(c.name().parse::<ControllerKind>(), Ok(c));
    }
    for s in [
        ScenarioKind::Obstacles,
        ScenarioKind::Flat,
        ScenarioKind::Parked,
        ScenarioKind::ClassD(10.0),
        ScenarioKind::ClassD(42.5),
    ] {
        assert_eq!(s.name().parse::<ScenarioKind>(), Ok(s));
    }
    assert!("d0".parse::<ScenarioKind>().is_err());
    assert!(
        "x20"
            .parse::<ScenarioKind>()
            .unwrap_err()
            .contains("parked")
    );
}
