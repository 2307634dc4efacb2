//! Coherence of the left and right wheel paths of a random road: how much of
//! each wavenumber's roughness the two tracks share.

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};

/// How the right track's ISO 8608 profile relates to the left's, wavenumber
/// by wavenumber. Each side keeps its class's PSD Gd(n) whichever is chosen;
/// what changes is the squared coherence γ²(n) = |G_LR(n)|² / (G_L(n) G_R(n))
/// of the pair, and with it the roll the road excites.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Coherence {
    /// γ² = 0: the two tracks are independent (or related only by the road's
    /// frequency-independent `correlation`). The default up to model
    /// version 2; it overstates the roll a road excites.
    Independent,
    /// An isotropic road surface (Dodds & Robson, "The description of road
    /// surface roughness", J. Sound Vib. 31(2), 1973; Kamash & Robson, "The
    /// application of isotropy in road surface modelling", J. Sound Vib.
    /// 57(1), 1978): the surface's statistics are the same in every
    /// direction, so the one profile PSD fixes the cross-spectrum of any two
    /// parallel tracks. For Gd(n) ∝ n^−2 (ISO 8608's waviness w = 2) the
    /// surface's two-dimensional PSD is S(κ) ∝ κ^−3 (Gd(n) = ∫ S(√(n² + m²))
    /// dm over the lateral wavenumber m), and the tracks' coherency, the
    /// real cross-spectrum over the PSD, is
    ///
    /// ρ(n) = ∫ S cos(2π m B) dm / ∫ S dm = z K₁(z), z = 2π n B,
    ///
    /// with K₁ the modified Bessel function of the second kind and B the
    /// track width; γ²(n) = ρ(n)². ρ → 1 as n → 0 (long waves lift both
    /// tracks) and falls to ½ at z ≈ 1.257, i.e. n ≈ 0.071 cycle/m (14 m
    /// waves) for B = 2.80 m. Measured roads are somewhat more coherent than
    /// isotropy predicts at short waves (Bogsjö, "Coherence of road
    /// roughness in left and right wheel-path", Vehicle System Dynamics 46,
    /// 2008); isotropy is the published model with no parameter beyond B.
    /// The default from model version 3, over the reference vehicle's
    /// gauge ([`REFERENCE_TRACK_WIDTH`]); a vehicle of another gauge sets
    /// its own.
    Isotropic {
        /// Distance between the centre lines of the two tracks (m): the
        /// vehicle's gauge, `hull.gauge`, 2.80 m for the reference vehicle
        /// (vehicle.md, "track gauge").
        track_width: f64,
    },
}

/// The reference vehicle's gauge (m), the default coherence's track width:
/// `hull.gauge`'s default (vehicle.md, "track gauge").
pub const REFERENCE_TRACK_WIDTH: f64 = 2.80;

impl Default for Coherence {
    fn default() -> Self {
        Coherence::Isotropic {
            track_width: REFERENCE_TRACK_WIDTH,
        }
    }
}

/// The largest track width accepted (m): far beyond any vehicle, but keeps
/// z = 2π n B finite for every ISO 8608 wavenumber.
const MAX_TRACK_WIDTH: f64 = 100.0;

impl Coherence {
    /// Whether the tracks are independent.
    pub fn is_independent(&self) -> bool {
        *self == Coherence::Independent
    }

    /// Whether this is the default coherence (configs leave it out).
    pub fn is_default(&self) -> bool {
        *self == Coherence::default()
    }

    /// Checks the fields, named under `field` (e.g. `iso8608.coherence`).
    pub fn validate(&self, field: &str) -> Result<(), ParamError> {
        match *self {
            Coherence::Independent => Ok(()),
            Coherence::Isotropic { track_width } => {
                let name = format!("{field}.track_width");
                error::positive(&name, track_width)?;
                if track_width > MAX_TRACK_WIDTH {
                    return Err(error::out_of_range(
                        &name,
                        track_width,
                        format!("at most {MAX_TRACK_WIDTH} m"),
                    ));
                }
                Ok(())
            }
        }
    }

    /// The coherency ρ(n) = √γ²(n) at wavenumber `n` (cycle/m), in [0, 1]:
    /// the weight of the left track's harmonic in the right's.
    pub fn coherency(&self, n: f64) -> f64 {
        match *self {
            Coherence::Independent => 0.0,
            Coherence::Isotropic { track_width } => {
                let z = std::f64::consts::TAU * n * track_width;
                (z * bessel_k1(z)).clamp(0.0, 1.0)
            }
        }
    }

    /// The squared coherence γ²(n) at wavenumber `n` (cycle/m).
    pub fn squared(&self, n: f64) -> f64 {
        self.coherency(n).powi(2)
    }
}

/// K₁(x), the modified Bessel function of the second kind of order 1, for
/// x > 0, by the polynomial approximations of Abramowitz & Stegun,
/// *Handbook of Mathematical Functions* (1964): 9.8.7 for x ≤ 2 (absolute
/// error of x K₁(x) below 8e-9, with I₁ from 9.8.3) and 9.8.8 above
/// (relative error below 2.2e-7 · e^−x/√x of √x e^x K₁(x)).
pub fn bessel_k1(x: f64) -> f64 {
    if x <= 2.0 {
        let t = (x / 2.0).powi(2);
        // A&S 9.8.7: x K₁(x) = x ln(x/2) I₁(x) + 1 + Σ c_k (x/2)^(2k).
        let series = 1.0
            + t * (0.15443144
                + t * (-0.67278579
                    + t * (-0.18156897 + t * (-0.01919402 + t * (-0.00110404 - t * 0.00004686)))));
        ((x * (x / 2.0).ln() * bessel_i1(x)) + series) / x
    } else {
        let t = 2.0 / x;
        // A&S 9.8.8: √x e^x K₁(x) = Σ c_k (2/x)^k.
        let series = 1.25331414
            + t * (0.23498619
                + t * (-0.03655620
                    + t * (0.01504268 + t * (-0.00780353 + t * (0.00325614 - t * 0.00068245)))));
        series * (-x).exp() / x.sqrt()
    }
}

/// I₁(x) for |x| ≤ 3.75, by Abramowitz & Stegun 9.8.3 (absolute error of
/// I₁(x)/x below 8e-9).
fn bessel_i1(x: f64) -> f64 {
    let t = (x / 3.75).powi(2);
    x * (0.5
        + t * (0.87890594
            + t * (0.51498869
                + t * (0.15084934 + t * (0.02658733 + t * (0.00301532 + t * 0.00032411))))))
}
