//! Real-time factor of one vehicle on one core: the time of one physics step
//! of the default model (model version 3: elastic friction at 1/3000 s, arc
//! teeth, rubber, compliant drive line, orifice valve) and of model version
//! 2's (explicit friction at 1e-4 s, notch, steel, rigid line, the paper's
//! valve), for each scheme, and of the friction updates alone on version
//! 3's vehicle, on a vehicle cruising at 30 km/h on flat ground with the
//! tensioners locked. RTF = h / (time per step).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use env_core::VehicleParams;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::params::{FrictionUpdate, Scheme};
use env_core::vehicle::run::Run;

/// `base` with `scheme`, `friction` and `step`, the candidate lists
/// refreshed every 4 ms as at the defaults.
fn with(base: VehicleParams, scheme: Scheme, friction: FrictionUpdate, step: f64) -> VehicleParams {
    let mut params = base;
    params.integration.scheme = scheme;
    params.integration.friction = friction;
    params.integration.step = step;
    params.integration.candidate_refresh = (4e-3 / step).round() as usize;
    params
}

fn cruising(params: VehicleParams) -> Run {
    let spec = ScenarioSpec::flat(30.0, 1000.0);
    let mut run = Run::new(params, &spec).expect("run starts");
    // Accelerate to speed first, so the chain circulates and the contacts
    // move as they do in use.
    while run.data().time() < 5.0 {
        run.step().expect("step");
    }
    run
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("vehicle_step");
    let (v3, v2) = (VehicleParams::default, VehicleParams::model_version_2);
    let h3 = 1.0 / 3000.0;
    for (name, params) in [
        ("default_symplectic", v3()),
        (
            "default_rk4",
            with(v3(), Scheme::Rk4, FrictionUpdate::Elastic, h3),
        ),
        ("v2_symplectic", v2()),
        (
            "v2_rk4",
            with(v2(), Scheme::Rk4, FrictionUpdate::Explicit, 1e-4),
        ),
        (
            "default_explicit_1e-4s",
            with(v3(), Scheme::Symplectic, FrictionUpdate::Explicit, 1e-4),
        ),
        (
            "default_implicit",
            with(v3(), Scheme::Symplectic, FrictionUpdate::Implicit, h3),
        ),
    ] {
        let mut run = cruising(params);
        group.bench_function(name, |b| b.iter(|| black_box(run.step()).expect("step")));
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
