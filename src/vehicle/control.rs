//! The seam between the commander's [`Target`] and the autopilot: the [`Controller`] trait and its
//! implementation by the cascade of `crate::autopilot`, whose gains and limits become parameters.

use super::commander::Target;
use super::params::{Param, Params};
use crate::physics::{State, MAX_ROTORS};

/// What the runner needs from an autopilot.
pub trait Controller {
    /// The controller's tunables as parameters (names ≤ 16 chars, stable order).
    fn params(&self) -> Vec<Param>;
    /// Takes the controller's values from the table; Err (and no change) when they are invalid.
    fn apply(&mut self, params: &Params) -> Result<(), String>;
    /// Integrators to zero (on arming).
    fn reset(&mut self);
    /// Rotor commands, rad/s, for a flying target.
    fn update(&mut self, target: &Target, state: &State, dt_s: f64) -> [f64; MAX_ROTORS];
}

/// TEMPORARY until the autopilot lands on main: rotors stopped.
struct NoAutopilot;

impl Controller for NoAutopilot {
    fn params(&self) -> Vec<Param> {
        Vec::new()
    }
    fn apply(&mut self, _params: &Params) -> Result<(), String> {
        Ok(())
    }
    fn reset(&mut self) {}
    fn update(&mut self, _target: &Target, _state: &State, _dt_s: f64) -> [f64; MAX_ROTORS] {
        [0.0; MAX_ROTORS]
    }
}

/// The controller for an airframe.
pub fn for_airframe(_airframe: &crate::airframe::Airframe) -> anyhow::Result<Box<dyn Controller>> {
    Ok(Box::new(NoAutopilot))
}
