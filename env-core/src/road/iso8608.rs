//! ISO 8608 random roads: the roughness classes, and a class's profile
//! synthesised by harmonic superposition, evaluated by one FFT.

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlannerScalar};
use serde::{Deserialize, Serialize};

use super::{Coherence, MAX_LENGTH, MAX_POINTS, Profile, Road};
use crate::error::{self, ParamError};

/// ISO 8608 road roughness classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RoadClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl RoadClass {
    /// All classes, smoothest first.
    pub const ALL: [RoadClass; 8] = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
        RoadClass::F,
        RoadClass::G,
        RoadClass::H,
    ];

    /// Gd(n0), the class's mean displacement PSD at n0 = 0.1 cycle/m (m³):
    /// 4^(k+1) · 1e-6 for k = 1 (A) … 8 (H). Class D: 1024e-6.
    pub fn psd_at_n0(self) -> f64 {
        let k = self as i32 + 1;
        4f64.powi(k + 1) * 1e-6
    }
}

impl fmt::Display for RoadClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:?}")
    }
}

impl FromStr for RoadClass {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RoadClass::ALL
            .into_iter()
            .find(|c| c.to_string().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("unknown ISO 8608 road class {s:?}: expected one of A–H"))
    }
}

/// ISO 8608 reference spatial frequency n0 (cycle/m).
pub const ISO_N0: f64 = 0.1;

/// The most points M the FFT of an ISO 8608 road may have (see [`Iso8608`]):
/// 2^25 ≈ 3.4e7, above [`MAX_POINTS`], so that every road the length and
/// point limits allow can be built with the default `bands` (M ≈ length/dx).
/// The FFT holds 16 bytes a point, and rustfft's plan and scratch about as
/// much again each (more for a length with a large prime factor, which
/// rustfft transforms by Rader's or Bluestein's algorithm): 1.1 GB measured
/// at M = 2e7 (100 km at 0.005 m), 1.7 GB at M ≈ 3e7.
pub const MAX_FFT_POINTS: usize = 1 << 25;

/// A random road of an ISO 8608 class, by harmonic superposition.
///
/// ISO 8608 (*Mechanical vibration — Road surface profiles — Reporting of
/// measured data*) gives each class a displacement PSD Gd(n) = Gd(n0)
/// (n / n0)^−2, n0 = 0.1 cycle/m. The profile is a sum of harmonics with
/// random phases (the spectral representation of a Gaussian process,
/// Shinozuka & Jan, J. Sound Vib. 25, 1972; evaluated by FFT as in Shinozuka
/// & Deodatis, Appl. Mech. Rev. 44, 1991):
///
/// h(x) = Σ_{i < bands} A_i cos(2π n_i x + φ_i), A_i = sqrt(2 Gd(n_i) Δn),
/// n_i = n_min + (i + ½) Δn,
///
/// the midpoints of `bands` equal bands of width Δn starting at n_min, with
/// φ_i uniform on [0, 2π): one draw per harmonic, in order, from a ChaCha8
/// generator seeded with the seed, all of the left side's before all of the
/// independent side's (see `correlation`).
///
/// Δn is dn = (n_max − n_min)/bands adjusted so that on the table's grid
/// x_j = j dx the sum is a discrete Fourier transform: Δn = q / (M dx) for
/// integers q ≥ 1 and M, so that
///
/// h_j = Re( e^{2πi (n_min + Δn/2) j dx} · X_{j mod M} ),
/// X_k = Σ_i A_i e^{iφ_i} e^{2πi (i q) k / M},
///
/// one unnormalised inverse FFT of length M (the coefficients zero-padded
/// from `bands` to M; rustfft's scalar planner, any M) and one phasor per
/// point: O(points + M log M) work instead of O(points · bands). X is
/// periodic in k with period M, so j mod M is exact where the table has more
/// than M points. The phasor's phase (n_min + Δn/2) j dx is reduced modulo 1
/// in double-double arithmetic, so it is exact to rounding at any j.
///
/// M = round(q / (dn dx)) with q = max(1, ⌊dn dx · points⌋), points the rough
/// section's table points: with the default `bands`, q = 1, so M =
/// round(1 / (dn dx)) ≥ length/dx − ½ and the profile, like a sum at
/// spacing dn, does not repeat within its length; only a few explicit
/// `bands` on a long table take q > 1, which keeps M near points. Either way
/// Δn differs from dn by at most 1/(2M) relative (1.2e-5 for the default
/// 200 m road at dx = 0.02 m, M = 17737; nothing but rounding at whole
/// kilometres, where 1/(dn dx) is an integer). n_max is honoured to within
/// that: the top band edge is n_min + bands · Δn = n_max + bands (Δn − dn).
/// [`Iso8608::band_width`] gives Δn. M may not exceed [`MAX_FFT_POINTS`]
/// (an error names `iso8608.bands`). The FFT is single-threaded, and its plan
/// depends only on M and not on the processor's features, so a seed gives
/// the same road bit for bit wherever the same build runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Iso8608 {
    /// Roughness class.
    pub class: RoadClass,
    /// Profile length (m).
    pub length: f64,
    /// Table spacing (m).
    pub dx: f64,
    /// Lowest spatial frequency (cycle/m): the bottom edge of the lowest band.
    pub n_min: f64,
    /// Highest spatial frequency (cycle/m): the top edge of the highest band,
    /// to within `bands` · |Δn − dn| (see [`Iso8608`]); must stay below the
    /// table's Nyquist frequency 1 / (2 dx).
    pub n_max: f64,
    /// Number of harmonics, one per band of width Δn ≈ (n_max − n_min)/bands
    /// (see [`Iso8608`]); `None` picks max(1000, ⌈length · (n_max − n_min)⌉),
    /// so that the harmonics are at most about 1/length apart and the profile
    /// does not repeat within its length. The FFT's length M grows as
    /// bands / ((n_max − n_min) dx) and is limited to [`MAX_FFT_POINTS`].
    pub bands: Option<usize>,
    /// Correlation of the right track's profile with the left's, in [0, 1]:
    /// h_right = ρ h_left + sqrt(1 − ρ²) h_independent. 0 (default) makes them
    /// independent, 1 identical; either way each side has the class's PSD.
    /// Only with the default `coherence`.
    pub correlation: f64,
    /// Coherence of the two tracks, wavenumber by wavenumber: each of the
    /// right side's harmonics is ρ_i c_i + sqrt(1 − ρ_i²) c'_i, with c_i the
    /// left side's complex amplitude A_i e^{iφ_i}, c'_i the independent
    /// side's and ρ_i = [`Coherence::coherency`] at n_i. The expected power
    /// of every right harmonic stays A_i², so each side keeps the class's
    /// PSD, and the pair's squared coherence is ρ_i² (the harmonics' phases
    /// are independent and uniform). The left side, and with the default
    /// `Independent` the right side too, are the same road bit for bit.
    pub coherence: Coherence,
    /// Flat road before the rough section (m): the table covers
    /// `[0, lead_in + length]` and the rough section starts at `lead_in`.
    pub lead_in: f64,
    /// Length over which the roughness fades in with a raised-cosine ramp
    /// from the start of the rough section (m), so the vehicle meets no step.
    pub fade_in: f64,
}

impl Default for Iso8608 {
    fn default() -> Self {
        Self {
            class: RoadClass::D,
            length: 200.0,
            dx: 0.02,
            n_min: 0.011,
            n_max: 2.83,
            bands: None,
            correlation: 0.0,
            coherence: Coherence::default(),
            lead_in: 0.0,
            fade_in: 0.0,
        }
    }
}

impl Iso8608 {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("iso8608.length", self.length)?;
        error::positive("iso8608.dx", self.dx)?;
        error::positive("iso8608.n_min", self.n_min)?;
        error::positive("iso8608.n_max", self.n_max)?;
        if self.dx > self.length {
            return Err(error::out_of_range(
                "iso8608.dx",
                self.dx,
                format!("must not exceed the length {} m", self.length),
            ));
        }
        if self.length > MAX_LENGTH || self.lead_in > MAX_LENGTH {
            return Err(error::out_of_range(
                "iso8608.length",
                self.length + self.lead_in,
                format!("roads are limited to {MAX_LENGTH} m"),
            ));
        }
        if (self.length + self.lead_in) / self.dx > MAX_POINTS {
            return Err(error::out_of_range(
                "iso8608.dx",
                self.dx,
                format!(
                    "too fine for {} m: the table would exceed {MAX_POINTS} points",
                    self.length + self.lead_in
                ),
            ));
        }
        if self.n_max <= self.n_min {
            return Err(error::out_of_range(
                "iso8608.n_max",
                self.n_max,
                format!("must exceed n_min = {}", self.n_min),
            ));
        }
        if self.n_max >= 0.5 / self.dx {
            return Err(error::out_of_range(
                "iso8608.n_max",
                self.n_max,
                format!(
                    "must stay below the Nyquist frequency 1/(2 dx) = {} cycle/m",
                    0.5 / self.dx
                ),
            ));
        }
        if self.bands == Some(0) {
            return Err(error::out_of_range(
                "iso8608.bands",
                0.0,
                "need at least one band",
            ));
        }
        let (m, _) = self.fft_grid();
        if m > MAX_FFT_POINTS as f64 {
            return Err(error::out_of_range(
                "iso8608.bands",
                self.harmonics() as f64,
                format!(
                    "harmonics (n_max − n_min)/bands = {:e} cycle/m apart at dx = {} m \
                     need an FFT of {m:.4e} points, over the limit of {MAX_FFT_POINTS}: \
                     use fewer bands, a wider n_min..n_max or a coarser dx",
                    (self.n_max - self.n_min) / self.harmonics() as f64,
                    self.dx
                ),
            ));
        }
        error::non_negative("iso8608.lead_in", self.lead_in)?;
        error::non_negative("iso8608.fade_in", self.fade_in)?;
        if self.fade_in > self.length {
            return Err(error::out_of_range(
                "iso8608.fade_in",
                self.fade_in,
                format!("must not exceed the length {} m", self.length),
            ));
        }
        error::finite("iso8608.correlation", self.correlation)?;
        if !(0.0..=1.0).contains(&self.correlation) {
            return Err(error::out_of_range(
                "iso8608.correlation",
                self.correlation,
                "must lie in [0, 1]",
            ));
        }
        self.coherence.validate("iso8608.coherence")?;
        if !self.coherence.is_independent() && self.correlation != 0.0 {
            return Err(error::out_of_range(
                "iso8608.correlation",
                self.correlation,
                "must be 0 with a coherence model: the model sets how the sides relate",
            ));
        }
        Ok(())
    }

    /// The number of harmonics used.
    pub fn harmonics(&self) -> usize {
        self.bands.unwrap_or_else(|| {
            ((self.length * (self.n_max - self.n_min)).ceil() as usize).max(1000)
        })
    }

    /// The rough section's table points, at x = j dx for j < points.
    fn rough_points(&self) -> usize {
        (self.length / self.dx).floor() as usize + 1
    }

    /// The points of each side's table, lead-in included, as a float (a
    /// length not yet validated may give any number): what memory a road
    /// of this spec takes, known before it is built.
    pub fn table_points(&self) -> f64 {
        (self.lead_in / self.dx).round() + (self.length / self.dx).floor() + 1.0
    }

    /// The FFT's grid (M, q), with Δn = q / (M dx) (see [`Iso8608`]), as
    /// floats: M may be past any limit before [`Iso8608::validate`] has
    /// checked it.
    fn fft_grid(&self) -> (f64, f64) {
        // dn dx, the harmonics' step in cycles per table point.
        let step = (self.n_max - self.n_min) / self.harmonics() as f64 * self.dx;
        let q = (step * self.rough_points() as f64).floor().max(1.0);
        ((q / step).round().max(1.0), q)
    }

    /// Δn, the band width and the spacing of the harmonics used (cycle/m):
    /// (n_max − n_min)/bands adjusted to the FFT's grid (see [`Iso8608`]).
    pub fn band_width(&self) -> f64 {
        let (m, q) = self.fft_grid();
        q / (m * self.dx)
    }

    /// Gd(n), the class's displacement PSD (m³ = m² per cycle/m).
    pub fn psd(&self, n: f64) -> f64 {
        self.class.psd_at_n0() * (n / ISO_N0).powi(-2)
    }

    /// σ² = ∫ Gd(n) dn over `[n_min, n_max]` (m²), the variance the profile
    /// aims at.
    pub fn band_variance(&self) -> f64 {
        self.class.psd_at_n0() * ISO_N0 * ISO_N0 * (1.0 / self.n_min - 1.0 / self.n_max)
    }

    /// Puts the flat lead-in before `rough` (sampled from its own x = 0) and
    /// fades it in.
    fn with_lead_in(&self, rough: Vec<f64>) -> Vec<f64> {
        let lead = (self.lead_in / self.dx).round() as usize;
        let mut heights = vec![0.0; lead];
        heights.extend(rough.iter().enumerate().map(|(i, h)| {
            let x = i as f64 * self.dx;
            if x < self.fade_in {
                h * 0.5 * (1.0 - (std::f64::consts::PI * x / self.fade_in).cos())
            } else {
                *h
            }
        }));
        heights
    }

    /// Builds the road; the same seed gives the same road.
    pub fn build(&self, seed: u64) -> Result<Road, ParamError> {
        self.validate()?;
        let points = self.rough_points();
        let (m, q) = self.fft_grid();
        let (m, q) = (m as usize, q as usize);
        let dn = self.band_width();
        let amplitudes: Vec<f64> = (0..self.harmonics())
            .map(|i| {
                let n = self.n_min + (i as f64 + 0.5) * dn;
                (2.0 * self.psd(n) * dn).sqrt()
            })
            .collect();
        let synthesis = Synthesis::new(m, self.dx, self.n_min + 0.5 * dn, points);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut draw = || -> Vec<Complex<f64>> {
            amplitudes
                .iter()
                .map(|a| {
                    let (sin, cos) = (TAU * rng.random::<f64>()).sin_cos();
                    Complex::new(a * cos, a * sin)
                })
                .collect()
        };
        let left = draw();
        let mut independent = draw();
        if !self.coherence.is_independent() {
            for (i, (r, l)) in independent.iter_mut().zip(&left).enumerate() {
                let rho = self.coherence.coherency(self.n_min + (i as f64 + 0.5) * dn);
                *r = l * rho + *r * (1.0 - rho * rho).sqrt();
            }
        }
        let heights = |harmonics: &[Complex<f64>]| {
            let mut spectrum = vec![Complex::new(0.0, 0.0); m];
            for (i, c) in harmonics.iter().enumerate() {
                spectrum[(i * q) % m] += c;
            }
            synthesis.heights(spectrum)
        };
        let (left, independent) = (heights(&left), heights(&independent));
        let rho = self.correlation;
        let right = if rho == 0.0 {
            independent
        } else {
            let c = (1.0 - rho * rho).sqrt();
            left.iter()
                .zip(&independent)
                .map(|(l, r)| rho * l + c * r)
                .collect()
        };
        Ok(Road {
            left: Profile::new(self.dx, self.with_lead_in(left)),
            right: Profile::new(self.dx, self.with_lead_in(right)),
        })
    }
}

/// Re(e^{2πi f0 j dx} X_{j mod M}) for j < `points`, where X is the
/// unnormalised inverse DFT of length M of a spectrum c: the heights
/// Σ_k |c_k| cos(2π (f0 + k/(M dx)) j dx + arg c_k).
struct Synthesis {
    fft: Arc<dyn Fft<f64>>,
    points: usize,
    /// e^{2πi f0 dx k} for k < `BLOCK`.
    fine: Vec<Complex<f64>>,
    /// e^{2πi f0 dx b BLOCK} for each block b of the table.
    coarse: Vec<Complex<f64>>,
}

impl Synthesis {
    /// The points a coarse phasor covers.
    const BLOCK: usize = 1024;

    fn new(m: usize, dx: f64, f0: f64, points: usize) -> Self {
        // f0 dx as a double-double, so that the phase of point j is
        // f0 dx j mod 1 to rounding for any j.
        let hi = f0 * dx;
        let lo = f0.mul_add(dx, -hi);
        let phasor = |j: usize| {
            let (sin, cos) = (TAU * cycles(hi, lo, j)).sin_cos();
            Complex::new(cos, sin)
        };
        Self {
            fft: FftPlannerScalar::new().plan_fft_inverse(m),
            points,
            fine: (0..Self::BLOCK.min(points)).map(phasor).collect(),
            coarse: (0..points.div_ceil(Self::BLOCK))
                .map(|b| phasor(b * Self::BLOCK))
                .collect(),
        }
    }

    /// The heights from `spectrum` (M coefficients), which it transforms in
    /// place.
    fn heights(&self, mut spectrum: Vec<Complex<f64>>) -> Vec<f64> {
        let mut scratch = vec![Complex::new(0.0, 0.0); self.fft.get_inplace_scratch_len()];
        self.fft.process_with_scratch(&mut spectrum, &mut scratch);
        drop(scratch);
        self.coarse
            .iter()
            .flat_map(|coarse| self.fine.iter().map(move |fine| coarse * fine))
            .zip(spectrum.iter().cycle())
            .take(self.points)
            .map(|(w, x)| w.re * x.re - w.im * x.im)
            .collect()
    }
}

/// (hi + lo) j mod 1, in [0, 1]: hi j is split exactly into its rounded value
/// and error, so the result is exact to the rounding of its last steps.
fn cycles(hi: f64, lo: f64, j: usize) -> f64 {
    let j = j as f64;
    let p = hi * j;
    let error = hi.mul_add(j, -p);
    let t = (p - p.floor()) + (error + lo * j);
    t - t.floor()
}
