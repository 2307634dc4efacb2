//! Road profiles: a height table per side, queried by linear interpolation.
//!
//! Heights are metres above the flat design ground (z up), as functions of
//! the longitudinal position x (m). A profile covers `[0, length]`; outside it
//! the end heights continue flat, so a vehicle may start behind the profile
//! or run past its end. A query is one multiply, one floor and two loads, cheap
//! enough for every shoe at every physics step.
//!
//! - `iso8608`: ISO 8608 random roads ([`Iso8608`]), synthesised by FFT.
//! - `coherence`: how the left and right tracks' roughness relate
//!   ([`Coherence`]).
//! - `obstacles`: the paper's obstacle course ([`ObstacleCourse`]).
//! - [`flat`]: a flat road.

mod coherence;
mod iso8608;
mod obstacles;

pub use coherence::{Coherence, REFERENCE_TRACK_WIDTH, bessel_k1};
pub use iso8608::{ISO_N0, Iso8608, MAX_FFT_POINTS, RoadClass};
pub use obstacles::{ObstacleCourse, VARIANT_HEIGHT_SPREAD, VARIANT_SHIFT};

use serde::{Deserialize, Serialize};

use crate::Side;
use crate::error::{self, ParamError};

/// One side's height table on a uniform grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Grid spacing (m).
    dx: f64,
    /// 1 / dx (1/m), so a query multiplies instead of dividing.
    inverse_dx: f64,
    /// Heights at x = i·dx (m).
    heights: Vec<f64>,
}

impl Profile {
    pub(super) fn new(dx: f64, heights: Vec<f64>) -> Self {
        debug_assert!(heights.len() >= 2 && dx > 0.0);
        Self {
            dx,
            inverse_dx: 1.0 / dx,
            heights,
        }
    }

    /// Grid spacing (m).
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Heights at x = i·dx (m).
    pub fn heights(&self) -> &[f64] {
        &self.heights
    }

    /// Height (m) and slope dh/dx at `x` (m). Between grid points the height
    /// is interpolated linearly and the slope is that of the segment; outside
    /// the table the end height continues with zero slope. (Positions are
    /// found by multiplying by 1/dx, so a point on a grid line may be placed
    /// in the segment on either side of it: the height is the same.)
    #[inline]
    pub fn sample(&self, x: f64) -> (f64, f64) {
        let u = x * self.inverse_dx;
        let last = self.heights.len() - 1;
        if u.is_nan() || u <= 0.0 {
            return (self.heights[0], 0.0);
        }
        // u > 0: truncation is floor. Through i64, one instruction on
        // x86-64 (f64 → u64 takes several); past 2^63 both saturate past
        // the table, so the result is the same.
        let i = u as i64 as usize;
        if i >= last {
            return (self.heights[last], 0.0);
        }
        let (h0, h1) = (self.heights[i], self.heights[i + 1]);
        let t = u - i as f64;
        (h0 + t * (h1 - h0), (h1 - h0) * self.inverse_dx)
    }

    /// Height at `x` (m).
    #[inline]
    pub fn height(&self, x: f64) -> f64 {
        self.sample(x).0
    }
}

/// A road: one profile per track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Road {
    /// Under the left track.
    pub left: Profile,
    /// Under the right track.
    pub right: Profile,
}

impl Road {
    /// The profile under `side`.
    pub fn side(&self, side: Side) -> &Profile {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// The length the tables cover (m).
    pub fn length(&self) -> f64 {
        let p = &self.left;
        p.dx * (p.heights.len() - 1) as f64
    }

    /// Adds `bumps` to the heights under both tracks (at the table's grid
    /// points, so a bump's corners are as sharp as the grid allows).
    pub fn add_bumps(&mut self, bumps: &[Bump]) -> Result<(), ParamError> {
        for bump in bumps {
            bump.validate()?;
        }
        for profile in [&mut self.left, &mut self.right] {
            let dx = profile.dx;
            for (i, h) in profile.heights.iter_mut().enumerate() {
                let x = i as f64 * dx;
                *h += bumps.iter().map(|b| b.height_at(x)).sum::<f64>();
            }
        }
        Ok(())
    }
}

/// A symmetric triangular bump across the road, under both tracks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bump {
    /// Where the bump starts (m).
    pub start: f64,
    /// Its height (m).
    pub height: f64,
    /// Its length along the road, the base of the triangle (m).
    pub base: f64,
}

impl Bump {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        error::finite("bump.start", self.start)?;
        error::non_negative("bump.height", self.height)?;
        error::positive("bump.base", self.base)?;
        Ok(())
    }

    /// The bump's height at `x` (m).
    pub fn height_at(&self, x: f64) -> f64 {
        let u = (x - self.start) / self.base;
        if (0.0..=1.0).contains(&u) {
            self.height * (1.0 - (2.0 * u - 1.0).abs())
        } else {
            0.0
        }
    }
}

/// The longest road a profile may cover (m), and the most table points a
/// side: bounds that keep a typo from asking for gigabytes.
pub const MAX_LENGTH: f64 = 100_000.0;
pub const MAX_POINTS: f64 = 2e7;

/// A flat road of `length` (m).
pub fn flat(length: f64) -> Result<Road, ParamError> {
    error::positive("flat.length", length)?;
    if length > MAX_LENGTH {
        return Err(error::out_of_range(
            "flat.length",
            length,
            format!("roads are limited to {MAX_LENGTH} m"),
        ));
    }
    let profile = Profile::new(length, vec![0.0, 0.0]);
    Ok(Road {
        left: profile.clone(),
        right: profile,
    })
}
