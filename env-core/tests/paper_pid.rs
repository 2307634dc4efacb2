//! The paper's PID (eq. 32) with its printed gains around its printed plant
//! θ/u = 813.6 / (s (8.908e-6 s² + 1.287e-2 s + 1)) (paper.md): stable, zero
//! steady-state error to a step, and closed-loop poles at eq. 33's roots.

use env_core::control::pid::{DiscretePid, PidGains};
use nalgebra::{Complex, Matrix3, Matrix4, Matrix5, Vector3};

const PLANT_GAIN: f64 = 813.6;
const A3: f64 = 8.908e-6;
const A2: f64 = 1.287e-2;
/// The physics rate, at which the PID runs (s).
const T: f64 = 1e-4;

/// Eq. 33's closed-loop poles as listed in paper.md.
fn paper_poles(side: &str) -> Vec<Complex<f64>> {
    let c = Complex::new;
    match side {
        "right" => vec![
            c(-1353.5, 0.0),
            c(-45.6, 68.0),
            c(-45.6, -68.0),
            c(-0.00125, 0.0),
        ],
        _ => vec![
            c(-718.1, 616.5),
            c(-718.1, -616.5),
            c(-8.49, 0.0),
            c(-0.00083, 0.0),
        ],
    }
}

fn gains(side: &str) -> PidGains {
    if side == "right" {
        PidGains::PAPER_RIGHT
    } else {
        PidGains::PAPER_LEFT
    }
}

/// The plant in state space, x = (θ, θ', θ''), and its exact zero-order-hold
/// discretisation at T from the matrix exponential of [[A, B], [0, 0]] T.
fn plant_zoh(t: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let mut m = Matrix4::zeros();
    m[(0, 1)] = 1.0;
    m[(1, 2)] = 1.0;
    m[(2, 1)] = -1.0 / A3;
    m[(2, 2)] = -A2 / A3;
    m[(2, 3)] = PLANT_GAIN / A3;
    let e = (m * t).exp();
    (
        e.fixed_view::<3, 3>(0, 0).into(),
        e.fixed_view::<3, 1>(0, 3).into(),
    )
}

/// Matches each expected pole with the nearest of `found` and returns the
/// worst relative distance.
fn worst_mismatch(expected: &[Complex<f64>], found: &[Complex<f64>]) -> f64 {
    expected
        .iter()
        .map(|p| {
            found
                .iter()
                .map(|f| (f - p).norm() / p.norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Roots of the continuous closed loop's characteristic polynomial: the PID
/// (Kd s² + Kp s + Ki)/s around the plant gives
/// A3 s⁴ + A2 s³ + (1 + K Kd) s² + K Kp s + K Ki, solved by its companion
/// matrix.
fn continuous_poles(g: PidGains) -> Vec<Complex<f64>> {
    let coeffs = [
        PLANT_GAIN * g.ki,
        PLANT_GAIN * g.kp,
        1.0 + PLANT_GAIN * g.kd,
        A2,
    ];
    let mut companion = Matrix4::zeros();
    for i in 0..3 {
        companion[(i + 1, i)] = 1.0;
    }
    for (i, c) in coeffs.iter().enumerate() {
        companion[(i, 3)] = -c / A3;
    }
    companion.complex_eigenvalues().iter().copied().collect()
}

#[test]
fn continuous_closed_loop_poles_are_eq_33s() {
    for side in ["right", "left"] {
        let roots = continuous_poles(gains(side));
        let worst = worst_mismatch(&paper_poles(side), &roots);
        assert!(
            worst < 5e-3,
            "{side}: roots {roots:?}, worst relative mismatch {worst}"
        );
    }
}

/// The loop of eq. 32 at sample time `t` around the ZOH plant, as a linear
/// map of z = (x, Σe up to k−1, e(k−1)). Returns its eigenvalues.
fn discrete_loop_eigenvalues(g: PidGains, t: f64) -> Vec<Complex<f64>> {
    let (ad, bd) = plant_zoh(t);
    let (ki_t, kd_t) = (g.ki * t, g.kd / t);
    let total = g.kp + ki_t + kd_t;
    let mut m = Matrix5::zeros();
    for i in 0..3 {
        for j in 0..3 {
            m[(i, j)] = ad[(i, j)];
        }
        m[(i, 0)] -= bd[i] * total;
        m[(i, 3)] = bd[i] * ki_t;
        m[(i, 4)] = -bd[i] * kd_t;
    }
    m[(3, 0)] = -1.0;
    m[(3, 3)] = 1.0;
    m[(4, 0)] = -1.0;
    m.complex_eigenvalues().iter().copied().collect()
}

#[test]
fn discrete_pid_converges_to_eq_33s_poles() {
    // Eigenvalues mapped back by s = ln(z)/t. The fifth eigenvalue (the
    // derivative's memory) sits near z = 0.
    for side in ["right", "left"] {
        let g = gains(side);
        let poles = |t: f64| -> Vec<Complex<f64>> {
            let z = discrete_loop_eigenvalues(g, t);
            assert!(
                z.iter().all(|z| z.norm() < 1.0),
                "{side}, T = {t}: unstable, eigenvalues {z:?}"
            );
            let s: Vec<_> = z
                .iter()
                .filter(|z| z.norm() > 0.5)
                .map(|z| z.ln() / t)
                .collect();
            assert_eq!(s.len(), 4, "{side}: {z:?}");
            s
        };
        // At the physics rate every pole, the slow dipole included, is near
        // eq. 33's: sampling shifts the fast ones by about |s| T / 2 (≈ 5 %
        // for the left pair, |s| ≈ 950 rad/s).
        let at_t = poles(T);
        let worst = worst_mismatch(&paper_poles(side), &at_t);
        assert!(
            worst < 0.08,
            "{side}: poles {at_t:?}, worst relative mismatch {worst}"
        );
        // That shift is of first order in T: ten times finer sampling cuts it
        // at least five-fold against the exact continuous roots. (The slow
        // pole, z within 1e-8 of 1 there, is left out: its ln(z) is at the
        // limit of double precision.)
        let exact: Vec<_> = continuous_poles(g)
            .into_iter()
            .filter(|p| p.norm() > 1.0)
            .collect();
        let (coarse, fine) = (
            worst_mismatch(&exact, &at_t),
            worst_mismatch(&exact, &poles(T / 10.0)),
        );
        assert!(
            fine < coarse / 5.0,
            "{side}: {fine} at T/10 vs {coarse} at T"
        );
    }
}

#[test]
fn a_step_is_tracked_with_zero_steady_state_error() {
    let (ad, bd) = plant_zoh(T);
    for side in ["right", "left"] {
        let mut pid = DiscretePid::new(gains(side), T);
        let mut x = Vector3::zeros();
        let reference = 1.0;
        let mut peak: f64 = 0.0;
        let mut late_error: f64 = 0.0;
        let steps = (3.0 / T) as usize;
        for k in 0..steps {
            let u = pid.update(reference - x[0]);
            x = ad * x + bd * u;
            peak = peak.max(x[0]);
            if k >= steps - (1.0 / T) as usize {
                late_error = late_error.max((reference - x[0]).abs());
            }
        }
        assert!(peak < 1.5, "{side}: overshoot to {peak}");
        assert!(
            late_error < 1e-4,
            "{side}: error over the last second up to {late_error}"
        );
    }
}

#[test]
fn saturated_output_does_not_wind_up() {
    use env_core::control::pid::{DiscretePid, PidGains};
    let gains = PidGains {
        kp: 1.0,
        ki: 10.0,
        kd: 0.0,
    };
    let mut pid = DiscretePid::new(gains, 0.01);
    // A large error saturates the output at the limit: the sum stays put.
    for _ in 0..100 {
        assert_eq!(pid.update_limited(5.0, 0.0, 1.0, 1.0), 1.0);
    }
    assert_eq!(pid.state()[0], 0.0);
    // With the plant's sign negative the output saturates low, likewise.
    let mut pid = DiscretePid::new(gains, 0.01);
    for _ in 0..100 {
        assert_eq!(pid.update_limited(5.0, 0.0, -1.0, 1.0), -1.0);
    }
    assert_eq!(pid.state()[0], 0.0);
    // Unsaturated, it integrates as eq. 32: u = Kp e + Ki T Σe.
    let mut pid = DiscretePid::new(gains, 0.01);
    let mut u = 0.0;
    for _ in 0..3 {
        u = pid.update_limited(0.01, 0.5, 1.0, 1.0);
    }
    assert!((u - (0.5 + 0.01 + 10.0 * 0.01 * 0.03)).abs() < 1e-15);
    // An error that pulls back off the limit is integrated.
    let mut pid = DiscretePid::new(gains, 0.01);
    pid.set_state([50.0, 0.0]);
    let before = pid.state()[0];
    pid.update_limited(-0.1, 0.0, 1.0, 1.0);
    assert_eq!(pid.state()[0], before - 0.1);
}
