//! The cascade driven by a pilot or an attitude setpoint instead of a position: throttle as a
//! normalized motor command, and Altitude mode (the z loop holds or climbs, the sticks set the
//! tilt and the yaw rate, nothing holds the horizontal position).

use super::super::pid::Block;
use super::super::Estimate;
use super::{AttitudeSetpoint, Cascade, Reference};
use crate::math::{wrap_pi, Euler, Vec3};
use crate::physics::MAX_ROTORS;

/// What Altitude mode (PX4's ALTCTL) asks of the cascade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltitudeSetpoint {
    /// Climb rate, m/s (positive up); 0 holds the altitude where the climb stopped.
    pub climb_mps: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rate_radps: f64,
}

impl Cascade {
    /// Collective thrust, N, when every rotor turns at `throttle`·ω_max (an ESC commands speed, so
    /// thrust grows with its square).
    pub fn thrust_of_throttle(&self, throttle: f64) -> f64 {
        self.max_thrust_n * throttle.clamp(0.0, 1.0).powi(2)
    }

    /// The throttle (0..1) that gives `thrust_n` in total.
    pub fn throttle_of_thrust(&self, thrust_n: f64) -> f64 {
        (thrust_n / self.max_thrust_n).clamp(0.0, 1.0).sqrt()
    }

    /// The throttle that holds the vehicle's weight.
    pub fn hover_throttle(&self) -> f64 {
        self.throttle_of_thrust(self.mass_kg * self.gravity_mps2)
    }

    /// The lowest throttle the position loops command in flight (the thrust limit's floor).
    pub fn min_throttle(&self) -> f64 {
        self.config.limits.min_thrust_fraction.clamp(0.0, 1.0).sqrt()
    }

    /// The throttle of the last update's collective thrust (0 before the first).
    pub fn throttle(&self) -> f64 {
        self.diagnostics.map_or(0.0, |d| self.throttle_of_thrust(d.attitude.thrust_n))
    }

    /// Altitude mode: the z loop follows the climb rate (or holds), roll, pitch and yaw rate come
    /// from the setpoint, thrust is tilt-compensated so the vertical force is what the z loop
    /// asked.
    pub fn update_altitude(&mut self, sp: &AltitudeSetpoint, est: &Estimate, dt_s: f64) -> [f64; MAX_ROTORS] {
        if !(dt_s.is_finite() && dt_s > 0.0 && est.is_finite()) {
            return self.last_command;
        }
        let l = self.config.limits;
        let euler = Euler::of(&est.q_nb);
        let yaw_now = euler.rpy.z;
        let r = self.reference.get_or_insert(Reference {
            p_n_m: est.p_n_m,
            v_n_mps: est.v_n_mps,
            a_n_mps2: Vec3::zeros(),
            yaw_rad: yaw_now,
            yaw_rate_radps: 0.0,
        });
        // No horizontal control: the reference rides with the vehicle.
        r.p_n_m.x = est.p_n_m.x;
        r.p_n_m.y = est.p_n_m.y;
        r.v_n_mps.x = est.v_n_mps.x;
        r.v_n_mps.y = est.v_n_mps.y;
        let vz_wanted = (-sp.climb_mps).clamp(-l.max_climb_mps, l.max_descent_mps);
        let dvz = (vz_wanted - r.v_n_mps.z).clamp(-l.max_accel_up_mps2 * dt_s, l.max_accel_down_mps2 * dt_s);
        r.a_n_mps2 = Vec3::new(0.0, 0.0, dvz / dt_s);
        r.v_n_mps.z += dvz;
        r.p_n_m.z += r.v_n_mps.z * dt_s;
        r.p_n_m.z = est.p_n_m.z + (r.p_n_m.z - est.p_n_m.z).clamp(-l.max_position_error_m, l.max_position_error_m);
        let yaw_rate_max = l.max_yaw_rate_degps.to_radians();
        r.yaw_rate_radps = sp.yaw_rate_radps.clamp(-yaw_rate_max, yaw_rate_max);
        r.yaw_rad = wrap_pi(r.yaw_rad + r.yaw_rate_radps * dt_s);
        let yaw_leash = l.max_yaw_error_deg.to_radians();
        let yaw_ahead = wrap_pi(r.yaw_rad - yaw_now);
        if yaw_ahead.abs() > yaw_leash {
            r.yaw_rad = wrap_pi(yaw_now + yaw_ahead.signum() * yaw_leash);
        }
        let reference = *r;

        for pid in &mut self.position[..2] {
            pid.reset();
        }
        let a_z = reference.a_n_mps2.z
            + self.position[2].update(
                reference.p_n_m.z - est.p_n_m.z,
                reference.v_n_mps.z - est.v_n_mps.z,
                dt_s,
                self.blocks.position[2],
            );
        let s_max = self.max_thrust_n / self.mass_kg;
        let s_min = l.min_thrust_fraction * s_max;
        let up_wanted = self.gravity_mps2 - a_z;
        let up = up_wanted.clamp(s_min, s_max);
        self.blocks.position = [
            Block::None,
            Block::None,
            if up_wanted > s_max {
                Block::Decrease
            } else if up_wanted < s_min {
                Block::Increase
            } else {
                Block::None
            },
        ];
        let max_tilt = l.max_tilt_deg.to_radians();
        let (roll_rad, pitch_rad) = (sp.roll_rad.clamp(-max_tilt, max_tilt), sp.pitch_rad.clamp(-max_tilt, max_tilt));
        let vertical = (euler.cos.x * euler.cos.y).max(0.5);
        let thrust_n = (self.mass_kg * up / vertical).clamp(self.mass_kg * s_min, self.max_thrust_n);
        let attitude = AttitudeSetpoint {
            roll_rad,
            pitch_rad,
            yaw_rad: reference.yaw_rad,
            yaw_rate_radps: reference.yaw_rate_radps,
            thrust_n,
        };
        self.attitude_control(&attitude, est, &euler, dt_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::Airframe;
    use crate::autopilot::AutopilotConfig;
    use crate::physics::{step, Inputs, Model, State, DT_S};

    fn falcon() -> (Model, Cascade) {
        let model = Model::try_from(&Airframe::falcon_v5()).unwrap();
        let cascade = Cascade::new(&model, &AutopilotConfig::default());
        (model, cascade)
    }

    /// Flies `sp` for `seconds` from a hover at 10 m; returns the final state.
    fn fly(model: &Model, cascade: &mut Cascade, sp: &AltitudeSetpoint, seconds: f64, mut s: State) -> State {
        for _ in 0..(seconds / DT_S).round() as usize {
            let command = cascade.update_altitude(sp, &Estimate::from_state(&s), DT_S);
            s = step(model, &s, &Inputs { rotor_cmd_radps: command, ..Inputs::default() }, DT_S).unwrap();
        }
        s
    }

    fn hovering_at_10m(model: &Model) -> State {
        let mut s = State::at_rest(Vec3::new(0.0, 0.0, -10.0), 0.0, model.gear_height_m);
        s.rotor_speed_radps[..model.rotor_count].fill(model.hover_speed_radps());
        s
    }

    #[test]
    fn throttle_and_thrust_are_each_others_inverse_and_hover_is_in_between() {
        let (_, c) = falcon();
        for u in [0.0, 0.2, 0.5, 0.9, 1.0] {
            assert!((c.throttle_of_thrust(c.thrust_of_throttle(u)) - u).abs() < 1e-12);
        }
        let hover = c.hover_throttle();
        assert!(hover > 0.3 && hover < 0.7, "the Falcon V5 hovers at {hover:.3} throttle");
        assert!((c.thrust_of_throttle(hover) - c.mass_kg * c.gravity_mps2).abs() < 1e-9);
    }

    #[test]
    fn centred_sticks_hold_the_altitude_and_the_throttle_stick_climbs() {
        let (model, mut c) = falcon();
        let hold = AltitudeSetpoint { climb_mps: 0.0, roll_rad: 0.0, pitch_rad: 0.0, yaw_rate_radps: 0.0 };
        let s = fly(&model, &mut c, &hold, 5.0, hovering_at_10m(&model));
        assert!((s.p_n_m.z + 10.0).abs() < 0.1, "held at {:.3}", -s.p_n_m.z);
        let climb = AltitudeSetpoint { climb_mps: 2.0, ..hold };
        let s = fly(&model, &mut c, &climb, 5.0, s);
        assert!((-s.p_n_m.z - 19.5).abs() < 1.0, "climbed at ~2 m/s to {:.2}", -s.p_n_m.z);
        assert!((s.v_n_mps().z + 2.0).abs() < 0.1);
    }

    #[test]
    fn a_pitch_stick_tilts_and_accelerates_forward_at_constant_altitude() {
        let (model, mut c) = falcon();
        let s = hovering_at_10m(&model);
        let forward =
            AltitudeSetpoint { climb_mps: 0.0, roll_rad: 0.0, pitch_rad: -10f64.to_radians(), yaw_rate_radps: 0.0 };
        let s = fly(&model, &mut c, &forward, 4.0, s);
        let rpy = crate::math::euler_rpy(&s.q_nb);
        assert!((rpy.y.to_degrees() + 10.0).abs() < 1.0, "pitch {:.2}°", rpy.y.to_degrees());
        assert!(s.v_n_mps().x > 3.0, "flies north at {:.2} m/s", s.v_n_mps().x);
        assert!((s.p_n_m.z + 10.0).abs() < 0.5, "altitude kept: {:.2}", -s.p_n_m.z);
    }
}
