//! The orifice-flow servo valve and the cylinder's two chambers, with
//! cavitation: the opt-in alternative to the paper's linear valve (eq. 5).
//!
//! A critically centred, matched and symmetric 4-way spool valve (Merritt,
//! "Hydraulic Control Systems", Wiley 1967, ch. 5). Each metering edge
//! passes the turbulent orifice flow Q = Cd w |x| sgn(Δp) sqrt(2 |Δp| / ρ).
//! For x > 0 supply feeds chamber A (the one that pushes the idler out) and
//! chamber B drains to return; for x < 0 the other two edges open.
//!
//! Chamber pressures are not states: the unit keeps one state, p_L = p_A −
//! p_B, and takes the chambers' mean pressure at p_m = (p_s + p_r) / 2.
//! That is Merritt's result for a matched valve (the two open edges carry
//! the same flow), and a closed symmetric cylinder at mid-stroke keeps it,
//! since its chambers change by equal and opposite amounts. So p_A = p_m +
//! p_L/2 and p_B = p_m − p_L/2 while both hold liquid, and the valve's load
//! flow is the textbook Q_L = Cd w x sqrt((p_s − p_r − sgn(x) p_L) / ρ).
//!
//! Cavitation: no chamber falls below the vapour pressure p_v. Past
//! |p_L| = p_c = 2 (p_m − p_v) the expanding chamber holds p_v (its vapour
//! takes up the volume) and only the other chamber, of volume Vt/2, is
//! compressed: p_L then changes at half the rate, 2 βe / Vt per unit of
//! flow, and the force is what that one chamber can give. The vapour is
//! gone again when the piston returns to where it formed, so the column
//! stays elastic; dissolved-air release, which needs a state, is left out.
//!
//! The state is not p_L but the column coordinate s ([`OrificeParams::column`]),
//! (4 βe / Vt) × the oil displaced, which is linear in the piston's travel
//! on both sides of p_c. Integrating p_L itself, whose rate halves at p_c,
//! let every step that crossed p_c take the wrong rate for part of it: a
//! locked column driven across p_c by the road crept by a few mrad of
//! idler angle over 40 s (README, "What is built", `env-core::hydraulics`).

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};

/// Load pressure at which [`OrificeParams::default`] linearises to the
/// paper's Kq and Kc (Pa): the reference vehicle's settled pretension
/// (10.41 MPa for ≈ 30 kN of span tension, the first row of `tensiongym-sim
/// run`; vehicle.md's estimate was 12.6 MPa), the one steady pressure the
/// paper's tensioner works at.
pub const OPERATING_LOAD_PRESSURE: f64 = 10.4e6;

/// The paper's Kq (m²/s) and Kc (m⁵/(N s)), section 2.2, that the default
/// orifice valve reproduces at its operating point.
pub const PAPER_FLOW_GAIN: f64 = 2.4;
/// See [`PAPER_FLOW_GAIN`].
pub const PAPER_FLOW_PRESSURE_COEFF: f64 = 1.67e-11;

/// Constants of the orifice valve and its cylinder. Pressures are absolute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrificeParams {
    /// p_s, supply pressure (Pa, absolute). 21 MPa (3000 psi), the pressure
    /// servo valves are commonly rated at (Moog's catalogues rate their
    /// valves' flow at 210 bar). It puts the pretension p_L ≈ 10.4 MPa at
    /// half the supply-to-return drop, so the valve can push the working
    /// peaks of the track's tension. 15.7 MPa, which would put the
    /// pretension at the 2/3 of the drop that sizes a servo valve's design
    /// point for the most power (Merritt 1967 ch. 5), was tried first: the
    /// valve then cannot push p_L past the supply, which the tension's
    /// swings reach on flat road at 10 km/h, and the envelope PID's RMS
    /// |L − L0| over the obstacles doubled against the paper's valve.
    pub supply_pressure: f64,
    /// p_r, return (tank) pressure (Pa, absolute): one standard atmosphere,
    /// 101 325 Pa, for a vented tank; the paper takes it as zero gauge.
    pub return_pressure: f64,
    /// p_v, the lowest pressure a chamber can hold (Pa, absolute). 0: the
    /// vapour pressure of mineral hydraulic oil is negligible against MPa
    /// (an engineering estimate; gaseous cavitation from dissolved air
    /// begins nearer 1 bar, and is not modelled).
    pub vapour_pressure: f64,
    /// Cd, discharge coefficient of a metering edge (-). 0.61, the value
    /// for sharp-edged spool ports (Merritt 1967 ch. 3, from von Mises'
    /// ideal-fluid limit of 0.611).
    pub discharge_coeff: f64,
    /// ρ, oil density (kg/m³). 870: an ISO VG 46 mineral hydraulic oil at
    /// 15 °C (data sheets of such oils give 0.86–0.88 g/cm³).
    pub density: f64,
    /// w, area gradient of each metering edge (m of port width per m of
    /// spool travel). Fitted so that the valve's ∂Q_L/∂x at the operating
    /// point is the paper's Kq: w = Kq / (Cd sqrt((p_s − p_r − p_L0) / ρ))
    /// ≈ 0.036 m, the full periphery of an 11 mm spool: a large valve
    /// (≈ 590 L/min at 5 mm and 70 bar of valve drop), as the paper's
    /// Kq = 2.4 m²/s implies.
    pub area_gradient: f64,
    /// C_l, total internal leakage across the piston and the valve's null
    /// (m³/(s Pa)), as the paper's Ctc. 2e-12 leaks 1.25 L/min at the
    /// 10.4 MPa pretension (0.22 kW); the paper's 4.5e-10 leaks 281 L/min
    /// there (49 kW). Engineering estimate: the order of the internal
    /// leakage servo-valve data sheets give (Moog's catalogue: "total
    /// internal flow from pressure to return with control ports blocked",
    /// a few L/min for valves of this size; e.g. < 0.5 % of rated flow at
    /// 210 bar for the D136), while elastomer piston seals leak next to
    /// nothing (drift tests reject a precision cylinder leaking more than a
    /// few mL/min).
    pub leakage_coeff: f64,
}

impl Default for OrificeParams {
    fn default() -> Self {
        let (supply_pressure, return_pressure) = (21e6, 101_325.0);
        let (discharge_coeff, density) = (0.61, 870.0);
        let drop = supply_pressure - return_pressure - OPERATING_LOAD_PRESSURE;
        Self {
            supply_pressure,
            return_pressure,
            vapour_pressure: 0.0,
            discharge_coeff,
            density,
            area_gradient: PAPER_FLOW_GAIN / (discharge_coeff * (drop / density).sqrt()),
            leakage_coeff: 2e-12,
        }
    }
}

/// The two chamber pressures (Pa, absolute).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chambers {
    /// p_A, the chamber that pushes the cylinder longer.
    pub a: f64,
    /// p_B, the chamber that pulls it shorter.
    pub b: f64,
}

impl OrificeParams {
    /// Checks every field, named under `hydraulics.model.orifice`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let field = |name: &str| format!("hydraulics.model.orifice.{name}");
        error::non_negative(&field("vapour_pressure"), self.vapour_pressure)?;
        error::finite(&field("return_pressure"), self.return_pressure)?;
        if self.return_pressure < self.vapour_pressure {
            return Err(error::out_of_range(
                &field("return_pressure"),
                self.return_pressure,
                format!(
                    "must not be below vapour_pressure = {}",
                    self.vapour_pressure
                ),
            ));
        }
        error::finite(&field("supply_pressure"), self.supply_pressure)?;
        if self.supply_pressure <= self.return_pressure {
            return Err(error::out_of_range(
                &field("supply_pressure"),
                self.supply_pressure,
                format!("must exceed return_pressure = {}", self.return_pressure),
            ));
        }
        error::positive(&field("discharge_coeff"), self.discharge_coeff)?;
        if self.discharge_coeff > 1.0 {
            return Err(error::out_of_range(
                &field("discharge_coeff"),
                self.discharge_coeff,
                "must not exceed 1",
            ));
        }
        error::positive(&field("density"), self.density)?;
        error::positive(&field("area_gradient"), self.area_gradient)?;
        error::non_negative(&field("leakage_coeff"), self.leakage_coeff)?;
        Ok(())
    }

    /// p_m, the chambers' mean pressure while both hold liquid (Pa).
    pub fn mean_pressure(&self) -> f64 {
        0.5 * (self.supply_pressure + self.return_pressure)
    }

    /// The |p_L| beyond which one chamber cavitates, 2 (p_m − p_v) (Pa).
    pub fn cavitation_load_pressure(&self) -> f64 {
        2.0 * (self.mean_pressure() - self.vapour_pressure)
    }

    /// The chamber pressures for load pressure `p_l` (Pa).
    pub fn chambers(&self, p_l: f64) -> Chambers {
        let (mean, floor) = (self.mean_pressure(), self.vapour_pressure);
        let (a, b) = (mean + 0.5 * p_l, mean - 0.5 * p_l);
        if b < floor {
            Chambers {
                a: floor + p_l,
                b: floor,
            }
        } else if a < floor {
            Chambers {
                a: floor,
                b: floor - p_l,
            }
        } else {
            Chambers { a, b }
        }
    }

    /// Flow through one metering edge opened by `opening` ≥ 0 (m) with
    /// `drop` (Pa) across it, positive downstream: Cd w x sqrt(2 Δp / ρ),
    /// signed like the drop.
    fn edge(&self, opening: f64, drop: f64) -> f64 {
        self.discharge_coeff
            * self.area_gradient
            * opening
            * (2.0 * drop.abs() / self.density).sqrt().copysign(drop)
    }

    /// The valve's flows at spool `x` (m) and load pressure `p_l` (Pa):
    /// into chamber A and out of chamber B (m³/s).
    pub fn edge_flows(&self, x: f64, p_l: f64) -> (f64, f64) {
        let c = self.chambers(p_l);
        let (s, r) = (self.supply_pressure, self.return_pressure);
        if x >= 0.0 {
            (self.edge(x, s - c.a), self.edge(x, c.b - r))
        } else {
            (-self.edge(-x, c.a - r), -self.edge(-x, s - c.b))
        }
    }

    /// Q_L = (Q_A + Q_B) / 2, the valve's load flow (m³/s).
    pub fn load_flow(&self, x: f64, p_l: f64) -> f64 {
        let (into_a, out_of_b) = self.edge_flows(x, p_l);
        0.5 * (into_a + out_of_b)
    }

    /// The column coordinate s (Pa) at load pressure `p_l`: p_L within
    /// ±p_c, and ±p_c + 2 (p_L ∓ p_c) beyond, where a unit of displaced oil
    /// moves p_L half as much. ds/dt is (4 βe / Vt) × the net flow on both
    /// sides of p_c, so a shut column's s follows the piston exactly.
    pub fn column(&self, p_l: f64) -> f64 {
        let p_c = self.cavitation_load_pressure();
        if p_l.abs() <= p_c {
            p_l
        } else {
            (2.0 * p_l.abs() - p_c).copysign(p_l)
        }
    }

    /// The load pressure p_L (Pa) at column coordinate `s`: the inverse of
    /// [`Self::column`].
    pub fn load_pressure(&self, s: f64) -> f64 {
        let p_c = self.cavitation_load_pressure();
        if s.abs() <= p_c {
            s
        } else {
            (0.5 * (s.abs() + p_c)).copysign(s)
        }
    }

    /// ds/dt (Pa/s) at column coordinate `s` given the valve's edge flows
    /// and `outflow` (m³/s), the flow that leaves chamber A for chamber B
    /// other than through the valve (the piston's swept flow A dL1/dt,
    /// leakage, relief), with `pressure_per_volume` = 4 βe / Vt. Each
    /// chamber of volume Vt/2 obeys dp/dt = (2 βe / Vt) · net inflow
    /// (eq. 6 per chamber); a cavitated chamber's pressure stays at p_v,
    /// and s moves twice as fast as p_L there.
    pub fn column_rate(
        &self,
        s: f64,
        (into_a, out_of_b): (f64, f64),
        outflow: f64,
        pressure_per_volume: f64,
    ) -> f64 {
        let half = 0.5 * pressure_per_volume;
        let rate_a = half * (into_a - outflow);
        let rate_b = half * (outflow - out_of_b);
        let p_c = self.cavitation_load_pressure();
        if s > p_c {
            // B holds vapour: p_L = p_A − p_v follows A.
            2.0 * rate_a
        } else if s < -p_c {
            -2.0 * rate_b
        } else {
            rate_a - rate_b
        }
    }

    /// The spool (m) that holds `p_l` with the cylinder still: the valve
    /// resupplies the leakage, Q_L(x, p_L) = C_l p_L, i.e.
    /// x = C_l p_L / (Cd w sqrt((p_s − p_r − |p_L|) / ρ)); infinite where
    /// the supply cannot reach p_L.
    pub fn holding_spool(&self, p_l: f64) -> f64 {
        let drop = self.supply_pressure - self.return_pressure - p_l.abs();
        if drop <= 0.0 {
            return f64::INFINITY.copysign(p_l);
        }
        self.leakage_coeff * p_l
            / (self.discharge_coeff * self.area_gradient * (drop / self.density).sqrt())
    }

    /// The spool opening x0 (m) of the operating point at which the
    /// defaults linearise to the paper's Kc: for a critically centred
    /// valve −∂Q_L/∂p_L = Q_L / (2 (p_s − p_r − p_L)) = Kq x / (2 Δp), zero
    /// at null and growing with the opening, so x0 = 2 Kc Δp / Kq
    /// (≈ 0.15 mm, Q_L ≈ 21 L/min).
    pub fn operating_spool(&self) -> f64 {
        let drop = self.supply_pressure - self.return_pressure - OPERATING_LOAD_PRESSURE;
        2.0 * PAPER_FLOW_PRESSURE_COEFF * drop / PAPER_FLOW_GAIN
    }
}
