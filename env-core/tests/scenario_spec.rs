//! One scenario type for configs and episodes: its random parts are drawn
//! at each reset (an ISO 8608 road without a seed, the training mix), a
//! given seed fixes the road, only a drawn scenario builds, and the JSON of
//! the configs keeps its shape.

use env_core::env::{ActionMode, Env, EnvConfig, ResetOptions};
use env_core::road::{Bump, Coherence, RoadClass};
use env_core::scenario::{MAX_BUMPS, ScenarioSpec, TrainMix};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn iso(seed: Option<u64>) -> ScenarioSpec {
    ScenarioSpec::Iso8608 {
        class: RoadClass::C,
        speed_kmh: 20.0,
        length: 30.0,
        seed,
        bumps: Vec::new(),
        coherence: Coherence::default(),
    }
}

fn env(scenario: ScenarioSpec) -> Env {
    Env::new(EnvConfig {
        scenario,
        action_mode: ActionMode::Valve,
        ..EnvConfig::default()
    })
    .unwrap()
}

fn road(e: &Env) -> Vec<f64> {
    e.run().unwrap().scenario().road.left.heights().to_vec()
}

#[test]
fn a_seed_fixes_the_road_and_none_draws_one_every_reset() {
    let mut fixed = env(iso(Some(9)));
    fixed.reset(Some(1), &ResetOptions::default()).unwrap();
    let first = road(&fixed);
    fixed.reset(None, &ResetOptions::default()).unwrap();
    assert_eq!(first, road(&fixed));
    // The road of seed 9 is the one the scenario builds by itself.
    assert_eq!(
        first,
        iso(Some(9)).build().unwrap().road.left.heights().to_vec()
    );
    let mut drawn = env(iso(None));
    drawn.reset(Some(1), &ResetOptions::default()).unwrap();
    let a = road(&drawn);
    drawn.reset(None, &ResetOptions::default()).unwrap();
    assert_ne!(a, road(&drawn));
}

#[test]
fn draw_makes_a_concrete_scenario_and_only_that_builds() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for random in [iso(None), ScenarioSpec::Train(TrainMix::default())] {
        assert!(random.is_random());
        let e = random.build().unwrap_err().to_string();
        assert!(e.contains("scenario.seed") && e.contains("drawn"), "{e}");
        let drawn = random.sample(&mut rng);
        assert!(!drawn.is_random(), "{drawn:?}");
        assert!(matches!(drawn, ScenarioSpec::Iso8608 { seed: Some(_), .. }));
        drawn.build().unwrap();
    }
    // A concrete scenario draws nothing: the RNG is left as it was.
    let before = rng.clone();
    assert_eq!(iso(Some(4)).sample(&mut rng), iso(Some(4)));
    assert_eq!(rng, before);
}

#[test]
fn a_reset_option_may_be_random_too_and_is_checked_first() {
    let mut e = env(ScenarioSpec::obstacles());
    let options = |scenario| ResetOptions {
        scenario: Some(scenario),
        randomise: true,
    };
    e.reset(Some(2), &options(ScenarioSpec::Train(TrainMix::default())))
        .unwrap();
    assert!(e.run().unwrap().scenario().name.starts_with("iso8608-"));
    let empty = ScenarioSpec::Train(TrainMix {
        classes: Vec::new(),
        ..TrainMix::default()
    });
    let err = e.reset(None, &options(empty)).unwrap_err().to_string();
    assert!(err.contains("scenario.classes"), "{err}");
    let bumps = ScenarioSpec::Iso8608 {
        class: RoadClass::C,
        speed_kmh: 20.0,
        length: 30.0,
        seed: Some(1),
        bumps: vec![
            Bump {
                start: 1.0,
                height: 0.01,
                base: 1.0
            };
            MAX_BUMPS + 1
        ],
        coherence: Coherence::default(),
    };
    let err = e.reset(None, &options(bumps)).unwrap_err().to_string();
    assert!(err.contains("scenario.bumps = 101"), "{err}");
}

#[test]
fn the_json_of_configs_and_episodes_keeps_its_shape() {
    let config: EnvConfig = serde_json::from_str(
        r#"{"scenario": {"kind": "iso8608", "class": "D", "speed_kmh": 20, "length": 100}}"#,
    )
    .unwrap();
    assert_eq!(
        config.scenario,
        ScenarioSpec::Iso8608 {
            class: RoadClass::D,
            speed_kmh: 20.0,
            length: 100.0,
            seed: None,
            bumps: Vec::new(),
            coherence: Coherence::default(),
        }
    );
    let train: EnvConfig =
        serde_json::from_str(r#"{"scenario": {"kind": "train", "max_bumps": 2}}"#).unwrap();
    assert!(matches!(
        train.scenario,
        ScenarioSpec::Train(TrainMix { max_bumps: 2, .. })
    ));
    assert_eq!(
        serde_json::to_value(iso(Some(5))).unwrap(),
        serde_json::json!({"kind": "iso8608", "class": "C", "speed_kmh": 20.0, "length": 30.0, "seed": 5})
    );
    assert!(
        serde_json::from_str::<ScenarioSpec>(
            r#"{"kind": "flat", "speed_kmh": 20, "duration": 1, "seed": 1}"#
        )
        .is_err()
    );
}
