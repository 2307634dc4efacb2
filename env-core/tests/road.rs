//! Road profiles: the ISO 8608 generator against the standard's PSD and
//! variance, seeding, side correlation, and the obstacle course's shape.

use env_core::road::{self, Coherence, Iso8608, MAX_FFT_POINTS, ObstacleCourse, RoadClass};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Class D with independent tracks, whose generator the direct sums here
/// re-compute (the coherent default is checked in `road_coherence.rs`).
fn class_d(length: f64, dx: f64) -> Iso8608 {
    Iso8608 {
        class: RoadClass::D,
        length,
        dx,
        coherence: Coherence::Independent,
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

/// The road `spec` and `seed` should give, written out plainly: the direct
/// sum h(x_j) = Σ A_i cos(2π n_i x_j + φ_i) at x_j = j dx over the rough
/// section's `points` (or only at `at`), n_i = n_min + (i + ½) Δn, A_i =
/// sqrt(2 Gd(n_i) Δn), the phases drawn from ChaCha8 seeded with `seed`,
/// one per harmonic, the left side's first; then the correlation, lead-in and
/// fade-in. Returns (j, left, right) per point of the rough section.
fn direct_sum(spec: &Iso8608, dn: f64, seed: u64, at: &[usize]) -> Vec<(usize, f64, f64)> {
    let bands = spec.harmonics();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut phases = || {
        (0..bands)
            .map(|_| TAU * rng.random::<f64>())
            .collect::<Vec<_>>()
    };
    let (left, independent) = (phases(), phases());
    let harmonic = |i: usize| {
        let n = spec.n_min + (i as f64 + 0.5) * dn;
        ((2.0 * spec.psd(n) * dn).sqrt(), n)
    };
    let height = |phases: &[f64], x: f64| -> f64 {
        (0..bands)
            .map(|i| {
                let (a, n) = harmonic(i);
                a * (TAU * n * x + phases[i]).cos()
            })
            .sum()
    };
    let rho = spec.correlation;
    at.iter()
        .map(|&j| {
            let x = j as f64 * spec.dx;
            let fade = if x < spec.fade_in {
                0.5 * (1.0 - (PI * x / spec.fade_in).cos())
            } else {
                1.0
            };
            let l = height(&left, x);
            let r = rho * l + (1.0 - rho * rho).sqrt() * height(&independent, x);
            (j, fade * l, fade * r)
        })
        .collect()
}

/// Asserts that `spec.build(seed)` is the direct sum with band width `dn` at
/// the rough section's points `at` (all when empty) to within `tol` (m).
fn assert_direct_sum(spec: &Iso8608, dn: f64, seed: u64, at: &[usize], tol: f64) {
    let road = spec.build(seed).unwrap();
    let lead = (spec.lead_in / spec.dx).round() as usize;
    let points = (spec.length / spec.dx).floor() as usize + 1;
    assert_eq!(road.left.heights().len(), lead + points);
    assert!(road.left.heights()[..lead].iter().all(|h| *h == 0.0));
    assert!(road.right.heights()[..lead].iter().all(|h| *h == 0.0));
    let all: Vec<usize> = (0..points).collect();
    let at = if at.is_empty() { &all[..] } else { at };
    let mut worst = 0.0f64;
    for (j, l, r) in direct_sum(spec, dn, seed, at) {
        worst = worst
            .max((road.left.heights()[lead + j] - l).abs())
            .max((road.right.heights()[lead + j] - r).abs());
    }
    assert!(
        worst < tol,
        "{} m, seed {seed}: FFT and direct sum differ by {worst:e} m",
        spec.length
    );
}

#[test]
fn fft_profile_is_the_direct_harmonic_sum() {
    for length in [20.0, 50.0] {
        let plain = class_d(length, 0.02);
        let shaped = Iso8608 {
            correlation: 0.6,
            lead_in: 3.0,
            fade_in: 4.0,
            ..plain.clone()
        };
        for spec in [plain, shaped] {
            // Δn = 1/(M dx), M = round(1/(dn dx)) with dn = (n_max −
            // n_min)/bands: here 1000 bands, M = 17737 > points.
            let bands = spec.harmonics();
            assert_eq!(bands, 1000);
            let dn = (spec.n_max - spec.n_min) / bands as f64;
            let m = (1.0 / (dn * spec.dx)).round();
            assert_eq!(m, 17737.0);
            let band_width = 1.0 / (m * spec.dx);
            assert_eq!(spec.band_width(), band_width);
            assert!((band_width / dn - 1.0).abs() < 0.5 / m);
            for seed in [1, 2, 17] {
                assert_direct_sum(&spec, band_width, seed, &[], 1e-12);
            }
        }
    }
}

#[test]
fn fft_profile_is_the_direct_sum_where_the_table_outgrows_the_fft() {
    // 1 km: 2819 bands, 1/(dn dx) = 50000 = M, one point fewer than the
    // table's 50001; the last point takes the FFT's period. Δn is dn to
    // rounding. Checked at the ends and at a stride through the middle.
    let spec = class_d(1000.0, 0.02);
    assert_eq!(spec.harmonics(), 2819);
    let dn = (spec.n_max - spec.n_min) / 2819.0;
    assert!((spec.band_width() / dn - 1.0).abs() < 1e-15);
    let at: Vec<usize> = (0..20)
        .chain((20..49_980).step_by(997))
        .chain(49_980..50_001)
        .collect();
    assert_direct_sum(&spec, spec.band_width(), 4, &at, 1e-12);
    // A few explicit bands on a long table: q = ⌊dn dx · points⌋ = 20
    // harmonics' steps per FFT period of M = 993 < 1001 points, and Δn
    // within 1/(2M) of dn, so the top band edge is n_max within
    // bands · dn / (2M).
    let few = Iso8608 {
        bands: Some(7),
        ..class_d(50.0, 0.05)
    };
    let dn = (few.n_max - few.n_min) / 7.0;
    let band_width = few.band_width();
    let m = 20.0 / (band_width * few.dx);
    assert!((m - 993.0).abs() < 1e-9, "M = {m}");
    assert!((band_width / dn - 1.0).abs() < 0.5 / 993.0);
    assert!((few.n_min + 7.0 * band_width - few.n_max).abs() < 7.0 * dn * 0.5 / 993.0);
    for seed in [1, 2] {
        assert_direct_sum(&few, band_width, seed, &[], 1e-12);
    }
    // Many explicit bands, more than the table has points: M grows with them.
    let many = Iso8608 {
        bands: Some(20_000),
        correlation: 0.3,
        ..class_d(20.0, 0.02)
    };
    let dn = (many.n_max - many.n_min) / 20_000.0;
    let m = (1.0 / (dn * many.dx)).round();
    assert_eq!(many.band_width(), 1.0 / (m * many.dx));
    assert_direct_sum(&many, many.band_width(), 3, &[], 1e-12);
}

#[test]
fn an_fft_past_the_limit_is_refused() {
    // 1e7 bands over 2.819 cycle/m at 0.02 m would need M ≈ 1.8e8 points.
    let spec = Iso8608 {
        bands: Some(10_000_000),
        ..class_d(200.0, 0.02)
    };
    let msg = spec.build(0).unwrap_err().to_string();
    assert!(msg.starts_with("iso8608.bands = 10000000"), "{msg}");
    assert!(msg.contains(&MAX_FFT_POINTS.to_string()), "{msg}");
    // The default bands stay within it at the longest, finest table the
    // point limit allows: 100 km at 0.005 m.
    let longest = class_d(100_000.0, 0.005);
    assert!(longest.validate().is_ok());
    assert!(100_000.0 / 0.005 < MAX_FFT_POINTS as f64);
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
        seed: Some(4),
        bumps: vec![bump],
        coherence: Coherence::default(),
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
        seed: Some(4),
        bumps: vec![Bump { base: 0.0, ..bump }],
        coherence: Coherence::Independent,
    };
    assert!(
        bad.build()
            .unwrap_err()
            .to_string()
            .contains("bump.base = 0")
    );
}

#[test]
fn a_scenarios_road_points_are_those_of_the_road_it_builds() {
    use env_core::scenario::ScenarioSpec;
    for spec in [
        ScenarioSpec::obstacles(),
        ScenarioSpec::class_d(10.0, 3),
        ScenarioSpec::class_d(40.0, 4),
        ScenarioSpec::Iso8608 {
            class: RoadClass::B,
            speed_kmh: 80.0,
            length: 33.3,
            seed: Some(1),
            bumps: Vec::new(),
            coherence: Coherence::Independent,
        },
        ScenarioSpec::flat(20.0, 5.0),
    ] {
        let road = spec.build().unwrap().road;
        assert_eq!(
            road.left.heights().len() as f64,
            spec.road_points(),
            "{spec:?}"
        );
        assert_eq!(road.right.heights().len(), road.left.heights().len());
    }
}
