//! The tensioner's hydraulic unit: a servo valve feeding a symmetric cylinder
//! (paper Fig. 2, eqs 5–8), as a small ODE subsystem.
//!
//! State: the load pressure p_L (Pa) and, when a spool lag is configured, the
//! spool displacement v (m). Inputs: the spool command (m) and the cylinder's
//! extension rate dL1/dt (m/s).
//!
//! The paper's assumptions hold: no pipe losses, constant oil properties,
//! constant supply and zero return pressure, a linear valve, no friction. Two
//! limits are added, both documented on their fields: the spool saturates at
//! ±[`HydraulicParams::spool_max`], and a relief valve bleeds flow above
//! [`HydraulicParams::relief_pressure`].

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};

/// Constants of the hydraulic unit. `Default` holds the paper's values
/// (section 2.2, exponents restored) and the spool range and relief pressure
/// of `vehicle.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HydraulicParams {
    /// Kq, valve flow gain (m²/s). Paper: 2.4.
    pub flow_gain: f64,
    /// Kc, valve flow–pressure coefficient (m⁵/(N s)). Paper: 1.67e-11.
    pub flow_pressure_coeff: f64,
    /// A, piston area (m²). Paper: 2.95e-3.
    pub piston_area: f64,
    /// Vt, total compressed oil volume (m³). Paper: 8.85e-4.
    pub oil_volume: f64,
    /// βe, effective bulk modulus of the oil (Pa). Paper: 6.85e8.
    pub bulk_modulus: f64,
    /// Ctc, total leakage coefficient of the piston (m⁵/(N s)). Paper: 4.5e-10.
    pub leakage_coeff: f64,
    /// Spool range: commands are clipped to ±this (m). vehicle.md: 5 mm, which
    /// covers the ≈ 2.5 mm of opening that leakage needs at pretension.
    pub spool_max: f64,
    /// Relief valve cracking pressure, applied to |p_L| (Pa). vehicle.md: 35 MPa.
    pub relief_pressure: f64,
    /// Relief valve flow per pascal above the cracking pressure
    /// (m⁵/(N s)). Chosen here: 2e-9 passes the valve's full flow
    /// Kq·spool_max at about 6 MPa of override, and keeps the relief's
    /// pressure time constant, Vt / (4 βe · this) ≈ 0.16 ms, resolvable at
    /// the default 1e-4 s step.
    pub relief_coeff: f64,
    /// First-order spool lag (s); 0 means the spool follows its command at
    /// once, as in the paper.
    pub spool_time_constant: f64,
}

impl Default for HydraulicParams {
    fn default() -> Self {
        Self {
            flow_gain: 2.4,
            flow_pressure_coeff: 1.67e-11,
            piston_area: 2.95e-3,
            oil_volume: 8.85e-4,
            bulk_modulus: 6.85e8,
            leakage_coeff: 4.5e-10,
            spool_max: 5e-3,
            relief_pressure: 35e6,
            relief_coeff: 2e-9,
            spool_time_constant: 0.0,
        }
    }
}

/// How the valve is operated over a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Valve {
    /// The servo valve follows a spool command (m), clipped to ±`spool_max`.
    Open { spool_command: f64 },
    /// The paper's fixed tensioner: valve closed and no leakage, so the idler
    /// is held by the compressed oil alone. The relief valve still acts.
    Locked,
}

/// The hydraulic unit's state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HydraulicState {
    /// p_L, load pressure across the piston (Pa).
    pub load_pressure: f64,
    /// v, spool displacement (m). Integrated only with a spool lag; otherwise
    /// [`HydraulicParams::spool`] sets it from the command.
    pub spool: f64,
}

/// Time derivatives of [`HydraulicState`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HydraulicRates {
    /// dp_L/dt (Pa/s).
    pub load_pressure: f64,
    /// dv/dt (m/s).
    pub spool: f64,
}

impl HydraulicParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        error::positive("hydraulics.flow_gain", self.flow_gain)?;
        error::non_negative("hydraulics.flow_pressure_coeff", self.flow_pressure_coeff)?;
        error::positive("hydraulics.piston_area", self.piston_area)?;
        error::positive("hydraulics.oil_volume", self.oil_volume)?;
        error::positive("hydraulics.bulk_modulus", self.bulk_modulus)?;
        error::non_negative("hydraulics.leakage_coeff", self.leakage_coeff)?;
        error::positive("hydraulics.spool_max", self.spool_max)?;
        error::positive("hydraulics.relief_pressure", self.relief_pressure)?;
        error::non_negative("hydraulics.relief_coeff", self.relief_coeff)?;
        error::non_negative("hydraulics.spool_time_constant", self.spool_time_constant)?;
        Ok(())
    }

    /// 4 βe / Vt, the oil's pressure stiffness per unit of flow (Pa/m³).
    pub fn pressure_per_volume(&self) -> f64 {
        4.0 * self.bulk_modulus / self.oil_volume
    }

    /// F_p = p_L A, the cylinder force (N), positive pushing the cylinder
    /// longer.
    pub fn cylinder_force(&self, load_pressure: f64) -> f64 {
        // eq. 7
        load_pressure * self.piston_area
    }

    /// The spool command clipped to the valve range (m).
    pub fn saturate(&self, spool_command: f64) -> f64 {
        spool_command.clamp(-self.spool_max, self.spool_max)
    }

    /// The spool displacement that acts now (m): the state's spool with a
    /// lag, else the clipped command.
    pub fn spool(&self, state: &HydraulicState, valve: Valve) -> f64 {
        match valve {
            Valve::Locked => 0.0,
            Valve::Open { spool_command } if self.spool_time_constant == 0.0 => {
                self.saturate(spool_command)
            }
            Valve::Open { .. } => state.spool,
        }
    }

    /// Flow through the relief valve (m³/s), signed like p_L.
    pub fn relief_flow(&self, load_pressure: f64) -> f64 {
        let excess = load_pressure.abs() - self.relief_pressure;
        if excess > 0.0 {
            self.relief_coeff * excess * load_pressure.signum()
        } else {
            0.0
        }
    }

    /// Q_L, the load flow the valve delivers (m³/s).
    pub fn load_flow(&self, state: &HydraulicState, valve: Valve) -> f64 {
        match valve {
            // eq. 5
            Valve::Open { .. } => {
                self.flow_gain * self.spool(state, valve)
                    - self.flow_pressure_coeff * state.load_pressure
            }
            Valve::Locked => 0.0,
        }
    }

    /// The state's time derivative, for a cylinder extending at
    /// `cylinder_velocity` = dL1/dt (m/s).
    pub fn rates(
        &self,
        state: &HydraulicState,
        valve: Valve,
        cylinder_velocity: f64,
    ) -> HydraulicRates {
        let leakage = match valve {
            Valve::Open { .. } => self.leakage_coeff * state.load_pressure,
            Valve::Locked => 0.0,
        };
        // eqs 6 and 8 (as a pressure rate: dF_p/dt = A dp_L/dt), with the
        // relief flow as one more outflow.
        let net_flow = self.load_flow(state, valve)
            - leakage
            - self.relief_flow(state.load_pressure)
            - self.piston_area * cylinder_velocity;
        let spool = match valve {
            Valve::Open { spool_command } if self.spool_time_constant > 0.0 => {
                (self.saturate(spool_command) - state.spool) / self.spool_time_constant
            }
            _ => 0.0,
        };
        HydraulicRates {
            load_pressure: self.pressure_per_volume() * net_flow,
            spool,
        }
    }

    /// The spool opening (m) that holds `load_pressure` steady with the
    /// cylinder still: the valve must resupply (Kc + Ctc) p_L (eqs 5, 6).
    pub fn holding_spool(&self, load_pressure: f64) -> f64 {
        (self.flow_pressure_coeff + self.leakage_coeff) * load_pressure / self.flow_gain
    }

    /// The hydraulic stiffness of the oil column seen at the piston,
    /// 4 βe A² / Vt (N/m), the spring that holds a locked tensioner.
    pub fn oil_stiffness(&self) -> f64 {
        self.pressure_per_volume() * self.piston_area * self.piston_area
    }
}
