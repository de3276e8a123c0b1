//! The fixed-step RK4 integrator with motor lag and ground contact (docs/model.md).

use super::model::{Model, StepConstants, MAX_ROTORS};
use super::state::{Inputs, State};
use crate::math::{Quat, Vec3};
use nalgebra::{Quaternion, Vector4};

/// Why a step could not be taken. The state is never advanced past a bad input or a divergence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("rotor {rotor} command {value} rad/s is not a finite, non-negative speed")]
    BadRotorCommand { rotor: usize, value: f64 },
    #[error("battery voltage {0} V is not finite and positive")]
    BadVoltage(f64),
    #[error("time step {0} s is not finite and positive")]
    BadTimeStep(f64),
    #[error("wind gust {0:?} m/s is not finite")]
    BadGust([f64; 3]),
    #[error("the simulation diverged at t = {t_s:.4} s: {quantity} is not finite")]
    Diverged { t_s: f64, quantity: &'static str },
}

/// Time derivative of the continuous part of the state.
#[derive(Debug, Clone, Copy)]
struct Derivative {
    p_dot_n: Vec3,
    v_dot_b: Vec3,
    q_dot: Vector4<f64>,
    w_dot_b: Vec3,
    rotor_dot: [f64; MAX_ROTORS],
}

/// The derivative at `state`; `target_radps` are the rotor commands already clamped to the rotor
/// limits and `held` what the terms need that holds still over the step (both the same for the
/// four RK4 stages, so made once per step).
#[inline]
fn derivative(model: &Model, held: &StepConstants, state: &State, target_radps: &[f64; MAX_ROTORS]) -> Derivative {
    let r_nb = state.q_nb.to_rotation_matrix().into_inner();
    let terms = model.terms_with(state, &r_nb, &state.rotor_speed_radps, held);
    let w = state.w_b_radps;
    // q̇ = ½·q ⊗ [0, ω] = ½·[−q_v·ω, q_w·ω + q_v × ω], the product with a pure quaternion
    // written out.
    let q = state.q_nb.quaternion();
    let q_v = q.imag();
    let q_dot_v = (q.w * w + q_v.cross(&w)) * 0.5;
    let q_dot = Vector4::new(q_dot_v.x, q_dot_v.y, q_dot_v.z, -0.5 * q_v.dot(&w));
    // First-order lag toward the clamped command (`Model::rotor_acceleration`, with the division
    // by τ_m a product with 1/τ_m). Every lane is computed (branch-free): past the rotor count
    // the command is zero, and so is the state's speed (`State::rotor_speed_radps`).
    let rotor_dot = if model.effects.motor_lag {
        let rate_per_s = held.inverse_motor_time_constant_per_s;
        std::array::from_fn(|i| (target_radps[i] - state.rotor_speed_radps[i]) * rate_per_s)
    } else {
        [0.0; MAX_ROTORS]
    };
    Derivative {
        p_dot_n: r_nb * state.v_b_mps,
        v_dot_b: model.linear_acceleration_with(state, &r_nb, &terms, held.inverse_mass_per_kg),
        q_dot,
        w_dot_b: model.angular_acceleration(state, &terms),
        rotor_dot,
    }
}

/// `state + h·d`, the quaternion left unnormalised until the end of the step. Rotors past the
/// rotor count have zero speed and zero derivative, so every lane is computed (branch-free).
#[inline]
fn advanced(state: &State, d: &Derivative, h: f64) -> State {
    State {
        t_s: state.t_s,
        p_n_m: state.p_n_m + d.p_dot_n * h,
        v_b_mps: state.v_b_mps + d.v_dot_b * h,
        q_nb: Quat::new_unchecked(Quaternion::from(state.q_nb.coords + d.q_dot * h)),
        w_b_radps: state.w_b_radps + d.w_dot_b * h,
        rotor_speed_radps: std::array::from_fn(|i| state.rotor_speed_radps[i] + d.rotor_dot[i] * h),
        on_ground: state.on_ground,
    }
}

fn check_inputs(model: &Model, inputs: &Inputs, dt_s: f64) -> Result<(), StepError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(StepError::BadTimeStep(dt_s));
    }
    if !(inputs.vbat_v.is_finite() && inputs.vbat_v > 0.0) {
        return Err(StepError::BadVoltage(inputs.vbat_v));
    }
    if !crate::math::all_finite(&inputs.gust_n_mps) {
        return Err(StepError::BadGust(inputs.gust_n_mps.into()));
    }
    // A finite, non-negative speed is one in [0, f64::MAX] (NaN and ±∞ are not).
    let commands = &inputs.rotor_cmd_radps[..model.rotor_count];
    match commands.iter().position(|cmd| !(0.0..=f64::MAX).contains(cmd)) {
        Some(i) => Err(StepError::BadRotorCommand { rotor: i + 1, value: commands[i] }),
        None => Ok(()),
    }
}

/// Whether the rotors, at the state's speeds, lift the vehicle off its gear: the non-gravitational
/// force along earth-up exceeds the weight.
fn lifts_off(model: &Model, held: &StepConstants, state: &State) -> bool {
    let r_nb = state.q_nb.to_rotation_matrix().into_inner();
    let force_b = model.terms_with(state, &r_nb, &state.rotor_speed_radps, held).force_b();
    let up_n = -state.q_nb.transform_vector(&force_b).z;
    up_n > model.mass_kg * model.gravity_mps2
}

/// Advances `state` by `dt_s` with fixed-step RK4. Pure and deterministic.
///
/// Ground contact is a constraint: resting on the gear, the body holds still (level, at
/// `z = −h_gear`) until the rotors lift it; a body that reaches the gear height while descending
/// stops there (no penetration, no bounce) and is landed.
pub fn step(model: &Model, state: &State, inputs: &Inputs, dt_s: f64) -> Result<State, StepError> {
    check_inputs(model, inputs, dt_s)?;
    let n = model.rotor_count;
    // A failed rotor acts between the command and the motor (`physics::faults`).
    let commands = if inputs.rotor_faults.any() {
        inputs.rotor_faults.apply(&inputs.rotor_cmd_radps)
    } else {
        inputs.rotor_cmd_radps
    };
    let mut target_radps = [0.0; MAX_ROTORS];
    for (target, &cmd) in target_radps[..n].iter_mut().zip(&commands[..n]) {
        *target = model.clamp_rotor_speed(cmd);
    }
    // Ideal rotors (no motor lag) are at their commands; a copy of the state is made only then.
    let mut ideal_rotors;
    let s0 = if model.effects.motor_lag {
        state
    } else {
        ideal_rotors = *state;
        ideal_rotors.rotor_speed_radps[..n].copy_from_slice(&target_radps[..n]);
        &ideal_rotors
    };

    let held = model.step_constants(inputs.vbat_v, &inputs.gust_n_mps);
    let t_s = state.t_s + dt_s;
    if s0.on_ground && !lifts_off(model, &held, s0) {
        // Only the motors move while the vehicle rests on the ground.
        let mut rest = *s0;
        if model.effects.motor_lag {
            let alpha = 1.0 - (-dt_s / model.motor_time_constant_s).exp();
            for (speed, &target) in rest.rotor_speed_radps[..n].iter_mut().zip(&target_radps[..n]) {
                *speed += (target - *speed) * alpha;
            }
        }
        return checked(rest, t_s);
    }
    let k1 = derivative(model, &held, s0, &target_radps);
    let k2 = derivative(model, &held, &advanced(s0, &k1, 0.5 * dt_s), &target_radps);
    let k3 = derivative(model, &held, &advanced(s0, &k2, 0.5 * dt_s), &target_radps);
    let k4 = derivative(model, &held, &advanced(s0, &k3, dt_s), &target_radps);
    let rotor_dot =
        std::array::from_fn(|i| k1.rotor_dot[i] + 2.0 * (k2.rotor_dot[i] + k3.rotor_dot[i]) + k4.rotor_dot[i]);
    let sum = Derivative {
        p_dot_n: k1.p_dot_n + 2.0 * (k2.p_dot_n + k3.p_dot_n) + k4.p_dot_n,
        v_dot_b: k1.v_dot_b + 2.0 * (k2.v_dot_b + k3.v_dot_b) + k4.v_dot_b,
        q_dot: k1.q_dot + 2.0 * (k2.q_dot + k3.q_dot) + k4.q_dot,
        w_dot_b: k1.w_dot_b + 2.0 * (k2.w_dot_b + k3.w_dot_b) + k4.w_dot_b,
        rotor_dot,
    };
    let mut next = advanced(s0, &sum, dt_s / 6.0);
    // In the air (a vehicle that lifts off leaves the ground in this step).
    next.on_ground = false;
    // Back to a unit quaternion (a product with 1/|q| rather than four divisions).
    let q = next.q_nb.into_inner();
    next.q_nb = Quat::new_unchecked(q * (1.0 / q.norm()));
    for speed in &mut next.rotor_speed_radps[..n] {
        *speed = model.clamp_rotor_speed(*speed);
    }
    if next.p_n_m.z >= -model.gear_height_m {
        touch_down(model, &mut next);
    }
    checked(next, t_s)
}

/// `next` at time `t_s`, or the divergence if some quantity of it is not finite. (Each way out of
/// `step` ends here, so that the new state is written once, into the result.)
#[inline(always)]
fn checked(mut next: State, t_s: f64) -> Result<State, StepError> {
    next.t_s = t_s;
    match next.first_non_finite() {
        Some(quantity) => Err(StepError::Diverged { t_s, quantity }),
        None => Ok(next),
    }
}

/// Puts the body on its gear: at the gear height, level with its yaw kept, at rest.
fn touch_down(model: &Model, state: &mut State) {
    let yaw = state.q_nb.euler_angles().2;
    state.p_n_m.z = -model.gear_height_m;
    state.q_nb = Quat::from_euler_angles(0.0, 0.0, yaw);
    state.v_b_mps = Vec3::zeros();
    state.w_b_radps = Vec3::zeros();
    state.on_ground = true;
}
