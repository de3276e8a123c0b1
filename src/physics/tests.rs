//! Physics tests: hover, signs, the transport term, free fall, term-by-term switches, determinism,
//! and property tests of the invariants.

use super::model::{ground_effect_factor, ground_effect_factors};
use super::*;
use crate::airframe::Airframe;
use crate::math::{euler_rpy, quat_from_rpy, Vec3};
use proptest::prelude::*;

fn falcon() -> Model {
    Model::try_from(&Airframe::falcon_v5()).unwrap()
}

/// The Falcon V5 with every effect on, the beyond-paper ones included.
fn falcon_all_effects() -> Model {
    let mut model = falcon();
    for name in EFFECT_NAMES {
        model.effects.set(name, true).unwrap();
    }
    model
}

fn airborne(model: &Model) -> State {
    State::at_rest(Vec3::new(0.0, 0.0, -10.0), 0.0, model.gear_height_m)
}

fn run(model: &Model, mut state: State, inputs: &Inputs, seconds: f64) -> State {
    let steps = (seconds / DT_S).round() as usize;
    for _ in 0..steps {
        state = step(model, &state, inputs, DT_S).unwrap();
    }
    state
}

/// Rotors at `speeds`, already spun up.
fn spun_up(mut state: State, speeds: &[f64]) -> (State, Inputs) {
    state.rotor_speed_radps[..speeds.len()].copy_from_slice(speeds);
    (state, Inputs::from_speeds(speeds, 16.0))
}

/// Hover speed on every rotor, 5 % more on those `pick` selects.
fn boosted(model: &Model, pick: impl Fn(&Rotor) -> bool) -> Vec<f64> {
    let hover = model.hover_speed_radps();
    model.rotors().iter().map(|rotor| if pick(rotor) { 1.05 * hover } else { hover }).collect()
}

/// Body angular acceleration and linear acceleration right now.
fn accelerations(model: &Model, state: &State, inputs: &Inputs) -> (Vec3, Vec3) {
    let terms = model.terms(state, &state.rotor_speed_radps, inputs.vbat_v);
    (model.angular_acceleration(state, &terms), model.linear_acceleration(state, &terms))
}

#[test]
fn hover_holds_position_and_attitude_for_10_s() {
    // All of the paper's effects plus motor lag: none of them acts in a still hover.
    let model = falcon();
    let hover = model.hover_speed_radps();
    let (state, inputs) = spun_up(airborne(&model), &[hover; 8]);
    let end = run(&model, state, &inputs, 10.0);
    assert!((end.p_n_m - state.p_n_m).norm() < 1e-3, "drift {:?}", end.p_n_m - state.p_n_m);
    assert!(euler_rpy(&end.q_nb).norm() < 1e-6, "attitude {:?}", euler_rpy(&end.q_nb));
}

#[test]
fn resting_on_the_ground_nothing_moves() {
    let model = falcon_all_effects();
    let start = State::at_rest(Vec3::new(1.0, 2.0, 0.0), 0.7, model.gear_height_m);
    assert!(start.on_ground && start.p_n_m.z == -model.gear_height_m);
    // Rotors idling below hover: the vehicle stays put.
    let idle = Inputs::uniform(8, 0.5 * model.hover_speed_radps(), 16.0);
    let end = run(&model, start, &idle, 5.0);
    assert!(end.on_ground);
    assert_eq!(end.p_n_m, start.p_n_m);
    assert_eq!(end.q_nb, start.q_nb);
    assert_eq!(end.v_b_mps, Vec3::zeros());
    // The accelerometer feels the ground's push: [0, 0, -g] when level.
    let f = model.specific_force_b(&end, &idle);
    assert!((f - Vec3::new(0.0, 0.0, -model.gravity_mps2)).norm() < 1e-12, "{f:?}");
}

#[test]
fn takes_off_cleanly_and_lands_without_bounce() {
    let model = falcon();
    let mut state = State::at_rest(Vec3::zeros(), 0.0, model.gear_height_m);
    let climb = Inputs::uniform(8, 1.1 * model.hover_speed_radps(), 16.0);
    state = run(&model, state, &climb, 2.0);
    assert!(!state.on_ground && state.p_n_m.z < -1.0, "{:?}", state.p_n_m);
    // Cut the rotors: it falls, touches down at the gear height and stays there.
    let off = Inputs::uniform(8, 0.0, 16.0);
    let mut lowest = f64::NEG_INFINITY;
    for _ in 0..5000 {
        state = step(&model, &state, &off, DT_S).unwrap();
        lowest = lowest.max(state.p_n_m.z);
        if state.on_ground {
            break;
        }
    }
    assert!(state.on_ground);
    for _ in 0..2000 {
        state = step(&model, &state, &off, DT_S).unwrap();
        assert!(state.on_ground, "bounced");
        lowest = lowest.max(state.p_n_m.z);
    }
    assert_eq!(lowest, -model.gear_height_m, "penetrated the ground");
}

#[test]
fn more_thrust_on_the_front_pitches_nose_up() {
    let model = falcon();
    let (state, inputs) = spun_up(airborne(&model), &boosted(&model, |rotor| rotor.p_b_m.x > 0.0));
    let (w_dot, _) = accelerations(&model, &state, &inputs);
    assert!(w_dot.y > 0.1, "{w_dot:?}");
    assert!(w_dot.x.abs() < 1e-9 && w_dot.z.abs() < 1e-9, "{w_dot:?}");
    let end = run(&model, state, &inputs, 0.2);
    assert!(euler_rpy(&end.q_nb).y > 0.0);
}

#[test]
fn more_thrust_on_the_right_rolls_left() {
    let model = falcon();
    let (state, inputs) = spun_up(airborne(&model), &boosted(&model, |rotor| rotor.p_b_m.y > 0.0));
    let (w_dot, _) = accelerations(&model, &state, &inputs);
    assert!(w_dot.x < -0.1, "{w_dot:?}");
    let end = run(&model, state, &inputs, 0.2);
    assert!(euler_rpy(&end.q_nb).x < 0.0, "roll must be negative (left)");
}

#[test]
fn faster_counter_clockwise_rotors_yaw_positive() {
    let model = falcon();
    let hover = model.hover_speed_radps();
    let (state, inputs) = spun_up(airborne(&model), &boosted(&model, |rotor| rotor.spin < 0.0));
    let (w_dot, _) = accelerations(&model, &state, &inputs);
    assert!(w_dot.z > 0.0, "{w_dot:?}");
    // Exactly d·Σ(ω_ccw² − ω_cw²)/I_zz.
    let d = 2.0e-7;
    let expected = d * 4.0 * ((1.05 * hover).powi(2) - hover.powi(2)) / 0.110;
    assert!((w_dot.z - expected).abs() < 1e-9 * expected.abs(), "{} vs {expected}", w_dot.z);
}

#[test]
fn spin_numbering_matches_spec() {
    let model = falcon();
    let spins: Vec<f64> = model.rotors().iter().map(|r| r.spin).collect();
    assert_eq!(spins, [1.0, -1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0]);
    let lw = 0.30 * std::f64::consts::FRAC_1_SQRT_2;
    let p = |i: usize| model.rotors()[i].p_b_m;
    assert!((p(0) - Vec3::new(lw, lw, -0.05)).norm() < 1e-12);
    assert!((p(3) - Vec3::new(-lw, lw, 0.05)).norm() < 1e-12);
    assert!((p(4) - Vec3::new(-lw, -lw, -0.05)).norm() < 1e-12);
    assert!((p(7) - Vec3::new(lw, -lw, 0.05)).norm() < 1e-12);
}

#[test]
fn gyroscopic_torque_has_the_sign_of_omega_cross_l_r() {
    let mut model = falcon();
    model.effects = Effects::none();
    model.effects.gyroscopic = true;
    let mut state = airborne(&model);
    state.w_b_radps = Vec3::new(0.3, -0.2, 0.1);
    // Clockwise rotors faster: L_r along +z.
    let speeds: Vec<f64> = model.rotors().iter().map(|r| if r.spin > 0.0 { 600.0 } else { 500.0 }).collect();
    state.rotor_speed_radps[..8].copy_from_slice(&speeds);
    let terms = model.terms(&state, &state.rotor_speed_radps, 16.0);
    let l_r = Vec3::new(0.0, 0.0, 6.0e-5 * 4.0 * (600.0 - 500.0));
    let tau_gyro = state.w_b_radps.cross(&l_r);
    // The paper's τ_gyro = ω × L_r (eq. 25) is subtracted in eq. 41: the body feels −τ_gyro.
    assert!((terms.gyroscopic_tau_b + tau_gyro).norm() < 1e-15);
    // eq. 29: [ω_y·I_r·ω_rz, −ω_x·I_r·ω_rz, 0].
    let expected = Vec3::new(-0.2 * l_r.z, -0.3 * l_r.z, 0.0);
    assert!((tau_gyro - expected).norm() < 1e-15, "{tau_gyro:?}");
}

/// Hand-computed drag case: v_b = [2, −1, 0.5], rotors at 500 rad/s, no rotation.
fn drag_case() -> (Model, State) {
    let model = falcon();
    let mut state = airborne(&model);
    state.v_b_mps = Vec3::new(2.0, -1.0, 0.5);
    state.rotor_speed_radps[..8].fill(500.0);
    (model, state)
}

#[test]
fn k_drag_terms_oppose_horizontal_velocity_and_match_their_formula() {
    let (model, state) = drag_case();
    let terms = model.terms(&state, &state.rotor_speed_radps, 16.0);
    let v_p = Vec3::new(2.0, -1.0, 0.0);
    for (force, k) in
        [(terms.rotor_drag_f_b, 0.02), (terms.translational_drag_f_b, 0.01), (terms.profile_drag_f_b, 0.01)]
    {
        assert!((force + 8.0 * k * v_p).norm() < 1e-12, "{force:?} vs k = {k}");
        assert!(force.dot(&v_p) < 0.0);
        assert_eq!(force.z, 0.0);
    }
}

#[test]
fn blade_flapping_matches_its_formula_and_brakes() {
    let (model, state) = drag_case();
    let terms = model.terms(&state, &state.rotor_speed_radps, 16.0);
    let (a_1c, a_1s, r, b, w) = (0.6, 0.1, 0.127, 1.2e-5, 500.0);
    // Lateral parts cancel between the four cw and four ccw rotors; the braking part adds up.
    let expected = 8.0 * b * w * (1.0 / r) * Vec3::new(-a_1c * 2.0, a_1c, 0.0);
    assert!((terms.flapping_f_b - expected).norm() < 1e-12, "{:?} vs {expected:?}", terms.flapping_f_b);
    assert!(terms.flapping_f_b.dot(&Vec3::new(2.0, -1.0, 0.0)) < 0.0);
    // One clockwise rotor alone: the lateral A_1s part, s_i = +1 as the paper's eq. 32.
    let mut one = state;
    one.rotor_speed_radps = [0.0; MAX_ROTORS];
    one.rotor_speed_radps[0] = w;
    let f1 = model.terms(&one, &one.rotor_speed_radps, 16.0).flapping_f_b;
    let (vx, vy) = (2.0, -1.0);
    let expected1 = b * w / r * Vec3::new(-a_1c * vx + a_1s * vy, -a_1s * vx - a_1c * vy, 0.0);
    assert!((f1 - expected1).norm() < 1e-12, "{f1:?} vs {expected1:?}");
    // A stopped rotor flaps nothing (T/ω computed as b·ω).
    let mut stopped = state;
    stopped.rotor_speed_radps = [0.0; MAX_ROTORS];
    assert_eq!(model.terms(&stopped, &stopped.rotor_speed_radps, 16.0).flapping_f_b, Vec3::zeros());
}

#[test]
fn drag_acts_at_each_rotor_and_coaxial_pairs_cancel_their_h_moments() {
    let (model, state) = drag_case();
    let terms = model.terms(&state, &state.rotor_speed_radps, 16.0);
    // Equal K drag on every rotor: the ±h moments of each pair cancel, and so do the arms.
    assert!(terms.rotor_drag_tau_b.norm() < 1e-15, "{:?}", terms.rotor_drag_tau_b);
    // One rotor's drag acts at p_i: its moment is p_i × D_i.
    let mut single = model.clone();
    single.rotor_count = 1;
    let t1 = single.terms(&state, &state.rotor_speed_radps, 16.0);
    let expected = model.rotors()[0].p_b_m.cross(&t1.rotor_drag_f_b);
    assert!((t1.rotor_drag_tau_b - expected).norm() < 1e-15);
    assert!(t1.rotor_drag_tau_b.x.abs() > 0.0);
    // Unequal thrust in a pair (upper faster): flapping leaves a moment from the ±h offsets.
    let mut unequal = state;
    for i in (0..8).step_by(2) {
        unequal.rotor_speed_radps[i] = 600.0;
    }
    let tu = model.terms(&unequal, &unequal.rotor_speed_radps, 16.0);
    assert!(tu.flapping_tau_b.norm() > 1e-4, "{:?}", tu.flapping_tau_b);
    // Equal speeds: the flapping moments from ±h cancel in x, y.
    assert!(terms.flapping_tau_b.x.abs() < 1e-12 && terms.flapping_tau_b.y.abs() < 1e-12);
}

#[test]
fn friction_opposes_motion_quadratically() {
    let (model, mut state) = drag_case();
    state.w_b_radps = Vec3::new(1.0, -2.0, 0.5);
    let terms = model.terms(&state, &state.rotor_speed_radps, 16.0);
    let v = state.v_b_mps;
    assert!((terms.linear_friction_f_b + 0.1 * v.component_mul(&v.abs())).norm() < 1e-15);
    let w = state.w_b_radps;
    assert!((terms.angular_friction_tau_b + 0.005 * w.component_mul(&w.abs())).norm() < 1e-15);
}

#[test]
fn transport_term_keeps_earth_velocity() {
    // Gravity and every force off: a torque-free body spinning about an arbitrary axis while
    // drifting must keep its earth-frame velocity and its rotational energy. The paper's printed
    // +2ω×v would rotate and grow the velocity instead.
    let mut model = falcon();
    model.effects = Effects::none();
    model.effects.coriolis = true;
    model.gravity_mps2 = 0.0;
    model.set_inertia(crate::math::Mat3::new(0.06, 0.004, -0.002, 0.004, 0.07, 0.003, -0.002, 0.003, 0.11)).unwrap();
    let mut state = airborne(&model);
    state.p_n_m.z = -1000.0;
    state.q_nb = quat_from_rpy(0.3, -0.2, 1.0);
    state.v_b_mps = Vec3::new(3.0, -2.0, 1.0);
    state.w_b_radps = Vec3::new(1.3, -0.7, 2.1);
    let v_n0 = state.v_n_mps();
    let energy = |s: &State| 0.5 * s.w_b_radps.dot(&(model.inertia.kgm2() * s.w_b_radps));
    let e0 = energy(&state);
    let end = run(&model, state, &Inputs::uniform(8, 0.0, 16.0), 10.0);
    assert!((end.v_n_mps() - v_n0).norm() < 1e-9 * v_n0.norm(), "{:?} vs {v_n0:?}", end.v_n_mps());
    assert!((energy(&end) - e0).abs() < 1e-9 * e0);
    // The printed form, +2ω×v, does not keep it.
    let printed = |s: &State| s.v_b_mps + 3.0 * s.w_b_radps.cross(&s.v_b_mps) * DT_S;
    let mut s = state;
    for _ in 0..1000 {
        let v_next = printed(&s);
        s = run(&model, s, &Inputs::uniform(8, 0.0, 16.0), DT_S);
        s.v_b_mps = v_next;
    }
    assert!((s.v_n_mps() - v_n0).norm() > 0.1, "the paper's sign would pass too");
}

#[test]
fn free_fall_accelerates_at_g() {
    let model = falcon();
    let state = State::at_rest(Vec3::new(0.0, 0.0, -500.0), 0.3, model.gear_height_m);
    let end = run(&model, state, &Inputs::uniform(8, 0.0, 16.0), 1.0);
    // Linear friction slows it slightly; with friction off it is exact.
    let mut bare = model.clone();
    bare.effects.linear_friction = false;
    let exact = run(&bare, state, &Inputs::uniform(8, 0.0, 16.0), 2.0);
    assert!((exact.v_n_mps().z - 2.0 * 9.81).abs() < 1e-9, "{}", exact.v_n_mps().z);
    assert!((exact.p_n_m.z - (-500.0 + 0.5 * 9.81 * 4.0)).abs() < 1e-9);
    assert!(end.v_n_mps().z < 9.81 && end.v_n_mps().z > 8.0, "{}", end.v_n_mps().z);
}

#[test]
fn disabling_an_effect_removes_exactly_its_terms() {
    let model = falcon_all_effects();
    let mut state = airborne(&model);
    state.p_n_m.z = -0.3; // near the ground, so ground effect is active
    state.v_b_mps = Vec3::new(2.0, -1.0, 0.5);
    state.w_b_radps = Vec3::new(0.4, -0.3, 0.2);
    state.q_nb = quat_from_rpy(0.1, -0.05, 0.3);
    // Unequal speeds with Σ s_i ω_i ≠ 0, so that every term is non-zero.
    let speeds = [520.0, 470.0, 455.0, 505.0, 540.0, 480.0, 460.0, 510.0];
    state.rotor_speed_radps[..8].copy_from_slice(&speeds);
    let mut windy = model.clone();
    windy.wind_n_mps = Vec3::new(3.0, 1.0, 0.0);
    let all = windy.terms(&state, &state.rotor_speed_radps, 15.0);
    let field_pairs = |t: &Terms| -> Vec<(&'static str, Vec3)> {
        vec![
            ("thrust_f", t.thrust_f_b),
            ("thrust_tau", t.thrust_tau_b),
            ("reaction", t.reaction_tau_b),
            ("gyroscopic", t.gyroscopic_tau_b),
            ("angular_friction", t.angular_friction_tau_b),
            ("linear_friction", t.linear_friction_f_b),
            ("flapping_f", t.flapping_f_b),
            ("flapping_tau", t.flapping_tau_b),
            ("rotor_drag_f", t.rotor_drag_f_b),
            ("rotor_drag_tau", t.rotor_drag_tau_b),
            ("translational_f", t.translational_drag_f_b),
            ("translational_tau", t.translational_drag_tau_b),
            ("profile_f", t.profile_drag_f_b),
            ("profile_tau", t.profile_drag_tau_b),
        ]
    };
    // Which terms each single-term effect owns.
    let owned: &[(&str, &[&str])] = &[
        ("gyroscopic", &["gyroscopic"]),
        ("angular_friction", &["angular_friction"]),
        ("linear_friction", &["linear_friction"]),
        ("blade_flapping", &["flapping_f", "flapping_tau"]),
        ("rotor_drag", &["rotor_drag_f", "rotor_drag_tau"]),
        ("translational_drag", &["translational_f", "translational_tau"]),
        ("profile_drag", &["profile_f", "profile_tau"]),
    ];
    for (effect, terms_owned) in owned {
        let mut narrowed = windy.clone();
        narrowed.effects.set(effect, false).unwrap();
        let less = narrowed.terms(&state, &state.rotor_speed_radps, 15.0);
        for ((name, with), (_, without)) in field_pairs(&all).into_iter().zip(field_pairs(&less)) {
            if terms_owned.contains(&name) {
                assert!(with.norm() > 0.0, "{effect}: {name} was already zero");
                assert_eq!(without, Vec3::zeros(), "{effect}: {name} left");
            } else {
                assert_eq!(with, without, "{effect} changed {name}");
            }
        }
    }
    // Thrust scalers change only thrust-proportional terms, by their factor.
    let mut no_ground = windy.clone();
    no_ground.effects.ground_effect = false;
    let t = no_ground.terms(&state, &state.rotor_speed_radps, 15.0);
    assert!(all.thrust_f_b.z < t.thrust_f_b.z, "ground effect must add thrust (more negative z)");
    assert_eq!(all.linear_friction_f_b, t.linear_friction_f_b);
    // Wind changes the air-relative terms and not thrust.
    let mut still = windy.clone();
    still.effects.wind = false;
    let s = still.terms(&state, &state.rotor_speed_radps, 15.0);
    assert_eq!(s.thrust_f_b, all.thrust_f_b);
    assert_ne!(s.rotor_drag_f_b, all.rotor_drag_f_b);
    // Coriolis lives in the kinematics.
    let mut no_coriolis = windy.clone();
    no_coriolis.effects.coriolis = false;
    let with = windy.linear_acceleration(&state, &all);
    let without = no_coriolis.linear_acceleration(&state, &all);
    assert!((with - without + state.w_b_radps.cross(&state.v_b_mps)).norm() < 1e-12);
}

#[test]
fn each_lane_of_the_ground_effect_is_its_own_rotors_alone() {
    // Paired with any other height, a rotor's factor is the one it has alone, bit for bit.
    let r = falcon().rotor_radius_m;
    let q = r / 4.0;
    let heights = [-1.0, -0.0, 0.0, q / 2.0, q, q * (1.0 + 1e-15), 1.2 * q, r, 3.0 * r, 100.0, 1e200, f64::NAN];
    for pair in heights.chunks(2) {
        let lanes = ground_effect_factors(r, wide::f64x2::new([pair[0], pair[1]])).to_array();
        for (height, factor) in pair.iter().zip(lanes) {
            assert_eq!(factor.to_bits(), ground_effect_factor(r, *height).to_bits(), "at {height} m");
        }
    }
}

#[test]
fn beyond_paper_thrust_factors() {
    let mut model = falcon();
    let r = model.rotor_radius_m;
    assert_eq!(ground_effect_factor(r, r / 8.0), 1.5);
    assert!((ground_effect_factor(r, r) - 1.0 / (1.0 - 1.0 / 16.0)).abs() < 1e-12);
    assert!(ground_effect_factor(r, 100.0) < 1.0001);
    let rotor = model.rotors()[1];
    assert!(rotor.lower);
    model.effects.coaxial_interference = true;
    assert_eq!(model.thrust_factor(&rotor, f64::INFINITY, 16.0), 0.8);
    assert_eq!(model.thrust_factor(&model.rotors()[0], f64::INFINITY, 16.0), 1.0);
    model.effects.coaxial_interference = false;
    model.effects.battery_sag = true;
    assert!((model.thrust_factor(&rotor, f64::INFINITY, 15.0) - 0.95).abs() < 1e-12);
}

#[test]
fn motor_lag_is_first_order_and_saturates() {
    let model = falcon();
    let state = airborne(&model);
    let cmd = Inputs::uniform(8, 2000.0, 16.0); // beyond ω_max
    let after_tau = run(&model, state, &cmd, 0.03);
    let expected = 1200.0 * (1.0 - (-1.0_f64).exp());
    assert!((after_tau.rotor_speed_radps[0] - expected).abs() < 1.0, "{}", after_tau.rotor_speed_radps[0]);
    let settled = run(&model, after_tau, &cmd, 0.5);
    assert!(settled.rotor_speed_radps[..8].iter().all(|&w| w <= 1200.0 && w > 1199.0));
}

#[test]
fn same_inputs_give_identical_bytes() {
    let model = falcon_all_effects();
    let go = || {
        let (mut state, _) = spun_up(airborne(&model), &[400.0; 8]);
        let mut trace = Vec::new();
        for k in 0..3000 {
            let speeds: Vec<f64> = (0..8).map(|i| 480.0 + 30.0 * ((k as f64 * 0.01 + i as f64).sin())).collect();
            state = step(&model, &state, &Inputs::from_speeds(&speeds, 15.8), DT_S).unwrap();
            trace.extend(state.p_n_m.iter().chain(state.q_nb.coords.iter()).map(|c| c.to_bits()));
        }
        trace
    };
    assert_eq!(go(), go());
}

#[test]
fn bad_inputs_never_enter_the_state() {
    let model = falcon();
    let state = airborne(&model);
    let mut inputs = Inputs::uniform(8, 500.0, 16.0);
    inputs.rotor_cmd_radps[3] = f64::NAN;
    assert!(matches!(step(&model, &state, &inputs, DT_S), Err(StepError::BadRotorCommand { rotor: 4, .. })));
    inputs.rotor_cmd_radps[3] = -1.0;
    assert!(matches!(step(&model, &state, &inputs, DT_S), Err(StepError::BadRotorCommand { rotor: 4, .. })));
    let ok = Inputs::uniform(8, 500.0, 16.0);
    assert!(matches!(step(&model, &state, &ok, f64::INFINITY), Err(StepError::BadTimeStep(_))));
    assert!(matches!(step(&model, &state, &Inputs { vbat_v: f64::NAN, ..ok }, DT_S), Err(StepError::BadVoltage(_))));
}

#[test]
fn divergence_ends_with_a_reason() {
    let mut model = falcon();
    let tiny = model.inertia.kgm2() * 1e-100;
    model.set_inertia(tiny).unwrap(); // absurd: the rates blow up at once
    let mut state = airborne(&model);
    state.w_b_radps = Vec3::new(1e10, 1e10, 0.0);
    state.rotor_speed_radps[..8].fill(1000.0);
    let inputs = Inputs::uniform(8, 1000.0, 16.0);
    let mut result = Ok(state);
    for _ in 0..100 {
        result = step(&model, result.as_ref().unwrap(), &inputs, DT_S);
        if result.is_err() {
            break;
        }
    }
    let err = result.unwrap_err();
    assert!(matches!(err, StepError::Diverged { .. }), "{err}");
    assert!(err.to_string().contains("not finite"), "{err}");
}

fn arb_state() -> impl Strategy<Value = (State, [f64; 8])> {
    (
        prop::array::uniform3(-50.0..50.0f64),
        prop::array::uniform3(-15.0..15.0f64),
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(-6.0..6.0f64),
        prop::array::uniform8(0.0..1200.0f64),
        prop::array::uniform8(0.0..1300.0f64),
    )
        .prop_map(|(p, v, rpy, w, speeds, cmd)| {
            let mut state = State::at_rest(Vec3::new(p[0], p[1], -30.0 + p[2].min(0.0)), 0.0, 0.1);
            state.v_b_mps = Vec3::from(v);
            state.q_nb = quat_from_rpy(rpy[0], rpy[1] / 2.0, rpy[2]);
            state.w_b_radps = Vec3::from(w);
            state.rotor_speed_radps[..8].copy_from_slice(&speeds);
            (state, cmd)
        })
}

/// Every force and torque term written out rotor by rotor, as docs/model.md states it (the reference
/// `Model::terms` is checked against: it sums the same terms regrouped for speed).
fn terms_rotor_by_rotor(model: &Model, state: &State, vbat_v: f64) -> Terms {
    let e = &model.effects;
    let r_nb = state.q_nb.to_rotation_matrix().into_inner();
    let w = state.w_b_radps;
    let v_air = model.air_velocity_b(state);
    let v_p = Vec3::new(v_air.x, v_air.y, 0.0);
    let f = &model.flapping;
    let b_flap_w = Vec3::new(-f.b_2 * w.x + f.b_1 * w.y, f.b_1 * w.x - f.b_2 * w.y, 0.0);
    let mut t = Terms::default();
    let mut spin_sum = 0.0;
    for (rotor, &speed) in model.rotors().iter().zip(state.rotor_speed_radps.iter()) {
        let height = -(state.p_n_m.z + r_nb.row(2).transpose().dot(&rotor.p_b_m));
        let per_speed = rotor.thrust_coefficient * speed * model.thrust_factor(rotor, height, vbat_v);
        let thrust = per_speed * speed;
        let f_i = Vec3::new(0.0, 0.0, -thrust);
        t.thrust_f_b += f_i;
        t.thrust_tau_b += rotor.p_b_m.cross(&f_i);
        t.reaction_tau_b.z -= rotor.spin * rotor.torque_coefficient * speed * speed;
        spin_sum += rotor.spin * speed;
        let add = |force: Vec3, f_b: &mut Vec3, tau_b: &mut Vec3| {
            *f_b += force;
            *tau_b += rotor.p_b_m.cross(&force);
        };
        if e.blade_flapping {
            let (s, r) = (rotor.spin, model.rotor_radius_m);
            let a_flap = nalgebra::Matrix3::new(-f.a_1c, s * f.a_1s, 0.0, -s * f.a_1s, -f.a_1c, 0.0, 0.0, 0.0, 0.0) / r;
            add(per_speed * (a_flap * v_p + b_flap_w), &mut t.flapping_f_b, &mut t.flapping_tau_b);
        }
        if e.rotor_drag {
            add(-model.k_rotor_drag * v_p, &mut t.rotor_drag_f_b, &mut t.rotor_drag_tau_b);
        }
        if e.translational_drag {
            let k = if model.k_translational_2 != 0.0 {
                let disc = 2.0 * model.air_density_kgpm3 * std::f64::consts::PI * model.rotor_radius_m.powi(2);
                model.k_translational_2 * (-v_air.z + (thrust.max(0.0) / disc).sqrt()).powi(4)
            } else {
                model.k_translational_1
            };
            add(-k * v_p, &mut t.translational_drag_f_b, &mut t.translational_drag_tau_b);
        }
        if e.profile_drag {
            add(-model.k_profile_drag * v_p, &mut t.profile_drag_f_b, &mut t.profile_drag_tau_b);
        }
    }
    if e.gyroscopic {
        t.gyroscopic_tau_b = -w.cross(&Vec3::new(0.0, 0.0, model.rotor_inertia_kgm2 * spin_sum));
    }
    if e.angular_friction {
        t.angular_friction_tau_b = -model.angular_friction.component_mul(&w.component_mul(&w.abs()));
    }
    if e.linear_friction {
        t.linear_friction_f_b = -model.linear_friction.component_mul(&v_air.component_mul(&v_air.abs()));
    }
    t
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn terms_equal_their_rotor_by_rotor_formulas(
        (state, _cmd) in arb_state(),
        fast_drag in any::<bool>(),
        one_rotor_off in 0..9usize,
        rotor_count in 5..=8usize,
        ground_height_m in prop::option::of(-0.1..1.5f64),
    ) {
        let mut model = falcon_all_effects();
        model.wind_n_mps = Vec3::new(3.0, -2.0, 0.5);
        if fast_drag {
            model.k_translational_2 = 1e-5;
        }
        // Fewer rotors in use than the airframe has, odd counts too (the rotor pass takes two at
        // a time); the state keeps its speeds past the count, which must not count.
        model.rotor_count = rotor_count;
        let mut state = state;
        if one_rotor_off < 8 {
            state.rotor_speed_radps[one_rotor_off] = 0.0;
        }
        // Near the ground, the ground effect's every branch: rotors above, at and below r/4.
        if let Some(height_m) = ground_height_m {
            state.p_n_m.z = -height_m;
        }
        let fast = model.terms(&state, &state.rotor_speed_radps, 15.0);
        let reference = terms_rotor_by_rotor(&model, &state, 15.0);
        let pairs = [
            (fast.thrust_f_b, reference.thrust_f_b), (fast.thrust_tau_b, reference.thrust_tau_b),
            (fast.reaction_tau_b, reference.reaction_tau_b), (fast.gyroscopic_tau_b, reference.gyroscopic_tau_b),
            (fast.angular_friction_tau_b, reference.angular_friction_tau_b),
            (fast.linear_friction_f_b, reference.linear_friction_f_b),
            (fast.flapping_f_b, reference.flapping_f_b), (fast.flapping_tau_b, reference.flapping_tau_b),
            (fast.rotor_drag_f_b, reference.rotor_drag_f_b), (fast.rotor_drag_tau_b, reference.rotor_drag_tau_b),
            (fast.translational_drag_f_b, reference.translational_drag_f_b),
            (fast.translational_drag_tau_b, reference.translational_drag_tau_b),
            (fast.profile_drag_f_b, reference.profile_drag_f_b), (fast.profile_drag_tau_b, reference.profile_drag_tau_b),
        ];
        for (k, (a, b)) in pairs.iter().enumerate() {
            prop_assert!((a - b).norm() <= 1e-12 * (1.0 + b.norm()), "term {}: {:?} vs {:?}", k, a, b);
        }
    }

    #[test]
    fn steps_keep_the_quaternion_unit_and_everything_finite((state, cmd) in arb_state()) {
        let model = falcon_all_effects();
        let inputs = Inputs::from_speeds(&cmd, 15.0);
        let terms = model.terms(&state, &state.rotor_speed_radps, 15.0);
        prop_assert!(crate::math::all_finite(&model.angular_acceleration(&state, &terms)));
        prop_assert!(crate::math::all_finite(&model.linear_acceleration(&state, &terms)));
        let mut s = state;
        for _ in 0..50 {
            s = step(&model, &s, &inputs, DT_S).unwrap();
            prop_assert!((s.q_nb.norm() - 1.0).abs() < 1e-12);
            prop_assert!(s.rotor_speed_radps[..8].iter().all(|w| (0.0..=1200.0).contains(w)));
        }
    }

    #[test]
    fn replaying_logged_rotor_speeds_reproduces_the_logged_accelerations((state, cmd) in arb_state()) {
        // A logged sample (ideal sensors) turned back into a state and pushed through the model
        // gives the logged specific force.
        let model = falcon_all_effects();
        let inputs = Inputs::from_speeds(&cmd, 15.0);
        let s = step(&model, &state, &inputs, DT_S).unwrap();
        let sample = crate::flightlog::Sample::ideal(&model, &s, &cmd, 15.0);
        let rebuilt = crate::replay::state_from_sample(&model, &sample);
        let again = model.specific_force_b(&rebuilt, &inputs);
        prop_assert!((again - sample.accel_b_mps2).norm() < 1e-9 * (1.0 + again.norm()), "{:?} vs {:?}", again, sample.accel_b_mps2);
    }
}
