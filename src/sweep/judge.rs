//! What one flight gives: the metrics of its row and its outcome, judged step by step as it flies
//! (so that a crash or a geofence breach ends the run at once).

use super::plan::{Flight, Limits, Plan};
use super::RunSpec;
use crate::math::{cos_tilt, Vec3};
use crate::physics::{Model, State, DT_S};
use crate::scenario::{simulate_until, StepView};
use crate::simulation::SimConfig;
use std::ops::ControlFlow;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// A scenario flown to the end of its path, airborne and upright.
    Completed,
    /// On the ground and upright at the end: a mission's landing, or a scenario that came down
    /// gently or never lifted off (the reason says which).
    Landed,
    /// Hit the ground too fast or tilted, or flipped in the air.
    Crashed,
    /// Left the plan's geofence.
    Geofence,
    /// The physics diverged (a quantity became non-finite).
    Diverged,
    /// Did not finish: a scenario that ended away from its path's end, a mission not landed in time.
    Timeout,
    /// Not flown: the sampled airframe or gains are not valid.
    Invalid,
}

impl Outcome {
    pub const ALL: [Outcome; 7] = [
        Outcome::Completed,
        Outcome::Landed,
        Outcome::Crashed,
        Outcome::Geofence,
        Outcome::Diverged,
        Outcome::Timeout,
        Outcome::Invalid,
    ];

    /// The name in `results.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::Landed => "landed",
            Outcome::Crashed => "crashed",
            Outcome::Geofence => "geofence",
            Outcome::Diverged => "diverged",
            Outcome::Timeout => "timeout",
            Outcome::Invalid => "invalid",
        }
    }

    pub fn from_name(name: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.name() == name)
    }
}

/// The numbers of one run (`None`: not measured, an empty cell).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    pub outcome: Outcome,
    /// Why it ended so (empty when it went as planned).
    pub reason: String,
    /// RMS of the 3-D distance from the setpoint over the tracking window, m.
    pub tracking_rmse_m: Option<f64>,
    pub max_tracking_error_m: Option<f64>,
    /// Largest tilt of the body z axis from vertical, deg.
    pub peak_tilt_deg: Option<f64>,
    /// Largest actual rotor speed, rad/s.
    pub peak_rotor_speed_radps: Option<f64>,
    /// Time some rotor command sat at the rotor's top speed (or, airborne, at its lowest), s.
    pub saturated_s: Option<f64>,
    /// When the flight was done: a scenario's arrival at its path's end, a mission's landing, s.
    pub time_to_complete_s: Option<f64>,
    /// Simulated time flown, s.
    pub flight_s: Option<f64>,
}

impl Metrics {
    pub fn not_flown(outcome: Outcome, reason: String) -> Self {
        Metrics {
            outcome,
            reason,
            tracking_rmse_m: None,
            max_tracking_error_m: None,
            peak_tilt_deg: None,
            peak_rotor_speed_radps: None,
            saturated_s: None,
            time_to_complete_s: None,
            flight_s: None,
        }
    }
}

/// The running judgement of one flight.
pub(super) struct Judge {
    limits: Limits,
    start_n_m: Vec3,
    window_start_s: f64,
    rotor_count: usize,
    rotor_max_radps: f64,
    rotor_min_radps: f64,
    count: u64,
    sq_sum: f64,
    max_error_m: f64,
    lowest_cos_tilt: f64,
    /// cos of `limits.flip_tilt_deg`.
    cos_flip_tilt: f64,
    peak_speed: f64,
    saturated_steps: u64,
    pub(super) airborne_before: Option<State>,
    pub(super) took_off: bool,
    came_down_s: Option<f64>,
    last_t_s: f64,
    pub(super) ended: Option<(Outcome, String)>,
}

fn tilt_deg(state: &State) -> f64 {
    cos_tilt(&state.q_nb).acos().to_degrees()
}

impl Judge {
    pub(super) fn new(limits: Limits, start_n_m: Vec3, window_start_s: f64, model: &Model) -> Self {
        Judge {
            limits,
            start_n_m,
            window_start_s,
            rotor_count: model.rotor_count,
            rotor_max_radps: model.rotor_max_radps,
            rotor_min_radps: model.rotor_min_radps,
            count: 0,
            sq_sum: 0.0,
            max_error_m: 0.0,
            lowest_cos_tilt: 1.0,
            cos_flip_tilt: limits.flip_tilt_deg.to_radians().cos(),
            peak_speed: 0.0,
            saturated_steps: 0,
            airborne_before: None,
            took_off: false,
            came_down_s: None,
            last_t_s: 0.0,
            ended: None,
        }
    }

    /// One step: `setpoint_n_m` is where the vehicle should be (if the autopilot tracks a
    /// position). Breaks on a crash or a breach.
    pub(super) fn add(&mut self, state: &State, setpoint_n_m: Option<&Vec3>, command_radps: &[f64]) -> ControlFlow<()> {
        let t = state.t_s;
        self.last_t_s = t;
        if let Some(setpoint_n_m) = setpoint_n_m.filter(|_| t >= self.window_start_s) {
            let e = (setpoint_n_m - state.p_n_m).norm();
            self.sq_sum += e * e;
            self.max_error_m = self.max_error_m.max(e);
            self.count += 1;
        }
        let cos_tilt_now = cos_tilt(&state.q_nb);
        self.lowest_cos_tilt = self.lowest_cos_tilt.min(cos_tilt_now);
        let speeds = &state.rotor_speed_radps[..self.rotor_count];
        self.peak_speed = speeds.iter().fold(self.peak_speed, |m, &w| m.max(w));
        let airborne = !state.on_ground;
        let at_top = command_radps.iter().any(|&c| c >= self.rotor_max_radps - 1e-9);
        let at_bottom = airborne && command_radps.iter().any(|&c| c <= self.rotor_min_radps + 1e-9);
        if at_top || at_bottom {
            self.saturated_steps += 1;
        }
        let l = self.limits;
        if airborne {
            self.took_off = true;
            // Tilted past the limit: a cosine below the limit's (the arccosine only for the reason).
            if cos_tilt_now < self.cos_flip_tilt {
                let tilt = tilt_deg(state);
                return self.end(Outcome::Crashed, format!("flipped: tilted {tilt:.0} deg at t = {t:.2} s"));
            }
            let from_start = state.p_n_m - self.start_n_m;
            let horizontal = from_start.xy().norm();
            if l.geofence_radius_m > 0.0 && horizontal > l.geofence_radius_m {
                return self.end(
                    Outcome::Geofence,
                    format!("{horizontal:.1} m from the start at t = {t:.2} s (fence {} m)", l.geofence_radius_m),
                );
            }
            if l.geofence_height_m > 0.0 && -from_start.z > l.geofence_height_m {
                return self.end(
                    Outcome::Geofence,
                    format!("{:.1} m above the start at t = {t:.2} s (fence {} m)", -from_start.z, l.geofence_height_m),
                );
            }
            self.airborne_before = Some(*state);
        } else if let Some(before) = self.airborne_before.take() {
            // Touch-down: judged on the last airborne state (the contact stops the body).
            let down_mps = before.v_n_mps().z;
            let tilt = tilt_deg(&before);
            if down_mps > l.crash_speed_mps || tilt > l.crash_tilt_deg {
                return self.end(
                    Outcome::Crashed,
                    format!("hit the ground at {down_mps:.1} m/s, tilted {tilt:.0} deg, at t = {t:.2} s"),
                );
            }
            self.came_down_s = Some(t);
        }
        ControlFlow::Continue(())
    }

    pub(super) fn end(&mut self, outcome: Outcome, reason: String) -> ControlFlow<()> {
        self.ended = Some((outcome, reason));
        ControlFlow::Break(())
    }

    pub(super) fn metrics(&self, outcome: Outcome, reason: String, time_to_complete_s: Option<f64>) -> Metrics {
        let flown = self.count > 0;
        Metrics {
            outcome,
            reason,
            tracking_rmse_m: flown.then(|| (self.sq_sum / self.count as f64).sqrt()),
            max_tracking_error_m: flown.then_some(self.max_error_m),
            peak_tilt_deg: Some(self.lowest_cos_tilt.acos().to_degrees()),
            peak_rotor_speed_radps: Some(self.peak_speed),
            saturated_s: Some(self.saturated_steps as f64 * DT_S),
            time_to_complete_s,
            flight_s: Some(self.last_t_s),
        }
    }
}

/// Flies `spec` on `model` (the sampled airframe in its wind) and judges it.
pub fn fly(plan: &Plan, spec: &RunSpec, model: &Model) -> Metrics {
    match &plan.flight {
        Flight::Scenario(scenario) => fly_scenario(plan, spec, model, scenario),
        Flight::Mission(mission) => super::mission::fly(plan, spec, model, mission),
    }
}

fn fly_scenario(plan: &Plan, spec: &RunSpec, model: &Model, scenario: &crate::scenario::Scenario) -> Metrics {
    // Sweeps fly the airframe's own rotor limit (a varied `rotors.max_speed_radps` takes effect).
    let mut scenario = crate::scenario::Scenario { rotor_limit_radps: None, ..scenario.clone() };
    scenario.failures.extend(spec.failure.iter().map(super::Failure::scheduled));
    let end = scenario.waypoints.last().expect("checked scenario");
    let mut judge = Judge::new(plan.limits, scenario.start_p_n_m, scenario.error_window_start_s, model);
    let mut arrived_s = None;
    let sim = SimConfig::new(plan.sensors, spec.seed);
    let result = simulate_until(model, &spec.autopilot, &scenario, &sim, |v: &StepView| {
        let flow = judge.add(v.state, Some(&v.path.p_n_m), &v.command_radps[..model.rotor_count]);
        if arrived_s.is_none() && v.state.t_s >= end.t_s && (v.state.p_n_m - end.p_n_m).norm() <= plan.limits.arrival_m
        {
            arrived_s = Some(v.state.t_s);
        }
        flow
    });
    if let Err(e) = result {
        let reason = match e {
            crate::scenario::ScenarioError::Physics { source, .. } => source.to_string(),
            other => other.to_string(),
        };
        return judge.metrics(Outcome::Diverged, reason, None);
    }
    if let Some((outcome, reason)) = judge.ended.clone() {
        return judge.metrics(outcome, reason, None);
    }
    if judge.airborne_before.is_none() {
        let reason = match judge.came_down_s {
            Some(t) if judge.took_off => format!("came down at t = {t:.2} s and stayed on the ground"),
            _ => "never lifted off".to_string(),
        };
        return judge.metrics(Outcome::Landed, reason, None);
    }
    match arrived_s {
        Some(t) => judge.metrics(Outcome::Completed, String::new(), Some(t)),
        None => {
            let last = judge.airborne_before.expect("airborne");
            let away = (last.p_n_m - end.p_n_m).norm();
            judge.metrics(Outcome::Timeout, format!("ended {away:.2} m from the path's end"), None)
        }
    }
}
