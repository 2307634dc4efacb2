//! The vehicle's parameters as one serde tree, loadable from TOML or JSON.
//! Every field defaults to the reference vehicle of `vehicle.md`, so a file
//! need only name what it changes.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::ParamError;
use crate::hydraulics::HydraulicParams;
use crate::running_gear::RunningGearParams;
use crate::tensioner::TensionerParams;
use crate::vehicle::params::{
    ContactParams, DriveParams, HullParams, IdlerArmParams, IntegrationParams, SuspensionParams,
    TrackParams,
};

/// Parameters of one vehicle (both sides are built alike).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Wheel layout in the design position.
    pub running_gear: RunningGearParams,
    /// Idler arm and cylinder geometry.
    pub tensioner: TensionerParams,
    /// Idler and torsion-arm masses, stroke stops.
    pub idler_arm: IdlerArmParams,
    /// Servo valve and cylinder.
    pub hydraulics: HydraulicParams,
    /// Hull mass and inertia.
    pub hull: HullParams,
    /// Road arms, torsion bars, dampers and stops.
    pub suspension: SuspensionParams,
    /// Track shoes and bushings.
    pub track: TrackParams,
    /// Penalty contacts.
    pub contact: ContactParams,
    /// Sprocket drive and speed controller.
    pub drive: DriveParams,
    /// Time stepping.
    pub integration: IntegrationParams,
}

/// Why a parameter file was not accepted.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LoadError {
    #[error("cannot parse TOML parameters: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("cannot parse JSON parameters at {path}: {source}")]
    Json {
        /// Dotted path of the field where parsing failed.
        path: String,
        source: serde_json::Error,
    },
    #[error("invalid parameters: {0}")]
    Invalid(#[from] ParamError),
}

impl VehicleParams {
    /// The reference vehicle as model version 2 defaulted it: the notch
    /// teeth, steel running gear, rigid drive line, the paper's hydraulics,
    /// the explicit friction at 1e-4 s, and that model's static tune. On
    /// roads with independent tracks its runs reproduce version 2's bit for
    /// bit (`tests/test_golden_digest.py`), but for the tuned envelope PID,
    /// whose gains version 3 re-tuned.
    pub fn model_version_2() -> Self {
        use crate::vehicle::drive_line::DriveLine;
        use crate::vehicle::params::{FrictionUpdate, ToothProfile};
        use crate::vehicle::rubber::RunningGear;
        let mut p = Self {
            hydraulics: HydraulicParams::paper(),
            ..Self::default()
        };
        p.suspension.torsion_preload = [14240.0, 11196.0, 10586.0, 10029.0, 9649.0, 13351.0];
        p.track.running_offset = 0.003565;
        p.contact.tooth_profile = ToothProfile::Notch;
        p.contact.running_gear = RunningGear::Steel;
        p.drive.line = DriveLine::Rigid;
        p.integration.friction = FrictionUpdate::Explicit;
        p.integration.step = 1e-4;
        p.integration.candidate_refresh = 40;
        p
    }

    /// Checks every section.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.running_gear.validate()?;
        self.tensioner.validate()?;
        self.idler_arm.validate()?;
        self.hydraulics.validate()?;
        self.hull.validate()?;
        self.suspension.validate()?;
        self.track.validate()?;
        self.contact.validate()?;
        if self.contact.tooth_profile == crate::vehicle::params::ToothProfile::Arcs {
            self.contact.tooth_arcs.validate(
                self.running_gear.sprocket_radius,
                self.running_gear.sprocket_teeth,
                self.contact.tooth_height,
            )?;
        }
        self.drive.validate()?;
        self.integration.validate()?;
        self.drive.check_step(self.integration.step)
    }

    /// Parses and validates TOML.
    pub fn from_toml(text: &str) -> Result<Self, LoadError> {
        let params: Self = toml::from_str(text)?;
        params.validate()?;
        Ok(params)
    }

    /// Parses and validates JSON.
    pub fn from_json(text: &str) -> Result<Self, LoadError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let params: Self = serde_path_to_error::deserialize(de).map_err(|e| LoadError::Json {
            path: e.path().to_string(),
            source: e.into_inner(),
        })?;
        params.validate()?;
        Ok(params)
    }
}
