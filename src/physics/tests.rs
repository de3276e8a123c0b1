//! Physics tests: hover, signs, the transport term, free fall, term-by-term switches, determinism.

use super::*;
use crate::airframe::Airframe;
use crate::math::{euler_rpy, quat_from_rpy, Vec3};

fn falcon() -> Model {
    Airframe::falcon_v5().model()
}

fn airborne(model: &Model) -> State {
    State::at_rest(Vec3::new(0.0, 0.0, -10.0), 0.0, model.gear_height_m)
}

fn run(model: &Model, mut state: State, inputs: &Inputs, seconds: f64) -> State {
    let steps = (seconds / 1e-3).round() as usize;
    for _ in 0..steps {
        state = step(model, &state, inputs, 1e-3).unwrap();
    }
    state
}

#[test]
fn hover_holds_position_and_attitude_for_10_s() {
    let model = falcon();
    let hover = model.hover_speed_radps();
    let mut state = airborne(&model);
    state.rotor_speed_radps[..8].fill(hover);
    let start = state;
    let end = run(&model, state, &Inputs::uniform(8, hover, 16.0), 10.0);
    assert!((end.p_n_m - start.p_n_m).norm() < 1e-3, "drift {:?}", end.p_n_m - start.p_n_m);
    let rpy = euler_rpy(&end.q_nb);
    assert!(rpy.norm() < 1e-6, "attitude {rpy:?}");
}
