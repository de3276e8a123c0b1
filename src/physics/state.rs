//! The vehicle's state and the inputs that drive it.

use super::faults::RotorFaults;
use super::model::MAX_ROTORS;
use crate::math::{Quat, Vec3};

/// The full physical state. Position and attitude in the earth frame (NED), velocities in the body
/// frame (FRD), as the paper's equations are written.
///
/// The field order is for the integrator: with the scalars between the vectors, every vector
/// starts on a 16-byte boundary, so the two-lane writes of an RK4 stage's state are the same
/// pairs its reads take (`[ω_0, ω_1]`, `[v_x, v_y]`, ...). A read that straddles two writes
/// cannot take its value from them while they are in flight, and waits for them.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct State {
    /// Attitude: rotates body vectors into NED.
    pub q_nb: Quat,
    /// Actual (lagged) rotor speeds, rad/s; entries past the rotor count are zero.
    pub rotor_speed_radps: [f64; MAX_ROTORS],
    /// CG velocity in the body frame, m/s.
    pub v_b_mps: Vec3,
    /// Simulated time, s.
    pub t_s: f64,
    /// Body angular rate (p, q, r), rad/s.
    pub w_b_radps: Vec3,
    /// Resting on the landing gear (the contact constraint holds the body).
    pub on_ground: bool,
    /// CG position, NED, m (above ground: z < 0).
    pub p_n_m: Vec3,
}

impl State {
    /// At rest and level at `p_n_m`, yaw `yaw_rad`, rotors stopped; on the ground when `p_n_m.z`
    /// is at the gear height (`z = −h_gear`) or below.
    pub fn at_rest(p_n_m: Vec3, yaw_rad: f64, gear_height_m: f64) -> Self {
        let on_ground = p_n_m.z >= -gear_height_m;
        let p_n_m = if on_ground { Vec3::new(p_n_m.x, p_n_m.y, -gear_height_m) } else { p_n_m };
        State {
            t_s: 0.0,
            p_n_m,
            v_b_mps: Vec3::zeros(),
            q_nb: Quat::from_euler_angles(0.0, 0.0, yaw_rad),
            w_b_radps: Vec3::zeros(),
            rotor_speed_radps: [0.0; MAX_ROTORS],
            on_ground,
        }
    }

    /// Velocity in the earth frame (NED), m/s.
    pub fn v_n_mps(&self) -> Vec3 {
        self.q_nb.transform_vector(&self.v_b_mps)
    }

    /// True when every number in the state is finite.
    pub fn is_finite(&self) -> bool {
        self.t_s.is_finite() && self.first_non_finite().is_none()
    }

    /// The first physical quantity (time aside) with a non-finite component, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        use crate::math::all_finite;
        if !all_finite(&self.p_n_m) {
            Some("position")
        } else if !all_finite(&self.v_b_mps) {
            Some("velocity")
        } else if !self.q_nb.coords.iter().all(|c| c.is_finite()) {
            Some("attitude")
        } else if !all_finite(&self.w_b_radps) {
            Some("angular rate")
        } else if !self.rotor_speed_radps.iter().all(|w| w.is_finite()) {
            Some("rotor speed")
        } else {
            None
        }
    }
}

/// What drives the vehicle for one step; held constant over the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Rotor speed commands, rad/s (clamped to `[ω_min, ω_max]` by the motor model).
    pub rotor_cmd_radps: [f64; MAX_ROTORS],
    /// Battery voltage, V (used by `battery_sag`).
    pub vbat_v: f64,
    /// Which rotors have failed and how (between the command and the motor).
    pub rotor_faults: RotorFaults,
    /// Turbulence on top of the model's mean wind, NED, m/s (used by `wind`; see `physics::wind`).
    pub gust_n_mps: Vec3,
}

impl Default for Inputs {
    /// Rotors stopped, healthy, battery at 16 V, no gust.
    fn default() -> Self {
        Inputs {
            rotor_cmd_radps: [0.0; MAX_ROTORS],
            vbat_v: 16.0,
            rotor_faults: RotorFaults::default(),
            gust_n_mps: Vec3::zeros(),
        }
    }
}

impl Inputs {
    /// Commands for the first `speeds.len()` rotors, battery at `vbat_v`.
    pub fn from_speeds(speeds_radps: &[f64], vbat_v: f64) -> Self {
        let mut rotor_cmd_radps = [0.0; MAX_ROTORS];
        rotor_cmd_radps[..speeds_radps.len()].copy_from_slice(speeds_radps);
        Inputs { rotor_cmd_radps, vbat_v, ..Inputs::default() }
    }

    /// Every rotor of `count` at `speed_radps`.
    pub fn uniform(count: usize, speed_radps: f64, vbat_v: f64) -> Self {
        Self::from_speeds(&vec![speed_radps; count], vbat_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_quantity_is_named() {
        let finite = State::at_rest(Vec3::new(1.0, -2.0, -30.0), 0.4, 0.1);
        assert_eq!(finite.first_non_finite(), None);
        let mut huge = finite;
        huge.p_n_m = Vec3::new(f64::MAX, f64::MAX, -f64::MAX);
        assert_eq!(huge.first_non_finite(), None, "large but finite");
        for (bad, quantity) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY].into_iter().flat_map(|bad| {
            [(bad, "position"), (bad, "velocity"), (bad, "attitude"), (bad, "angular rate"), (bad, "rotor speed")]
        }) {
            let mut s = finite;
            match quantity {
                "position" => s.p_n_m.y = bad,
                "velocity" => s.v_b_mps.z = bad,
                "attitude" => s.q_nb = Quat::new_unchecked(nalgebra::Quaternion::new(bad, 0.0, 0.0, 0.0)),
                "angular rate" => s.w_b_radps.x = bad,
                _ => s.rotor_speed_radps[MAX_ROTORS - 1] = bad,
            }
            assert_eq!(s.first_non_finite(), Some(quantity), "{bad} in the {quantity}");
        }
    }
}
