//! Left/right coherence of ISO 8608 roads: the Bessel function against its
//! tables and an integral, the isotropic model against a quadrature of the
//! isotropic surface's spectrum, and generated roads against the model
//! (Welch cross-spectra) and the class's PSD.

use env_core::road::{Coherence, Iso8608, RoadClass, bessel_k1};
use env_core::scenario::ScenarioSpec;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// The reference vehicle's gauge (m), vehicle.md.
const GAUGE: f64 = 2.80;

fn isotropic() -> Coherence {
    Coherence::Isotropic { track_width: GAUGE }
}

/// Composite Simpson's rule of `f` over [a, b] with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let inner: f64 = (1..n)
        .map(|k| f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 })
        .sum();
    (f(a) + f(b) + inner) * h / 3.0
}

#[test]
fn k1_matches_its_tables_and_its_integral() {
    // Abramowitz & Stegun, table 9.8 (and DLMF 10.40 for x = 5).
    for (x, k1) in [
        (0.1, 9.853844780),
        (0.5, 1.656441120),
        (1.0, 0.6019072302),
        (2.0, 0.1398658818),
        (5.0, 0.004044613445),
    ] {
        let got = bessel_k1(x);
        assert!((got / k1 - 1.0).abs() < 1e-6, "K1({x}) = {got}, table {k1}");
    }
    // K1(x) = ∫₀^∞ e^(−x cosh t) cosh t dt (DLMF 10.32.9), both sides of the
    // approximations' switch at x = 2.
    for x in [0.3, 1.3, 1.99, 2.01, 3.7, 8.0] {
        let integral = simpson(|t| (-x * t.cosh()).exp() * t.cosh(), 0.0, 12.0, 20_000);
        let got = bessel_k1(x);
        assert!(
            (got / integral - 1.0).abs() < 1e-6,
            "K1({x}) = {got}, integral {integral}"
        );
    }
}

/// The isotropic model's coherency from its definition: the cross-spectrum
/// of two tracks B apart over the PSD, both integrals over the lateral
/// wavenumber m of the surface spectrum S ∝ (n² + m²)^(−3/2), which gives
/// the profile PSD ∝ n^−2. With m = n sinh u, (n² + m²)^(−3/2) dm =
/// n^−2 du / cosh² u, and ∫ du / cosh² u = 2.
fn coherency_by_quadrature(n: f64, b: f64) -> f64 {
    let z = TAU * n * b;
    simpson(
        |u| (z * u.sinh()).cos() / u.cosh().powi(2),
        0.0,
        9.0,
        1_200_000,
    )
}

#[test]
fn isotropic_coherency_is_that_of_an_isotropic_surface() {
    for n in [0.005, 0.02, 0.06, 0.1, 0.2, 0.4] {
        let model = isotropic().coherency(n);
        let quadrature = coherency_by_quadrature(n, GAUGE);
        assert!(
            (model - quadrature).abs() < 2e-6,
            "n = {n}: model {model}, quadrature {quadrature}"
        );
        assert_eq!(isotropic().squared(n), model * model);
    }
    // Long waves lift both tracks alike; short ones are independent.
    assert!(isotropic().coherency(1e-4) > 0.999);
    assert!(isotropic().coherency(1.0) < 1e-6);
    assert_eq!(Coherence::Independent.coherency(0.01), 0.0);
}

/// Welch estimates from the pair (left, right): for each bin in `bins`, the
/// wavenumber (cycle/m) and the summed auto-spectra of each side and their
/// cross-spectrum (Hann-windowed segments of `m` samples, 50 % overlap,
/// each demeaned; a direct DFT at the bins). Sums, not means: the caller
/// adds over roads and normalises.
#[derive(Clone, Default)]
struct Spectra {
    left: f64,
    right: f64,
    cross_re: f64,
    cross_im: f64,
    segments: usize,
}

fn accumulate(out: &mut [Spectra], left: &[f64], right: &[f64], m: usize, bins: &[usize]) {
    let window: Vec<f64> = (0..m)
        .map(|j| 0.5 * (1.0 - (2.0 * PI * j as f64 / m as f64).cos()))
        .collect();
    let twiddles: Vec<Vec<(f64, f64)>> = bins
        .iter()
        .map(|&k| {
            (0..m)
                .map(|j| (2.0 * PI * (j * k % m) as f64 / m as f64).sin_cos())
                .collect()
        })
        .collect();
    let dft = |seg: &[f64], twiddle: &[(f64, f64)]| {
        let mean = seg.iter().sum::<f64>() / m as f64;
        let (mut re, mut im) = (0.0, 0.0);
        for ((&v, &w), &(s, c)) in seg.iter().zip(&window).zip(twiddle) {
            re += w * (v - mean) * c;
            im -= w * (v - mean) * s;
        }
        (re, im)
    };
    let mut start = 0;
    while start + m <= left.len() {
        let (l, r) = (&left[start..start + m], &right[start..start + m]);
        for (slot, twiddle) in out.iter_mut().zip(&twiddles) {
            let ((lr, li), (rr, ri)) = (dft(l, twiddle), dft(r, twiddle));
            slot.left += lr * lr + li * li;
            slot.right += rr * rr + ri * ri;
            // conj(L) R
            slot.cross_re += lr * rr + li * ri;
            slot.cross_im += lr * ri - li * rr;
            slot.segments += 1;
        }
        start += m / 2;
    }
}

fn long_road(coherence: Coherence) -> Iso8608 {
    Iso8608 {
        class: RoadClass::D,
        length: 20_000.0,
        dx: 0.1,
        coherence,
        ..Iso8608::default()
    }
}

#[test]
fn generated_roads_have_the_models_coherence_and_the_class_psd() {
    let spec = long_road(isotropic());
    let (m, dx) = (4096, spec.dx);
    // Bins k of segments m dx = 409.6 m long: n = k / (m dx).
    let bins = [12, 25, 41, 82, 164];
    let mut spectra = vec![Spectra::default(); bins.len()];
    for seed in 0..24 {
        let road = spec.build(seed).unwrap();
        accumulate(
            &mut spectra,
            road.left.heights(),
            road.right.heights(),
            m,
            &bins,
        );
    }
    let w2: f64 = (0..m)
        .map(|j| (0.5 * (1.0 - (2.0 * PI * j as f64 / m as f64).cos())).powi(2))
        .sum();
    for (s, &k) in spectra.iter().zip(&bins) {
        let n = k as f64 / (m as f64 * dx);
        let estimate = (s.cross_re.powi(2) + s.cross_im.powi(2)) / (s.left * s.right);
        let model = isotropic().squared(n);
        println!("n = {n:.4} cycle/m: γ² estimated {estimate:.4}, model {model:.4}");
        // The estimate's standard deviation is about sqrt(2/N) γ (1 − γ²)
        // for N independent segments (Bendat & Piersol, Random Data, 4th
        // ed., eq. 9.82): below 0.01 for the ~2,300 half-overlapped
        // segments here; the Hann window smooths γ² over ±2 bins
        // (±0.005 cycle/m), which shifts it by less than 0.02 at the
        // lowest bin. The cross-spectrum's imaginary part is noise.
        assert!(
            (estimate - model).abs() < 0.03,
            "n = {n:.4} cycle/m: estimated γ² {estimate:.4}, model {model:.4}"
        );
        assert!(s.cross_im.abs() < 0.1 * s.left.max(s.right));
        // Each side keeps the class's PSD, Gd(n) = 1024e-6 (n / 0.1)^−2:
        // one-sided, 2 dx |DFT|² / Σ w², averaged; within 8 %, several
        // standard deviations of a mean over ~2,300 segments, and the
        // window's smoothing of n^−2.
        let gd = spec.psd(n);
        for (side, sum) in [("left", s.left), ("right", s.right)] {
            let psd = 2.0 * dx * sum / w2 / s.segments as f64;
            assert!(
                (psd / gd - 1.0).abs() < 0.08,
                "{side} PSD at n = {n:.4}: {psd:.4e}, class D {gd:.4e}"
            );
        }
    }
}

/// The right side of a short coherent road written out: the direct sum
/// Σ |c_i| cos(2π n_i x + arg c_i) with c_i = ρ_i A_i e^{iφ_i} +
/// sqrt(1 − ρ_i²) A_i e^{iφ'_i}, the phases φ (left) then φ' drawn from
/// ChaCha8 seeded with `seed`.
fn right_by_direct_sum(spec: &Iso8608, seed: u64, x: f64) -> f64 {
    let (bands, dn) = (spec.harmonics(), spec.band_width());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let left: Vec<f64> = (0..bands).map(|_| TAU * rng.random::<f64>()).collect();
    let other: Vec<f64> = (0..bands).map(|_| TAU * rng.random::<f64>()).collect();
    (0..bands)
        .map(|i| {
            let n = spec.n_min + (i as f64 + 0.5) * dn;
            let a = (2.0 * spec.psd(n) * dn).sqrt();
            let rho = spec.coherence.coherency(n);
            let re = rho * left[i].cos() + (1.0 - rho * rho).sqrt() * other[i].cos();
            let im = rho * left[i].sin() + (1.0 - rho * rho).sqrt() * other[i].sin();
            a * (re * (TAU * n * x).cos() - im * (TAU * n * x).sin())
        })
        .sum()
}

#[test]
fn a_coherent_road_mixes_each_harmonic_and_keeps_the_left_side() {
    let spec = Iso8608 {
        length: 60.0,
        bands: Some(300),
        coherence: isotropic(),
        ..Iso8608::default()
    };
    let independent = Iso8608 {
        coherence: Coherence::Independent,
        ..spec.clone()
    };
    let (coherent, plain) = (spec.build(9).unwrap(), independent.build(9).unwrap());
    // The left side is the same road bit for bit; the right is not.
    assert!(coherent.left == plain.left, "the left side changed");
    assert!(coherent.right != plain.right, "the right side did not");
    for j in [0, 1, 777, 2048, 2999] {
        let x = j as f64 * spec.dx;
        let want = right_by_direct_sum(&spec, 9, x);
        let got = coherent.right.heights()[j];
        assert!((got - want).abs() < 1e-12, "x = {x}: {got} vs {want}");
    }
}

#[test]
fn the_default_is_isotropic_over_the_gauge_and_absent_from_json() {
    // From model version 3. The reference vehicle's gauge is its width.
    assert_eq!(Iso8608::default().coherence, isotropic());
    assert_eq!(env_core::VehicleParams::default().hull.gauge, GAUGE);
    let spec = ScenarioSpec::class_d(20.0, 1);
    let json = serde_json::to_value(&spec).unwrap();
    assert!(json.get("coherence").is_none(), "{json}");
    let independent: ScenarioSpec = serde_json::from_str(
        r#"{"kind": "iso8608", "class": "D", "speed_kmh": 20, "length": 200, "seed": 1,
            "coherence": "independent"}"#,
    )
    .unwrap();
    let ScenarioSpec::Iso8608 { coherence, .. } = &independent else {
        panic!("{independent:?}")
    };
    assert_eq!(*coherence, Coherence::Independent);
    assert_eq!(
        serde_json::to_value(&independent).unwrap()["coherence"],
        "independent"
    );
    let (a, b) = (spec.build().unwrap(), independent.build().unwrap());
    assert!(a.road.left == b.road.left, "the left side changed");
    assert!(a.road.right != b.road.right, "the right side did not");
}

#[test]
fn bad_coherence_is_rejected_by_name() {
    let message = |spec: Iso8608| spec.validate().unwrap_err().to_string();
    for width in [0.0, -1.0, f64::NAN, 1e3] {
        let m = message(Iso8608 {
            coherence: Coherence::Isotropic { track_width: width },
            ..Iso8608::default()
        });
        assert!(m.contains("iso8608.coherence.track_width"), "{m}");
    }
    let m = message(Iso8608 {
        coherence: isotropic(),
        correlation: 0.5,
        ..Iso8608::default()
    });
    assert!(m.contains("iso8608.correlation"), "{m}");
    let mut spec = ScenarioSpec::class_d(20.0, 1);
    if let ScenarioSpec::Iso8608 { coherence, .. } = &mut spec {
        *coherence = Coherence::Isotropic { track_width: -2.0 };
    }
    let m = spec.validate().unwrap_err().to_string();
    assert!(m.contains("scenario.coherence.track_width"), "{m}");
    let mix = env_core::scenario::TrainMix {
        coherence: Coherence::Isotropic { track_width: 0.0 },
        ..Default::default()
    };
    let m = mix.validate().unwrap_err().to_string();
    assert!(m.contains("scenario.coherence.track_width"), "{m}");
}

#[test]
fn the_training_mix_draws_roads_of_its_coherence() {
    let mix = env_core::scenario::TrainMix {
        coherence: isotropic(),
        ..Default::default()
    };
    let spec = ScenarioSpec::Train(mix);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let drawn = spec.sample(&mut rng);
    let ScenarioSpec::Iso8608 { coherence, .. } = drawn else {
        panic!("{drawn:?}")
    };
    assert_eq!(coherence, isotropic());
    let independent = ScenarioSpec::Train(env_core::scenario::TrainMix {
        coherence: Coherence::Independent,
        ..Default::default()
    })
    .sample(&mut ChaCha8Rng::seed_from_u64(2));
    assert!(matches!(
        independent,
        ScenarioSpec::Iso8608 {
            coherence: Coherence::Independent,
            ..
        }
    ));
}
