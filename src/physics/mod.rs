//! PURE vehicle physics: the model of the paper (docs/model.md) with every effect switchable, fixed-step
//! RK4, ground contact and sensors. No clocks, sockets, files or global RNG here.
//!
//! - `actuator`: the pure delay between a rotor command and the motor's response.
//! - `effects`: the named switches (docs/model.md#effects).
//! - `faults`: failed rotors (off, stuck, slow) between the command and the motor.
//! - `model`: parameters and every force and torque term, with the paper's equation numbers.
//! - `state`: the state vector and the inputs.
//! - `integrator`: `step(model, state, inputs, dt)`: RK4, motor lag, ground contact, divergence.
//! - `sensors`: IMU, baro, GPS, heading; ideal or with seeded noise (the readings that the
//!   discrepancy workflow's flights log).
//! - `sensor_suite`: a PX4-class sensor set, each sensor at its rate, with noise, turn-on bias and
//!   injected failures (what the onboard estimator fuses).
//! - `wind`: mean wind as speed and direction, Dryden turbulence (seeded).
//! - `battery`: the cell model (open-circuit voltage, internal resistance, charge drawn).

pub mod actuator;
pub mod battery;
pub mod effects;
pub mod faults;
pub mod integrator;
pub mod model;
pub mod sensor_suite;
pub mod sensors;
pub mod state;
pub mod wind;

pub use actuator::CommandDelay;
pub use effects::{Effects, UnknownEffect, EFFECT_NAMES, VALUE_EFFECT_NAMES};
pub use faults::{RotorFault, RotorFaults};
pub use integrator::{step, StepError};
pub use model::{BodyInertia, Model, ModelError, Rotor, Terms, MAX_ROTORS};
pub use state::{Inputs, State};

/// The physics (and control) step of every run, s: 1 kHz, the paper's rate. The vehicle, the
/// scenarios, the tuning, the replay, the discrepancy workflow and the bench all step at it.
pub const DT_S: f64 = 1e-3;

#[cfg(test)]
mod tests;
