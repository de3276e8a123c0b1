//! The cascade of the paper's Figure 4: position PIDs → desired acceleration → roll/pitch at the
//! current yaw and collective thrust → attitude PIDs → torques → allocation → rotor speeds.
//!
//! Around the loops: a reference generator that turns position/velocity/yaw setpoints into a
//! smooth reference within the speed, acceleration and yaw-rate limits; the tilt and thrust limits
//! on the thrust vector (vertical first); conditional-integration anti-windup fed by what the
//! limits and the allocation could not deliver.

use super::allocation::{Airmode, Allocation, Allocator, Demand};
use super::config::AutopilotConfig;
use super::pid::{Block, Pid};
use super::rotor_monitor::{FailureDetection, RotorMonitor};
use super::{Estimate, Setpoint, YawSetpoint};
use crate::math::{wrap_pi, Euler, Mat3, Vec3};
use crate::physics::{Model, MAX_ROTORS};

/// Pilot and attitude-setpoint driving of the cascade.
pub mod manual;

/// The inner loop's input: attitude (3-2-1 Euler angles), a yaw-rate feed-forward and the
/// collective thrust.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeSetpoint {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Feed-forward yaw rate (d yaw/dt), rad/s.
    pub yaw_rate_radps: f64,
    /// Collective thrust upward along −z_b, N.
    pub thrust_n: f64,
}

/// The smooth reference the position and yaw loops track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub p_n_m: Vec3,
    pub v_n_mps: Vec3,
    /// The reference's acceleration (the acceleration feed-forward), m/s².
    pub a_n_mps2: Vec3,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

/// What the last update decided, for logs, plots and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    pub reference: Reference,
    pub attitude: AttitudeSetpoint,
    /// Thrust and torque asked of the allocation.
    pub demand: Demand,
    pub allocation: Allocation,
    /// True when the tilt or total-thrust limit cut the horizontal acceleration.
    pub tilt_limited: bool,
}

/// What the allocation does with the rotors the detector found failed (PX4's CA_FAILURE_MODE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FailureMode {
    /// CA_FAILURE_MODE 0: the allocation keeps every rotor; the loops fight the failure as a
    /// disturbance.
    Ignore,
    /// CA_FAILURE_MODE 1: the first rotor found failed (alone) leaves the allocation; a second
    /// one does not, and the first comes back only when no rotor is failed any more.
    RemoveFirst,
    /// Every rotor found failed leaves the allocation and comes back when found healthy (the
    /// headless flights' default: an X8 flies on with any one rotor out of each pair).
    #[default]
    RemoveEvery,
}

impl FailureMode {
    /// CA_FAILURE_MODE's value (0 ignore, anything else remove the first).
    pub fn from_px4(value: i32) -> Self {
        if value <= 0 {
            FailureMode::Ignore
        } else {
            FailureMode::RemoveFirst
        }
    }
}

/// How the cascade finds and handles failed rotors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorFailureHandling {
    pub detection: FailureDetection,
    pub mode: FailureMode,
}

/// Which direction each integrator must not move (set from the previous update's saturation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Blocks {
    position: [Block; 3],
    attitude: [Block; 3],
}

/// The cascade autopilot. Pure: time comes in as `dt_s`, state goes out as rotor commands.
#[derive(Debug, Clone)]
pub struct Cascade {
    config: AutopilotConfig,
    /// The allocation with every rotor, and the one in use (without the rotors found failed).
    full_allocator: Allocator,
    allocator: Allocator,
    monitor: RotorMonitor,
    failure_mode: FailureMode,
    mass_kg: f64,
    inertia_kgm2: Mat3,
    gravity_mps2: f64,
    /// Σ b_i ω_max², N.
    max_thrust_n: f64,
    /// tan of the tilt limit (`limits.max_tilt_deg`), kept in step by `set_config`.
    tan_max_tilt: f64,
    position: [Pid; 3],
    attitude: [Pid; 3],
    reference: Option<Reference>,
    /// The previous heading setpoint (its change per update is the yaw-rate feed-forward).
    last_yaw_setpoint_rad: Option<f64>,
    blocks: Blocks,
    last_command: [f64; MAX_ROTORS],
    diagnostics: Option<Diagnostics>,
}

impl Cascade {
    pub fn new(model: &Model, config: &AutopilotConfig) -> Self {
        let pid = |g| Pid::new(g, 0.0);
        let gains = config.gains;
        let mut cascade = Cascade {
            config: *config,
            full_allocator: Allocator::new(model),
            allocator: Allocator::new(model),
            monitor: RotorMonitor::new(model),
            failure_mode: FailureMode::default(),
            mass_kg: model.mass_kg,
            inertia_kgm2: *model.inertia.kgm2(),
            gravity_mps2: model.gravity_mps2,
            max_thrust_n: model.total_thrust_coefficient() * model.rotor_max_radps.powi(2),
            tan_max_tilt: 0.0, // set by set_config below
            position: [pid(gains.x), pid(gains.y), pid(gains.z)],
            attitude: [pid(gains.roll), pid(gains.pitch), pid(gains.yaw)],
            reference: None,
            last_yaw_setpoint_rad: None,
            blocks: Blocks::default(),
            last_command: [0.0; MAX_ROTORS],
            diagnostics: None,
        };
        cascade.set_config(config);
        cascade
    }

    /// Changes gains and limits live; the integrators keep their contribution (clamped to the new
    /// limits), so the output does not jump.
    pub fn set_config(&mut self, config: &AutopilotConfig) {
        self.config = *config;
        let g = config.gains;
        let l = config.limits;
        self.tan_max_tilt = l.max_tilt_deg.to_radians().tan();
        for (pid, gains) in self.position.iter_mut().zip([g.x, g.y, g.z]) {
            pid.gains = gains;
            pid.integral_limit = l.position_integral_limit_mps2;
        }
        for (pid, gains) in self.attitude.iter_mut().zip([g.roll, g.pitch, g.yaw]) {
            pid.gains = gains;
            pid.integral_limit = l.attitude_integral_limit_radps2;
        }
    }

    pub fn config(&self) -> &AutopilotConfig {
        &self.config
    }

    /// Integrators to zero and the reference re-started from the vehicle at the next update (on
    /// arming, or when a mode takes over). Rotors found failed stay failed.
    pub fn reset(&mut self) {
        for pid in self.position.iter_mut().chain(self.attitude.iter_mut()) {
            pid.reset();
        }
        let measured = self.monitor.measured_all();
        self.monitor.resync(&measured);
        self.reference = None;
        self.last_yaw_setpoint_rad = None;
        self.blocks = Blocks::default();
    }

    /// The reference starts again from the vehicle at the next update; the integrators keep what
    /// they hold (a change of what drives the cascade: a mode, or attitude setpoints).
    pub fn restart_reference(&mut self) {
        self.reference = None;
        self.last_yaw_setpoint_rad = None;
    }

    /// The last update's decisions (`None` before the first).
    pub fn diagnostics(&self) -> Option<&Diagnostics> {
        self.diagnostics.as_ref()
    }

    /// The integral terms of the x, y, z, roll, pitch, yaw loops (m/s² and rad/s²).
    pub fn integral_terms(&self) -> [f64; 6] {
        let mut out = [0.0; 6];
        for (o, pid) in out.iter_mut().zip(self.position.iter().chain(self.attitude.iter())) {
            *o = pid.integral_term();
        }
        out
    }

    /// The allocation in use (without the rotors found failed).
    pub fn allocator(&self) -> &Allocator {
        &self.allocator
    }

    /// One ESC telemetry sample (rotor speeds, rad/s): the rotor monitor compares it with the
    /// commands; what it finds leaves or rejoins the allocation as the [`FailureMode`] says.
    /// Without telemetry (never called) every rotor counts as healthy.
    pub fn sense_rotors(&mut self, measured_radps: &[f64; MAX_ROTORS]) {
        if self.monitor.measured(measured_radps, &self.last_command) {
            self.update_removed();
        }
    }

    /// The rotors out of the allocation for what the detector says now.
    fn update_removed(&mut self) {
        let found = self.monitor.failed_mask();
        let removed = self.allocator.failed_mask();
        let next = match self.failure_mode {
            FailureMode::Ignore => 0,
            FailureMode::RemoveEvery => found,
            // PX4's control allocator: only a first, single failure is handled; the handled one
            // stays out until no failure is reported.
            FailureMode::RemoveFirst if found == 0 => 0,
            FailureMode::RemoveFirst if removed == 0 && found.count_ones() == 1 => found,
            FailureMode::RemoveFirst => removed,
        };
        if next != removed {
            let airmode = self.allocator.airmode();
            self.allocator = self.full_allocator.without(next);
            self.allocator.set_airmode(airmode);
            self.max_thrust_n = self.allocator.max_thrust_n();
        }
    }

    /// New failure detection and handling (FD_ACT_*, CA_FAILURE_MODE), from the next sample on.
    pub fn set_failure_handling(&mut self, handling: RotorFailureHandling) {
        if handling.detection != self.monitor.detection() {
            self.monitor.set_detection(handling.detection);
        }
        if handling.mode != self.failure_mode {
            self.failure_mode = handling.mode;
        }
        self.update_removed();
    }

    pub fn failure_handling(&self) -> RotorFailureHandling {
        RotorFailureHandling { detection: self.monitor.detection(), mode: self.failure_mode }
    }

    /// What the thrust may do to keep the torques (MC_AIRMODE).
    pub fn set_airmode(&mut self, airmode: Airmode) {
        self.full_allocator.set_airmode(airmode);
        self.allocator.set_airmode(airmode);
    }

    /// Bit i set: rotor i + 1 is left out of the allocation.
    pub fn failed_rotors(&self) -> u16 {
        self.allocator.failed_mask()
    }

    /// Bit i set: the detector found rotor i + 1 failed (whether or not the allocation left it
    /// out).
    pub fn detected_rotors(&self) -> u16 {
        self.monitor.failed_mask()
    }

    /// Rotor speed commands (rad/s, within [ω_min, ω_max]) for setpoint `sp`, estimate `est`,
    /// `dt_s` after the previous update. A non-finite estimate or a bad `dt_s` repeats the last
    /// command.
    pub fn update(&mut self, sp: &Setpoint, est: &Estimate, dt_s: f64) -> [f64; MAX_ROTORS] {
        if !(dt_s.is_finite() && dt_s > 0.0 && est.is_finite()) {
            return self.last_command;
        }
        // The Euler angles of the estimate and their sines and cosines, once per update.
        let euler = Euler::of(&est.q_nb);
        let reference = self.advance_reference(sp, est, euler.rpy.z, dt_s);
        let (attitude, tilt_limited) = self.position_control(&reference, est, &euler, dt_s);
        // `attitude_control` records the (just advanced) reference in the diagnostics.
        let command = self.attitude_control(&attitude, est, &euler, dt_s);
        if let Some(d) = self.diagnostics.as_mut() {
            d.tilt_limited = tilt_limited;
        }
        command
    }

    /// The inner loop alone: rotor commands that hold `attitude` with its collective thrust.
    pub fn update_attitude(&mut self, attitude: &AttitudeSetpoint, est: &Estimate, dt_s: f64) -> [f64; MAX_ROTORS] {
        if !(dt_s.is_finite() && dt_s > 0.0 && est.is_finite()) {
            return self.last_command;
        }
        self.attitude_control(attitude, est, &Euler::of(&est.q_nb), dt_s)
    }

    /// Moves the reference toward the setpoint within the limits (and within a leash of the
    /// vehicle at heading `yaw_now`).
    fn advance_reference(&mut self, sp: &Setpoint, est: &Estimate, yaw_now: f64, dt_s: f64) -> Reference {
        let l = self.config.limits;
        let r = self.reference.get_or_insert(Reference {
            p_n_m: est.p_n_m,
            v_n_mps: est.v_n_mps,
            a_n_mps2: Vec3::zeros(),
            yaw_rad: yaw_now,
            yaw_rate_radps: 0.0,
        });
        let finite = |v: &Option<Vec3>| v.filter(crate::math::all_finite);
        let v_ff = finite(&sp.velocity_n_mps).unwrap_or_else(Vec3::zeros);
        let to_target = finite(&sp.position_n_m).map_or_else(Vec3::zeros, |p| p - r.p_n_m);

        // Closing speed: proportional near the target, limited by braking at the acceleration
        // limit further out, then by the speed limits.
        let closing =
            |distance: f64, accel: f64| (l.approach_gain_per_s * distance).min((2.0 * accel * distance).sqrt());
        let e_xy = Vec3::new(to_target.x, to_target.y, 0.0);
        let d_xy = e_xy.norm();
        let mut v_des = v_ff;
        if d_xy > 0.0 {
            v_des += e_xy * (closing(d_xy, l.max_accel_xy_mps2) / d_xy);
        }
        let d_z = to_target.z.abs();
        v_des.z += to_target.z.signum() * closing(d_z, l.max_accel_up_mps2.min(l.max_accel_down_mps2));
        let v_xy = Vec3::new(v_des.x, v_des.y, 0.0);
        if v_xy.norm() > l.max_speed_xy_mps {
            let s = l.max_speed_xy_mps / v_xy.norm();
            v_des.x *= s;
            v_des.y *= s;
        }
        v_des.z = v_des.z.clamp(-l.max_climb_mps, l.max_descent_mps);

        // Acceleration limits on the reference.
        let mut dv = v_des - r.v_n_mps;
        let dv_xy = Vec3::new(dv.x, dv.y, 0.0);
        let dv_xy_max = l.max_accel_xy_mps2 * dt_s;
        if dv_xy.norm() > dv_xy_max {
            let s = dv_xy_max / dv_xy.norm();
            dv.x *= s;
            dv.y *= s;
        }
        dv.z = dv.z.clamp(-l.max_accel_up_mps2 * dt_s, l.max_accel_down_mps2 * dt_s);
        r.a_n_mps2 = dv / dt_s;
        r.v_n_mps += dv;
        r.p_n_m += r.v_n_mps * dt_s;

        // Leash.
        let ahead = r.p_n_m - est.p_n_m;
        let ahead_xy = Vec3::new(ahead.x, ahead.y, 0.0);
        if ahead_xy.norm() > l.max_position_error_m {
            let s = l.max_position_error_m / ahead_xy.norm();
            r.p_n_m.x = est.p_n_m.x + ahead.x * s;
            r.p_n_m.y = est.p_n_m.y + ahead.y * s;
        }
        r.p_n_m.z = est.p_n_m.z + ahead.z.clamp(-l.max_position_error_m, l.max_position_error_m);

        // Yaw.
        let yaw_rate_max = l.max_yaw_rate_degps.to_radians();
        let rate = match sp.yaw {
            YawSetpoint::Angle(yaw) if yaw.is_finite() => {
                // A heading that moves (a yaw ramp) is followed without lag: its rate is fed forward.
                let moving = self.last_yaw_setpoint_rad.map_or(0.0, |last| wrap_pi(yaw - last) / dt_s);
                self.last_yaw_setpoint_rad = Some(yaw);
                moving.clamp(-yaw_rate_max, yaw_rate_max) + l.yaw_approach_gain_per_s * wrap_pi(yaw - r.yaw_rad)
            }
            YawSetpoint::Rate(rate) if rate.is_finite() => {
                self.last_yaw_setpoint_rad = None;
                rate
            }
            _ => {
                self.last_yaw_setpoint_rad = None;
                0.0
            }
        }
        .clamp(-yaw_rate_max, yaw_rate_max);
        r.yaw_rate_radps = rate;
        r.yaw_rad = wrap_pi(r.yaw_rad + rate * dt_s);
        let yaw_leash = l.max_yaw_error_deg.to_radians();
        let yaw_ahead = wrap_pi(r.yaw_rad - yaw_now);
        if yaw_ahead.abs() > yaw_leash {
            r.yaw_rad = wrap_pi(yaw_now + yaw_ahead.signum() * yaw_leash);
        }
        *r
    }

    /// Position PIDs → desired acceleration → thrust vector within the thrust and tilt limits →
    /// roll/pitch at the current yaw (`euler`: the estimate's angles) and collective thrust.
    fn position_control(
        &mut self,
        r: &Reference,
        est: &Estimate,
        euler: &Euler,
        dt_s: f64,
    ) -> (AttitudeSetpoint, bool) {
        let l = self.config.limits;
        let e = r.p_n_m - est.p_n_m;
        let e_rate = r.v_n_mps - est.v_n_mps;
        let mut a_n = r.a_n_mps2;
        for k in 0..3 {
            a_n[k] += self.position[k].update(e[k], e_rate[k], dt_s, self.blocks.position[k]);
        }
        // The specific force the rotors must give, NED: s = a − g.
        let s_max = self.max_thrust_n / self.mass_kg;
        let s_min = l.min_thrust_fraction * s_max;
        let up_wanted = self.gravity_mps2 - a_n.z;
        let up = up_wanted.clamp(s_min, s_max);
        // The z loop's output is a_z (down positive): more thrust means a smaller a_z.
        let z_block = if up_wanted > s_max {
            Block::Decrease
        } else if up_wanted < s_min {
            Block::Increase
        } else {
            Block::None
        };
        let h_max = (self.tan_max_tilt * up).min((s_max * s_max - up * up).max(0.0).sqrt());
        let mut h = Vec3::new(a_n.x, a_n.y, 0.0);
        let tilt_limited = h.norm() > h_max;
        if tilt_limited {
            h *= h_max / h.norm();
        }
        self.blocks.position = [
            if tilt_limited { Block::toward(a_n.x) } else { Block::None },
            if tilt_limited { Block::toward(a_n.y) } else { Block::None },
            z_block,
        ];

        let (sin_yaw, cos_yaw) = (euler.sin.z, euler.cos.z);
        let forward = cos_yaw * h.x + sin_yaw * h.y;
        let right = -sin_yaw * h.x + cos_yaw * h.y;
        let pitch_rad = (-forward).atan2(up);
        let roll_rad = right.atan2((forward * forward + up * up).sqrt());
        // Collective thrust: the demanded specific force projected on the current thrust axis, so a
        // vehicle that is still turning toward the new attitude does not get pushed sideways.
        let s_n = Vec3::new(h.x, h.y, -up);
        let thrust_axis_n = -est.q_nb.transform_vector(&Vec3::z());
        let thrust_n = (self.mass_kg * s_n.dot(&thrust_axis_n)).clamp(self.mass_kg * s_min, self.max_thrust_n);
        let attitude =
            AttitudeSetpoint { roll_rad, pitch_rad, yaw_rad: r.yaw_rad, yaw_rate_radps: r.yaw_rate_radps, thrust_n };
        (attitude, tilt_limited)
    }

    /// Attitude PIDs on the Euler-angle errors (`euler`: the estimate's) mapped to body axes →
    /// torque → allocation.
    fn attitude_control(
        &mut self,
        sp: &AttitudeSetpoint,
        est: &Estimate,
        euler: &Euler,
        dt_s: f64,
    ) -> [f64; MAX_ROTORS] {
        let rpy = &euler.rpy;
        let (sin_roll, cos_roll) = (euler.sin.x, euler.cos.x);
        let (sin_pitch, cos_pitch) = (euler.sin.y, euler.cos.y);
        // Euler rates → body rates (the inverse of paper eq. 16-17): ω = W·[φ̇, θ̇, ψ̇].
        let w_matrix =
            Mat3::new(1.0, 0.0, -sin_pitch, 0.0, cos_roll, sin_roll * cos_pitch, 0.0, -sin_roll, cos_roll * cos_pitch);
        let e_euler = Vec3::new(wrap_pi(sp.roll_rad - rpy.x), sp.pitch_rad - rpy.y, wrap_pi(sp.yaw_rad - rpy.z));
        let e_b = w_matrix * e_euler;
        let rate_ref_b = w_matrix * Vec3::new(0.0, 0.0, sp.yaw_rate_radps);
        let w = est.w_b_radps;
        let mut alpha_b = Vec3::zeros();
        for k in 0..3 {
            alpha_b[k] = self.attitude[k].update(e_b[k], rate_ref_b[k] - w[k], dt_s, self.blocks.attitude[k]);
        }
        let torque_b_nm = self.inertia_kgm2 * alpha_b + w.cross(&(self.inertia_kgm2 * w));
        let demand = Demand { thrust_n: sp.thrust_n, torque_b_nm };
        let failed = self.allocator.failed_mask();
        let mut allocation =
            if failed == 0 {
                self.allocator.allocate(&demand)
            } else {
                // A failed rotor still pushes at the speed its ESC reports (stuck, slow): the rotors in
                // use make the rest. It keeps the command it had when it failed.
                let u_failed: [f64; MAX_ROTORS] = std::array::from_fn(|i| {
                    if failed & (1 << i) != 0 {
                        self.monitor.measured_radps(i).powi(2)
                    } else {
                        0.0
                    }
                });
                let made = self.full_allocator.effect_of_squared(&u_failed);
                let rest = Demand {
                    thrust_n: demand.thrust_n - made.thrust_n,
                    torque_b_nm: demand.torque_b_nm - made.torque_b_nm,
                };
                let mut allocation = self.allocator.allocate(&rest);
                for i in (0..self.allocator.rotor_count()).filter(|i| failed & (1 << i) != 0) {
                    allocation.rotor_speed_radps[i] = self.monitor.held_command_radps(i);
                }
                allocation.achieved.thrust_n += made.thrust_n;
                allocation.achieved.torque_b_nm += made.torque_b_nm;
                allocation
            };
        if !self.allocator.yaw_controlled() {
            // Yaw is given up: its integrator must not wind up.
            allocation.yaw_scale = 0.0;
        }

        let roll_pitch_cut = allocation.roll_pitch_scale < 1.0;
        self.blocks.attitude = [
            if roll_pitch_cut { Block::toward(torque_b_nm.x) } else { Block::None },
            if roll_pitch_cut { Block::toward(torque_b_nm.y) } else { Block::None },
            if allocation.yaw_scale < 1.0 { Block::toward(torque_b_nm.z) } else { Block::None },
        ];
        // Thrust the rotors could not give (Increase: wanted more) also stops the z integrator
        // pushing that way (more thrust = smaller a_z).
        if self.blocks.position[2] == Block::None {
            self.blocks.position[2] = match allocation.thrust_block {
                Block::Increase => Block::Decrease,
                Block::Decrease => Block::Increase,
                Block::None => Block::None,
            };
        }
        self.last_command = allocation.rotor_speed_radps;
        self.monitor.commanded(&self.last_command, dt_s);
        // The inner loop alone (`update_attitude`) has no position reference: the vehicle itself.
        let reference = self.reference.unwrap_or(Reference {
            p_n_m: est.p_n_m,
            v_n_mps: est.v_n_mps,
            a_n_mps2: Vec3::zeros(),
            yaw_rad: rpy.z,
            yaw_rate_radps: 0.0,
        });
        self.diagnostics = Some(Diagnostics { reference, attitude: *sp, demand, allocation, tilt_limited: false });
        self.last_command
    }
}
