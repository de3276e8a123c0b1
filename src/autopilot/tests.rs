//! Closed-loop tests of the cascade on the full model (every default effect on).

use super::*;
use crate::airframe::Airframe;
use crate::math::euler_rpy;
use crate::physics::sensors::{SensorNoise, Sensors};
use crate::physics::{step, Inputs, Model, MAX_ROTORS};

const DT_S: f64 = 1e-3;

/// One closed-loop run, recording every step.
struct Run {
    model: Model,
    cascade: Cascade,
    state: State,
    sensors: Option<Sensors>,
    /// (t, state, command) per step.
    trace: Vec<(f64, State, [f64; MAX_ROTORS])>,
}

impl Run {
    fn new(model: Model, state: State) -> Self {
        let cascade = Cascade::new(&model, &AutopilotConfig::default());
        Run { model, cascade, state, sensors: None, trace: Vec::new() }
    }

    fn falcon_at(p_n_m: Vec3) -> Self {
        let model = Airframe::falcon_v5().model();
        let mut state = State::at_rest(p_n_m, 0.0, model.gear_height_m);
        if !state.on_ground {
            state.rotor_speed_radps[..model.rotor_count].fill(model.hover_speed_radps());
        }
        Run::new(model, state)
    }

    fn estimate(&mut self) -> Estimate {
        match self.sensors.as_mut() {
            None => Estimate::from_state(&self.state),
            Some(sensors) => {
                let inputs = Inputs { rotor_cmd_radps: [0.0; MAX_ROTORS], vbat_v: 16.0 };
                Estimate::from_reading(&sensors.sample(&self.model, &self.state, &inputs))
            }
        }
    }

    fn fly(&mut self, sp: &Setpoint, seconds: f64) {
        let steps = (seconds / DT_S).round() as usize;
        for _ in 0..steps {
            let est = self.estimate();
            let cmd = self.cascade.update(sp, &est, DT_S);
            self.state = step(&self.model, &self.state, &Inputs { rotor_cmd_radps: cmd, vbat_v: 16.0 }, DT_S)
                .expect("the flight stays finite");
            self.trace.push((self.state.t_s, self.state, cmd));
        }
    }

    fn max_tilt_deg(&self) -> f64 {
        max_tilt_deg(&self.trace)
    }
}

fn max_tilt_deg(trace: &[(f64, State, [f64; MAX_ROTORS])]) -> f64 {
    trace
        .iter()
        .map(|(_, s, _)| {
            let z_b = s.q_nb.transform_vector(&Vec3::z());
            z_b.z.clamp(-1.0, 1.0).acos().to_degrees()
        })
        .fold(0.0, f64::max)
}

#[test]
fn takes_off_from_the_ground_and_hovers() {
    let mut run = Run::falcon_at(Vec3::zeros());
    assert!(run.state.on_ground);
    let target = Vec3::new(0.0, 0.0, -3.0);
    run.fly(&Setpoint::hold(target, 0.0), 10.0);
    let err = (run.state.p_n_m - target).norm();
    assert!(err < 0.01, "hover error {err} m at {:?}", run.state.p_n_m);
    assert!(!run.state.on_ground);
    let rpy = euler_rpy(&run.state.q_nb);
    assert!(rpy.norm() < 1e-3, "attitude {rpy:?}");
}

#[test]
fn hover_holds_within_1_cm_with_sensor_noise() {
    let mut run = Run::falcon_at(Vec3::new(0.0, 0.0, -3.0));
    run.sensors = Some(Sensors::new(SensorNoise::typical(), 7));
    let target = Vec3::new(0.0, 0.0, -3.0);
    run.fly(&Setpoint::hold(target, 0.0), 10.0);
    // The reference starts from the first (noisy) estimate: judge the hold after a 1 s hand-over.
    let held = &run.trace[1000..];
    let worst = held.iter().map(|(_, s, _)| (s.p_n_m - target).norm()).fold(0.0, f64::max);
    assert!(worst < 0.01, "worst hover error {worst} m");
    let rms = (held.iter().map(|(_, s, _)| (s.p_n_m - target).norm_squared()).sum::<f64>() / held.len() as f64).sqrt();
    assert!(rms < 0.004, "rms hover error {rms} m");
    assert!(max_tilt_deg(held) < 1.0, "tilt {}", max_tilt_deg(held));
}

#[test]
fn far_setpoint_saturates_gracefully() {
    let mut run = Run::falcon_at(Vec3::zeros());
    let far = Vec3::new(500.0, -300.0, -200.0);
    run.fly(&Setpoint::hold(far, 2.0), 20.0);
    let limits = Limits::default();
    let max_speed = run.trace.iter().flat_map(|(_, _, cmd)| cmd[..8].iter().copied()).fold(0.0, f64::max);
    assert!(max_speed <= run.model.rotor_max_radps, "command {max_speed}");
    let tilt = run.max_tilt_deg();
    assert!(tilt <= limits.max_tilt_deg, "tilt {tilt} deg");
    let integrals = run.cascade.integral_terms();
    for (k, value) in integrals.iter().enumerate() {
        let bound = if k < 3 { limits.position_integral_limit_mps2 } else { limits.attitude_integral_limit_radps2 };
        assert!(value.abs() <= bound, "integrator {k}: {value}");
    }
    let v = run.state.v_n_mps();
    assert!(v.xy().norm() < limits.max_speed_xy_mps * 1.05, "speed {v:?}");
    assert!(-v.z < limits.max_climb_mps * 1.05, "climb {v:?}");
}
