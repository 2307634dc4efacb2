//! The tensioner's hydraulic unit: a servo valve feeding a symmetric cylinder
//! (paper Fig. 2, eqs 5–8), as a small ODE subsystem.
//!
//! State: the oil column's coordinate (Pa; p_L itself in the paper's model,
//! see [`HydraulicParams::load_pressure`]) and, when a spool lag is
//! configured, the spool displacement v (m). Inputs: the spool command (m)
//! and the cylinder's extension rate dL1/dt (m/s).
//!
//! Two models, chosen by [`HydraulicParams::model`]:
//! - [`HydraulicModel::Paper`] (the default up to model version 2, now the
//!   `paper` preset that reproduces the paper's figures): its assumptions hold:
//!   no pipe losses, constant oil properties, constant supply and zero
//!   return pressure, a linear valve (eq. 5, whatever the supply pressure),
//!   no friction, and p_L of either sign without bound. Its constants are
//!   the paper's as printed ([`HydraulicParams::paper`]).
//! - [`HydraulicModel::Orifice`] (the default from model version 3): an
//!   orifice-flow valve between supply and return pressure, chamber
//!   pressures bounded below by cavitation, and a leakage of a servo
//!   cylinder's order ([`orifice`]); it linearises to the paper's Kq and Kc
//!   at the pretension.
//!
//! Two limits are added to both, documented on their fields: the spool
//! saturates at ±[`HydraulicParams::spool_max`], and a relief valve bleeds
//! flow above [`HydraulicParams::relief_pressure`].

pub mod orifice;

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};
pub use orifice::OrificeParams;

/// Which valve and cylinder model the unit follows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HydraulicModel {
    /// The paper's linear valve and unbounded p_L (eqs 5–8), with
    /// `flow_gain`, `flow_pressure_coeff` and `leakage_coeff`.
    Paper,
    /// The orifice valve with supply and return pressure, cavitation and
    /// its own leakage; `flow_gain`, `flow_pressure_coeff` and
    /// `leakage_coeff` are then unused. The default from model version 3.
    Orifice(OrificeParams),
}

impl HydraulicModel {
    /// Whether this is the paper's model.
    pub fn is_paper(&self) -> bool {
        matches!(self, Self::Paper)
    }
}

/// Constants of the hydraulic unit. `Default` is the orifice model
/// ([`Self::orifice`]); the other constants are the paper's (section 2.2,
/// exponents restored), with the spool range and relief pressure of
/// `vehicle.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HydraulicParams {
    /// Kq, valve flow gain of the `paper` model (m²/s). Paper: 2.4.
    pub flow_gain: f64,
    /// Kc, valve flow–pressure coefficient of the `paper` model (m⁵/(N s)).
    /// Paper: 1.67e-11.
    pub flow_pressure_coeff: f64,
    /// A, piston area (m²). Paper: 2.95e-3.
    pub piston_area: f64,
    /// Vt, total compressed oil volume (m³). Paper: 8.85e-4.
    pub oil_volume: f64,
    /// βe, effective bulk modulus of the oil (Pa). Paper: 6.85e8.
    pub bulk_modulus: f64,
    /// Ctc, total leakage coefficient of the piston in the `paper` model
    /// (m⁵/(N s)). Paper: 4.5e-10, which leaks 281 L/min (49 kW) at
    /// 10.4 MPa: far more than a servo cylinder (see
    /// [`OrificeParams::leakage_coeff`]).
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
    /// The valve and cylinder model: `{ orifice = { … } }` (the default from
    /// model version 3) or `paper`. Configs without it load as the orifice
    /// model with its defaults. Snapshots carry it (in the episode's
    /// parameters), hence snapshot format version 4.
    pub model: HydraulicModel,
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
            model: HydraulicModel::default(),
        }
    }
}

impl Default for HydraulicModel {
    fn default() -> Self {
        Self::Orifice(OrificeParams::default())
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

/// The hydraulic unit's state, as the forces read it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HydraulicState {
    /// p_L, load pressure across the piston (Pa), converted from the
    /// column's coordinate ([`HydraulicParams::state`]).
    pub load_pressure: f64,
    /// v, spool displacement (m). Integrated only with a spool lag; otherwise
    /// [`HydraulicParams::spool`] sets it from the command.
    pub spool: f64,
}

/// Time derivatives of the unit's integrated state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HydraulicRates {
    /// The column coordinate's rate (Pa/s): dp_L/dt in the paper's model,
    /// ds/dt ([`OrificeParams::column_rate`]) in the orifice model.
    pub column: f64,
    /// dv/dt (m/s).
    pub spool: f64,
}

impl HydraulicParams {
    /// The paper's printed constants with the linear valve, used to
    /// reproduce the paper's figures (the default up to model version 2).
    pub fn paper() -> Self {
        Self {
            model: HydraulicModel::Paper,
            ..Self::default()
        }
    }

    /// The orifice valve with cavitation and its sourced leakage
    /// ([`OrificeParams::default`]); volumes, area, bulk modulus, spool
    /// range and relief as in the paper's preset. The default.
    pub fn orifice() -> Self {
        Self::default()
    }

    /// Multiplies the valve's flow gain by `factor`: Kq in the paper's
    /// model, the area gradient w (to which Kq is proportional at any
    /// operating point) in the orifice model.
    pub fn scale_flow_gain(&mut self, factor: f64) {
        match &mut self.model {
            HydraulicModel::Paper => self.flow_gain *= factor,
            HydraulicModel::Orifice(o) => o.area_gradient *= factor,
        }
    }

    /// Multiplies the active model's leakage coefficient by `factor`.
    pub fn scale_leakage(&mut self, factor: f64) {
        match &mut self.model {
            HydraulicModel::Paper => self.leakage_coeff *= factor,
            HydraulicModel::Orifice(o) => o.leakage_coeff *= factor,
        }
    }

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
        if let HydraulicModel::Orifice(o) = &self.model {
            o.validate()?;
        }
        Ok(())
    }

    /// p_L (Pa) from the oil column's coordinate, the unit's slot in the
    /// state: the same number in the paper's model, whose p_L is its
    /// state; [`OrificeParams::load_pressure`] in the orifice model.
    pub fn load_pressure(&self, column: f64) -> f64 {
        match &self.model {
            HydraulicModel::Paper => column,
            HydraulicModel::Orifice(o) => o.load_pressure(column),
        }
    }

    /// The column coordinate (Pa) of load pressure `p_l`: the inverse of
    /// [`Self::load_pressure`].
    pub fn column(&self, p_l: f64) -> f64 {
        match &self.model {
            HydraulicModel::Paper => p_l,
            HydraulicModel::Orifice(o) => o.column(p_l),
        }
    }

    /// The state the forces read, from the column coordinate and the spool
    /// as integrated.
    pub fn state(&self, column: f64, spool: f64) -> HydraulicState {
        HydraulicState {
            load_pressure: self.load_pressure(column),
            spool,
        }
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
        if let (HydraulicModel::Orifice(o), Valve::Open { .. }) = (&self.model, valve) {
            return o.load_flow(self.spool(state, valve), state.load_pressure);
        }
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
        let spool = match valve {
            Valve::Open { spool_command } if self.spool_time_constant > 0.0 => {
                (self.saturate(spool_command) - state.spool) / self.spool_time_constant
            }
            _ => 0.0,
        };
        let column = match &self.model {
            HydraulicModel::Paper => self.paper_pressure_rate(state, valve, cylinder_velocity),
            HydraulicModel::Orifice(o) => {
                self.orifice_column_rate(o, state, valve, cylinder_velocity)
            }
        };
        HydraulicRates { column, spool }
    }

    /// dp_L/dt of the paper's model (Pa/s).
    fn paper_pressure_rate(
        &self,
        state: &HydraulicState,
        valve: Valve,
        cylinder_velocity: f64,
    ) -> f64 {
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
        self.pressure_per_volume() * net_flow
    }

    /// ds/dt of the orifice model (Pa/s): eq. 6 per chamber, the valve's
    /// edge flows in, the swept flow, leakage and relief from A to B. A
    /// locked valve passes nothing and, as in the paper's fixed tensioner,
    /// leaks nothing.
    fn orifice_column_rate(
        &self,
        o: &OrificeParams,
        state: &HydraulicState,
        valve: Valve,
        cylinder_velocity: f64,
    ) -> f64 {
        let p_l = state.load_pressure;
        let (edges, leakage) = match valve {
            Valve::Open { .. } => (
                o.edge_flows(self.spool(state, valve), p_l),
                o.leakage_coeff * p_l,
            ),
            Valve::Locked => ((0.0, 0.0), 0.0),
        };
        let outflow = self.piston_area * cylinder_velocity + leakage + self.relief_flow(p_l);
        o.column_rate(o.column(p_l), edges, outflow, self.pressure_per_volume())
    }

    /// The spool opening (m) that holds `load_pressure` steady with the
    /// cylinder still: in the paper's model the valve must resupply
    /// (Kc + Ctc) p_L (eqs 5, 6).
    /// With the orifice model, [`OrificeParams::holding_spool`]; a
    /// pressure the supply cannot hold gets the full spool.
    pub fn holding_spool(&self, load_pressure: f64) -> f64 {
        if let HydraulicModel::Orifice(o) = &self.model {
            return self.saturate(o.holding_spool(load_pressure));
        }
        (self.flow_pressure_coeff + self.leakage_coeff) * load_pressure / self.flow_gain
    }

    /// The elastic energy of the oil column at load pressure `p_l` (J),
    /// relative to p_L = 0: Vt p_L² / (8 βe) while both chambers hold
    /// liquid (∫ F dδ with dp_L/dδ = 4 βe A / Vt). Past the orifice model's
    /// cavitation bound p_c only one chamber (Vt/2) is compressed, so the
    /// energy grows as Vt (p_L² − p_c²) / (4 βe) beyond Vt p_c² / (8 βe).
    pub fn oil_energy(&self, p_l: f64) -> f64 {
        let liquid = |p: f64| self.oil_volume / (8.0 * self.bulk_modulus) * p * p;
        match &self.model {
            HydraulicModel::Orifice(o) if p_l.abs() > o.cavitation_load_pressure() => {
                let p_c = o.cavitation_load_pressure();
                liquid(p_c) + 2.0 * (liquid(p_l) - liquid(p_c))
            }
            _ => liquid(p_l),
        }
    }

    /// The hydraulic stiffness of the oil column seen at the piston,
    /// 4 βe A² / Vt (N/m), the spring that holds a locked tensioner.
    pub fn oil_stiffness(&self) -> f64 {
        self.pressure_per_volume() * self.piston_area * self.piston_area
    }
}
