//! Where each coordinate lives in the flat state vector.
//!
//! The state is y = [q | v | h]: generalised positions q, their velocities v
//! (same layout), and the hydraulic states h. q holds the hull (x, z, pitch,
//! roll), then each side's block, left then right. A side's block is laid out
//! struct-of-arrays: all shoes' x, all z, all angles; then the six road-arm
//! bodies' x, z, angle; the idler-arm body's x, z, angle; the sprocket angle.
//! With the compliant drive line q ends with each side's engine-side angle ψ,
//! left then right ([`super::drive_line`]); with the rigid one it has none.
//! h holds, per side, the oil column's coordinate (p_L in the paper's
//! hydraulics) and the spool displacement.

use crate::Side;
use crate::running_gear::ROAD_WHEELS;

/// Hull coordinates in q.
pub const HULL_X: usize = 0;
pub const HULL_Z: usize = 1;
pub const HULL_PITCH: usize = 2;
pub const HULL_ROLL: usize = 3;
const HULL_DOF: usize = 4;

/// Index arithmetic for a vehicle with `shoes` shoes a side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Shoes a side.
    pub shoes: usize,
    /// Whether q carries the compliant drive line's engine-side angles.
    pub compliant_drive: bool,
}

impl Layout {
    /// Coordinates in one side's block.
    pub const fn side_dof(self) -> usize {
        3 * self.shoes + 3 * ROAD_WHEELS + 3 + 1
    }
    /// Length of q (and of v).
    pub const fn nq(self) -> usize {
        HULL_DOF + 2 * self.side_dof() + if self.compliant_drive { 2 } else { 0 }
    }
    /// Length of the whole state y.
    pub const fn state_len(self) -> usize {
        2 * self.nq() + 4
    }
    /// Start of `side`'s block in q.
    pub const fn side(self, side: Side) -> usize {
        HULL_DOF + side as usize * self.side_dof()
    }
    /// Shoe coordinates of `side`: (x, z, angle) starts; index with the shoe.
    pub const fn shoes(self, side: Side) -> [usize; 3] {
        let b = self.side(side);
        [b, b + self.shoes, b + 2 * self.shoes]
    }
    /// Road-arm body coordinates of `side`: (x, z, angle) starts; index with
    /// the station 0 (front) … 5 (rear).
    pub const fn arms(self, side: Side) -> [usize; 3] {
        let b = self.side(side) + 3 * self.shoes;
        [b, b + ROAD_WHEELS, b + 2 * ROAD_WHEELS]
    }
    /// Idler-arm body coordinates of `side`: x, z, angle.
    pub const fn idler(self, side: Side) -> [usize; 3] {
        let b = self.side(side) + 3 * self.shoes + 3 * ROAD_WHEELS;
        [b, b + 1, b + 2]
    }
    /// Sprocket angle of `side`.
    pub const fn sprocket(self, side: Side) -> usize {
        self.side(side) + 3 * self.shoes + 3 * ROAD_WHEELS + 3
    }
    /// Engine-side angle ψ of `side` (compliant drive line only).
    pub const fn engine(self, side: Side) -> usize {
        HULL_DOF + 2 * self.side_dof() + side as usize
    }
    /// The oil column's coordinate of `side` in y: p_L in the paper's
    /// hydraulics; [`crate::hydraulics::HydraulicParams::load_pressure`]
    /// converts.
    pub const fn oil_column(self, side: Side) -> usize {
        2 * self.nq() + 2 * side as usize
    }
    /// Spool displacement of `side` in y.
    pub const fn spool(self, side: Side) -> usize {
        self.oil_column(side) + 1
    }
    /// Whether coordinate `k` of q is an angle (rad), not a position (m).
    pub fn is_angle(self, k: usize) -> bool {
        if k < HULL_DOF {
            return k == HULL_PITCH || k == HULL_ROLL;
        }
        if k >= HULL_DOF + 2 * self.side_dof() {
            return true;
        }
        let (n, j) = (self.shoes, (k - HULL_DOF) % self.side_dof());
        let arms = 3 * n;
        let idler = arms + 3 * ROAD_WHEELS;
        (2 * n..arms).contains(&j)
            || (arms + 2 * ROAD_WHEELS..idler).contains(&j)
            || j == idler + 2
            || j == idler + 3
    }
    /// A readable name for coordinate `i` of y, for error messages.
    pub fn name(self, i: usize) -> String {
        let nq = self.nq();
        if i >= 2 * nq {
            let side = if (i - 2 * nq) < 2 { "left" } else { "right" };
            let what = if (i - 2 * nq).is_multiple_of(2) {
                "load pressure"
            } else {
                "spool"
            };
            return format!("{side} {what}");
        }
        let (rate, q) = if i >= nq { (" rate", i - nq) } else { ("", i) };
        let hull = ["hull x", "hull z", "hull pitch", "hull roll"];
        if q < HULL_DOF {
            return format!("{}{rate}", hull[q]);
        }
        if q >= HULL_DOF + 2 * self.side_dof() {
            let side = ["left", "right"][q - HULL_DOF - 2 * self.side_dof()];
            return format!("{side} engine-side angle{rate}");
        }
        let side_index = (q - HULL_DOF) / self.side_dof();
        let side = if side_index == 0 { "left" } else { "right" };
        let k = (q - HULL_DOF) % self.side_dof();
        let axis = ["x", "z", "angle"];
        let n = self.shoes;
        let what = if k < 3 * n {
            format!("shoe {} {}", k % n, axis[k / n])
        } else if k < 3 * n + 3 * ROAD_WHEELS {
            let j = k - 3 * n;
            format!("road arm {} {}", j % ROAD_WHEELS + 1, axis[j / ROAD_WHEELS])
        } else if k < 3 * n + 3 * ROAD_WHEELS + 3 {
            format!("idler arm {}", axis[k - 3 * n - 3 * ROAD_WHEELS])
        } else {
            "sprocket angle".to_string()
        };
        format!("{side} {what}{rate}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_the_coordinates_named_as_angles() {
        for compliant_drive in [false, true] {
            let layout = Layout {
                shoes: 7,
                compliant_drive,
            };
            for k in 0..layout.nq() {
                let name = layout.name(k);
                let named = name.ends_with("angle") || name == "hull pitch" || name == "hull roll";
                assert_eq!(layout.is_angle(k), named, "{k}: {name}");
            }
        }
    }
}
