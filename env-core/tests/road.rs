//! Road profiles: the ISO 8608 generator against the standard's PSD and
//! variance, seeding, side correlation, and the obstacle course's shape.

use env_core::road::{self, Iso8608, ObstacleCourse, RoadClass};
use std::f64::consts::PI;

fn class_d(length: f64, dx: f64) -> Iso8608 {
    Iso8608 {
        class: RoadClass::D,
        length,
        dx,
        ..Iso8608::default()
    }
}

/// Welch's averaged periodogram, one-sided (m³ at cycle/m): Hann-windowed
/// segments of `m` samples with 50 % overlap, each demeaned; evaluated by a
/// direct DFT at bins `k_lo..=k_hi`.
fn welch(h: &[f64], dx: f64, m: usize, k_lo: usize, k_hi: usize) -> Vec<(f64, f64)> {
    let window: Vec<f64> = (0..m)
        .map(|j| 0.5 * (1.0 - (2.0 * PI * j as f64 / m as f64).cos()))
        .collect();
    let w2: f64 = window.iter().map(|w| w * w).sum();
    let starts: Vec<usize> = (0..)
        .map(|s| s * m / 2)
        .take_while(|s| s + m <= h.len())
        .collect();
    let mut psd = vec![0.0; k_hi - k_lo + 1];
    for &s in &starts {
        let seg = &h[s..s + m];
        let mean = seg.iter().sum::<f64>() / m as f64;
        for (slot, k) in psd.iter_mut().zip(k_lo..=k_hi) {
            // Σ w (h − mean) e^(−2πi jk/m), with the twiddle by recurrence.
            let (mut re, mut im) = (0.0, 0.0);
            let (step_sin, step_cos) = (2.0 * PI * k as f64 / m as f64).sin_cos();
            let (mut c, mut s) = (1.0, 0.0);
            for (&v, &w) in seg.iter().zip(&window) {
                re += w * (v - mean) * c;
                im -= w * (v - mean) * s;
                (c, s) = (c * step_cos - s * step_sin, s * step_cos + c * step_sin);
            }
            *slot += 2.0 * dx * (re * re + im * im) / w2;
        }
    }
    (k_lo..=k_hi)
        .zip(psd)
        .map(|(k, p)| (k as f64 / (m as f64 * dx), p / starts.len() as f64))
        .collect()
}

#[test]
fn class_d_psd_lies_within_the_class_bounds() {
    // 2048 m at 0.05 m; segments of 4096 samples (204.8 m, resolution
    // 0.0049 cycle/m). The periodogram is averaged over the ~19 segments and
    // then over third-octave bands, and compared with the class mean Gd(n)
    // averaged over the same bins. ISO 8608's class D bounds are a factor 2
    // either side of the mean.
    let spec = class_d(2048.0, 0.05);
    for seed in [1, 7] {
        let road = spec.build(seed).unwrap();
        for side in [&road.left, &road.right] {
            let (m, dx) = (4096, 0.05);
            let res = 1.0 / (m as f64 * dx);
            let (k_lo, k_hi) = ((0.02 / res).ceil() as usize, (2.0 / res).floor() as usize);
            let est = welch(side.heights(), dx, m, k_lo, k_hi);
            let mut lo = 0.02f64;
            while lo < 2.0 {
                let hi = (lo * 2f64.powf(1.0 / 3.0)).min(2.0);
                let band: Vec<_> = est.iter().filter(|(n, _)| *n >= lo && *n < hi).collect();
                if !band.is_empty() {
                    let measured = band.iter().map(|(_, p)| p).sum::<f64>() / band.len() as f64;
                    let target =
                        band.iter().map(|(n, _)| spec.psd(*n)).sum::<f64>() / band.len() as f64;
                    let ratio = measured / target;
                    assert!(
                        ratio > 0.5 && ratio < 2.0,
                        "seed {seed}, {lo:.3}–{hi:.3} cycle/m: PSD ratio {ratio}"
                    );
                    // Where a band holds enough bins to average, the estimate
                    // is far inside the bounds: a PSD off by a factor 1.5
                    // would fail this.
                    assert!(
                        band.len() < 4 || ratio > 0.7 && ratio < 1.4,
                        "seed {seed}, {lo:.3}–{hi:.3} cycle/m: PSD ratio {ratio}"
                    );
                }
                lo = hi;
            }
        }
    }
}

#[test]
fn class_d_rms_is_30_45_mm() {
    // σ² = Gd(n0) n0² (1/n_min − 1/n_max) = 1024e-6 · 0.01 · (1/0.011 − 1/2.83)
    // = 9.273e-4 m², σ = 30.45 mm (vehicle.md).
    let spec = class_d(2048.0, 0.05);
    assert!((spec.band_variance().sqrt() - 0.03045).abs() < 5e-5);
    for seed in [1, 2, 3] {
        let road = spec.build(seed).unwrap();
        for h in [road.left.heights(), road.right.heights()] {
            let mean = h.iter().sum::<f64>() / h.len() as f64;
            let rms = (h.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / h.len() as f64).sqrt();
            assert!((rms / 0.03045 - 1.0).abs() < 0.05, "seed {seed}: rms {rms}");
        }
    }
}

#[test]
fn class_means_follow_iso_8608() {
    // Gd(n0) = 16, 64, 256, 1024, … × 1e-6 m³ for A, B, C, D, …
    let expected = [
        16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
    ];
    for (class, e) in RoadClass::ALL.iter().zip(expected) {
        assert!((class.psd_at_n0() / (e * 1e-6) - 1.0).abs() < 1e-12);
    }
    assert_eq!("d".parse::<RoadClass>(), Ok(RoadClass::D));
    assert!("Q".parse::<RoadClass>().unwrap_err().contains("\"Q\""));
}

#[test]
fn same_seed_same_road_other_seed_other_road() {
    let spec = class_d(200.0, 0.02);
    let (a, b, c) = (
        spec.build(5).unwrap(),
        spec.build(5).unwrap(),
        spec.build(6).unwrap(),
    );
    let bits = |p: &[f64]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(a.left.heights()), bits(b.left.heights()));
    assert_eq!(bits(a.right.heights()), bits(b.right.heights()));
    let diff = a
        .left
        .heights()
        .iter()
        .zip(c.left.heights())
        .filter(|(x, y)| x != y)
        .count();
    assert!(diff > a.left.heights().len() * 9 / 10);
    // Left and right are independent draws by default.
    assert_ne!(bits(a.left.heights()), bits(a.right.heights()));
}

#[test]
fn correlation_mixes_the_independent_sides() {
    let base = class_d(100.0, 0.02);
    let independent = base.build(3).unwrap();
    for rho in [0.6, 1.0] {
        let mixed = Iso8608 {
            correlation: rho,
            ..base.clone()
        }
        .build(3)
        .unwrap();
        assert_eq!(mixed.left, independent.left);
        let c = (1.0f64 - rho * rho).sqrt();
        for ((r, l), i) in mixed
            .right
            .heights()
            .iter()
            .zip(independent.left.heights())
            .zip(independent.right.heights())
        {
            assert!((r - (rho * l + c * i)).abs() < 1e-15);
        }
    }
    let bad = Iso8608 {
        correlation: 1.5,
        ..base
    };
    assert!(
        bad.build(0)
            .unwrap_err()
            .to_string()
            .starts_with("iso8608.correlation = 1.5")
    );
}

#[test]
fn interpolation_and_slope_between_grid_points() {
    let road = class_d(50.0, 0.1).build(9).unwrap();
    let p = &road.left;
    let h = p.heights();
    let (x, i) = (12.34, 123);
    let t = (x - 12.3) / 0.1;
    let (height, slope) = p.sample(x);
    assert!((height - (h[i] + t * (h[i + 1] - h[i]))).abs() < 1e-15);
    assert!((slope - (h[i + 1] - h[i]) / 0.1).abs() < 1e-12);
    // Outside the table the end heights continue flat.
    assert_eq!(p.sample(-5.0), (h[0], 0.0));
    assert_eq!(p.sample(1e6), (h[h.len() - 1], 0.0));
    assert_eq!(road.length(), 50.0);
}

#[test]
fn obstacle_course_has_four_triangles_after_50_m() {
    let course = ObstacleCourse::default();
    let road = course.build().unwrap();
    assert_eq!(road.left, road.right);
    let p = &road.left;
    assert_eq!(p.height(49.99), 0.0);
    for k in 0..4 {
        let start = 50.0 + 5.0 * k as f64;
        assert_eq!(p.height(start), 0.0);
        assert!((p.height(start + 0.5) - 0.15).abs() < 1e-12, "apex {k}");
        assert!((p.height(start + 0.25) - 0.075).abs() < 1e-12);
        assert!(
            (p.sample(start + 0.2).1 - 0.3).abs() < 1e-9,
            "rising slope 0.15/0.5"
        );
        assert!(
            (p.sample(start + 0.8).1 + 0.3).abs() < 1e-9,
            "falling slope"
        );
        assert_eq!(p.height(start + 2.5), 0.0);
    }
    assert!((road.length() - (50.0 + 15.0 + 1.0 + 30.0)).abs() < 1e-9);
    let bad = ObstacleCourse {
        spacing: 0.5,
        ..ObstacleCourse::default()
    };
    assert!(
        bad.build()
            .unwrap_err()
            .to_string()
            .contains("bumps overlap")
    );
}

#[test]
fn bad_road_parameters_are_rejected() {
    let msg = class_d(-5.0, 0.05).build(0).unwrap_err().to_string();
    assert_eq!(msg, "iso8608.length = -5: must be positive");
    let msg = class_d(100.0, 0.5).build(0).unwrap_err().to_string();
    assert!(msg.contains("Nyquist"), "{msg}");
    assert!(road::flat(0.0).is_err());
    // Sizes that would ask for gigabytes are refused, not attempted.
    let msg = class_d(1e9, 0.05).build(0).unwrap_err().to_string();
    assert!(msg.contains("limited to"), "{msg}");
    let msg = class_d(50_000.0, 1e-4).build(0).unwrap_err().to_string();
    assert!(msg.contains("points"), "{msg}");
    let empty = ObstacleCourse {
        run_up: 0.0,
        count: 0,
        run_out: 0.0,
        ..ObstacleCourse::default()
    };
    assert!(
        empty
            .build()
            .unwrap_err()
            .to_string()
            .starts_with("obstacles.run_up = 0")
    );
}

#[test]
fn bumps_add_onto_a_random_road_from_the_rough_section_start() {
    use env_core::road::Bump;
    use env_core::scenario::ScenarioSpec;
    let plain = ScenarioSpec::class_d(20.0, 4).build().unwrap();
    let bump = Bump {
        start: 20.0,
        height: 0.1,
        base: 1.0,
    };
    let spec = ScenarioSpec::Iso8608 {
        class: RoadClass::D,
        speed_kmh: 20.0,
        length: 200.0,
        seed: 4,
        bumps: vec![bump],
    };
    let bumped = spec.build().unwrap();
    assert!(bumped.name.ends_with("1bumps"));
    // The rough section starts where the scenario's end, less its length,
    // says; the bump's apex sits 20.5 m into it, 0.1 m above the road.
    let lead_in = plain.end_x - 200.0;
    let dx = bumped.road.left.dx();
    for (x, extra) in [
        (lead_in + 20.5, 0.1),
        (lead_in + 20.2, 0.04),
        (lead_in + 19.9, 0.0),
        (lead_in + 21.1, 0.0),
    ] {
        // On grid points the interpolation is exact.
        let x = (x / dx).round() * dx;
        for side in [env_core::Side::Left, env_core::Side::Right] {
            let d = bumped.road.side(side).height(x) - plain.road.side(side).height(x);
            assert!((d - extra).abs() < 1e-9, "at {x} m: {d} m, not {extra}");
        }
    }
    let bad = ScenarioSpec::Iso8608 {
        class: RoadClass::D,
        speed_kmh: 20.0,
        length: 200.0,
        seed: 4,
        bumps: vec![Bump { base: 0.0, ..bump }],
    };
    assert!(
        bad.build()
            .unwrap_err()
            .to_string()
            .contains("bump.base = 0")
    );
}
