//! Helpers shared by the vehicle tests.
#![allow(dead_code)]

use std::sync::Arc;

use env_core::VehicleParams;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::measure::Measurements;
use env_core::vehicle::params::Scheme;
use env_core::vehicle::run::Run;

/// Reference parameters with the given scheme and step.
pub fn params(scheme: Scheme, step: f64) -> VehicleParams {
    let mut p = VehicleParams::default();
    p.integration.scheme = scheme;
    p.integration.step = step;
    // Keep the candidate refresh at the same interval in time.
    p.integration.candidate_refresh = ((40.0 * 1e-4 / step).round() as usize).max(1);
    p
}

/// Drives `spec` with locked tensioners, measuring every `sample` s, until
/// the scenario ends or `max_time` s.
pub fn drive(
    params: VehicleParams,
    spec: &ScenarioSpec,
    sample: f64,
    max_time: f64,
) -> Vec<(f64, Measurements)> {
    let h = params.integration.step;
    let mut run = Run::new(params, spec).expect("run starts");
    let per = (sample / h).round() as usize;
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        if k.is_multiple_of(per) {
            out.push((run.data().time(), run.measure()));
        }
        if run.finished() || run.data().time() >= max_time - 1e-9 {
            break;
        }
        run.step().unwrap_or_else(|e| {
            panic!("{} at {:.3} s: {e}", run.scenario().name, run.data().time())
        });
        k += 1;
    }
    out
}

/// Idler-angle (rad) and joint-0 bushing tension (N) histories, every 10 ms,
/// of a 0.25 s drive from rest on flat road under a constant 8 kN m on each
/// sprocket, with the tensioners locked, from the settled state of the
/// 1e-4 s vehicle (one start for every step). A constant input, not the
/// speed controller: a controller sampled at the physics rate is itself a
/// first-order discretisation and would cap every scheme's order.
pub fn constant_torque_drive(p: VehicleParams) -> (Vec<f64>, Vec<f64>) {
    use env_core::vehicle::{Data, Inputs, Vehicle, settle};
    let road = Arc::new(env_core::road::flat(100.0).unwrap());
    let reference = Arc::new(Vehicle::new(params(Scheme::Symplectic, 1e-4)).unwrap());
    let y = settle::place(&reference, &road, 10.0).unwrap();
    let h = p.integration.step;
    let vehicle = Arc::new(Vehicle::new(p).unwrap());
    let mut data = Data::new(&vehicle, road.clone(), y).unwrap();
    data.inputs = Inputs {
        drive_torque: [8e3; 2],
        ..Inputs::default()
    };
    let per = (0.01 / h).round() as usize;
    let (mut idler, mut tension) = (Vec::new(), Vec::new());
    for k in 0..=(0.25 / h).round() as usize {
        if k % per == 0 {
            let m = vehicle.measure(&mut data);
            idler.push(m.sides[0].idler_angle);
            tension.push(data.probe().bushing_force[0][0].norm());
        }
        vehicle.step(&mut data).unwrap();
    }
    (idler, tension)
}

/// The bits of `run`'s state, to compare runs bit for bit.
pub fn state_bits(run: &Run) -> Vec<u64> {
    run.data().state().iter().map(|x| x.to_bits()).collect()
}

/// Snapshots `run` through JSON, resumes the snapshot, steps both `steps`
/// times and asserts they stay bit-identical; returns the snapshot's JSON.
pub fn assert_resumes_bit_for_bit(run: &mut Run, steps: usize) -> String {
    let json = serde_json::to_string(&run.snapshot()).unwrap();
    let snapshot = serde_json::from_str(&json).unwrap();
    let mut resumed = Run::resume(run.vehicle().clone(), run.scenario().clone(), snapshot).unwrap();
    for _ in 0..steps {
        run.step().unwrap();
        resumed.step().unwrap();
    }
    assert_eq!(state_bits(run), state_bits(&resumed));
    json
}

/// RMS of a − b over paired samples.
pub fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    (a.iter()
        .zip(b)
        .take(n)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        / n as f64)
        .sqrt()
}

/// Means over consecutive windows of `w` samples.
pub fn window_means(a: &[f64], w: usize) -> Vec<f64> {
    a.chunks_exact(w)
        .map(|c| c.iter().sum::<f64>() / w as f64)
        .collect()
}

pub fn mean(a: &[f64]) -> f64 {
    a.iter().sum::<f64>() / a.len() as f64
}

/// Shared vehicle for tests that only read it.
///
/// One model for every test of the binary, so that it settles once
/// ([`env_core::vehicle::Vehicle::rest_state`]).
pub fn reference_vehicle() -> Arc<env_core::vehicle::Vehicle> {
    static MODEL: std::sync::OnceLock<Arc<env_core::vehicle::Vehicle>> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            Arc::new(
                env_core::vehicle::Vehicle::new(VehicleParams::default())
                    .expect("reference vehicle"),
            )
        })
        .clone()
}

/// The hydraulic unit alone, its cylinder moving at a set velocity, as an
/// ODE in (the oil column's coordinate, spool): `y[0]` is p_L in the
/// paper's model (`params.load_pressure` converts in general).
pub struct HydraulicUnit<'a> {
    pub params: &'a env_core::hydraulics::HydraulicParams,
    pub valve: env_core::hydraulics::Valve,
    pub cylinder_velocity: f64,
    pub y: [f64; 2],
}

impl env_core::integrate::Ode for HydraulicUnit<'_> {
    fn state(&mut self) -> &mut [f64] {
        &mut self.y
    }

    fn rates(&mut self, _: f64, dy: &mut Vec<f64>) {
        let s = self.params.state(self.y[0], self.y[1]);
        let r = self.params.rates(&s, self.valve, self.cylinder_velocity);
        dy.clear();
        dy.extend([r.column, r.spool]);
    }
}
