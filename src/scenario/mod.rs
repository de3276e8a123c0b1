//! The paper's experiments (Section 4.2-4.3) as headless closed-loop flights: a scenario is a
//! piecewise-linear path of position and yaw setpoints over time, flown by the cascade autopilot on
//! the physics model. `fly` is pure (no IO) and returns the samples and the summary numbers; `run`
//! is `octosim scenario`: it writes the flight log (docs/log-format.md), the SVG figures and `summary.json`.
//!
//! The paper gives no exact ramps; the ones chosen here are fixed and stated in
//! `docs/autopilot.md`:
//! - **exp1**: start on the ground at the origin; from t = 0 hold 3 m altitude while x and y follow
//!   linear ramps, x = 0.4·t m, y = 0.2·t m (0.45 m/s along the path), no yaw, for 50 s.
//! - **exp2**: exp1 until t = 21 s; then a step of the y setpoint by −4 m (opposite to the current
//!   flight) after which y ramps back at −0.2 m/s, while x keeps its ramp; from 21 s to 41 s the
//!   yaw setpoint turns 0 → 180° (9°/s), then holds.

#[cfg(feature = "plots")]
pub(crate) mod plots;
pub mod ulog;
#[cfg(feature = "plots")]
pub use plots::PlotError;

use crate::autopilot::{AutopilotConfig, Cascade, Estimate, Reference, Setpoint, YawSetpoint};
use crate::flightlog::{LogWriter, Sample};
use crate::math::{cos_tilt, wrap_pi, yaw_rad, Vec3};
use crate::physics::sensor_suite::Readings;
use crate::physics::sensors::{Reading, SensorNoise, Sensors};
use crate::physics::{Model, State, StepError, DT_S, MAX_ROTORS};
use crate::simulation::{ScheduledFailure, SensorMode, SimConfig, Simulation};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The battery voltage the scenarios fly with (V_ref of the Falcon V5: no sag).
pub const SCENARIO_VBAT_V: f64 = 16.0;

/// One corner of a scenario's setpoint path: at `t_s`, position `p_n_m` (NED, m) and heading
/// `yaw_rad` (unwrapped: 2π is a whole turn). Between corners the setpoint moves linearly; two
/// corners at the same time make a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub t_s: f64,
    pub p_n_m: Vec3,
    pub yaw_rad: f64,
}

/// A closed-loop flight to fly.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub duration_s: f64,
    /// Physics (and autopilot) step, s.
    pub dt_s: f64,
    /// Start position and heading: on the ground when z ≥ −h_gear (rotors stopped), else
    /// hovering (rotors at hover speed).
    pub start_p_n_m: Vec3,
    pub start_yaw_rad: f64,
    /// Rotor speed limit for this flight, rad/s (the paper's experiments: 1200), if it overrides
    /// the airframe's.
    pub rotor_limit_radps: Option<f64>,
    /// At least one; sorted by time.
    pub waypoints: Vec<Waypoint>,
    /// Tracking errors count from this time on (after the take-off), s.
    pub error_window_start_s: f64,
    /// Failures injected at their times (none in the paper's experiments).
    pub failures: Vec<ScheduledFailure>,
}

/// The setpoint a scenario gives at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    pub p_n_m: Vec3,
    /// Slope of the path (the velocity feed-forward), m/s.
    pub v_n_mps: Vec3,
    /// Heading, wrapped to (−π, π].
    pub yaw_rad: f64,
}

impl PathPoint {
    /// The autopilot setpoint: position with velocity feed-forward, heading.
    pub fn setpoint(&self) -> Setpoint {
        Setpoint {
            position_n_m: Some(self.p_n_m),
            velocity_n_mps: Some(self.v_n_mps),
            yaw: YawSetpoint::Angle(self.yaw_rad),
        }
    }
}

const EXPERIMENT_ALTITUDE_M: f64 = 3.0;

impl Scenario {
    /// The names `by_name` knows.
    pub const NAMES: [&'static str; 3] = ["exp1", "exp2", "hover"];

    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "exp1" => Some(Self::exp1()),
            "exp2" => Some(Self::exp2()),
            "hover" => Some(Self::hover()),
            _ => None,
        }
    }

    /// Experiment 1 (Section 4.2): 3 m altitude, linear ramps in x and y, no yaw, 50 s.
    pub fn exp1() -> Self {
        let z = -EXPERIMENT_ALTITUDE_M;
        Scenario {
            name: "exp1".into(),
            duration_s: 50.0,
            dt_s: DT_S,
            start_p_n_m: Vec3::zeros(),
            start_yaw_rad: 0.0,
            rotor_limit_radps: Some(1200.0),
            waypoints: vec![
                Waypoint { t_s: 0.0, p_n_m: Vec3::new(0.0, 0.0, z), yaw_rad: 0.0 },
                Waypoint { t_s: 50.0, p_n_m: Vec3::new(20.0, 10.0, z), yaw_rad: 0.0 },
            ],
            error_window_start_s: 5.0,
            failures: Vec::new(),
        }
    }

    /// A 30 s hover at 10 m over the origin, from an airborne start: the stage for a failure
    /// (`--fail motor:3:off@10`) or for wind and turbulence (`--wind 8 --turbulence 2`).
    pub fn hover() -> Self {
        let hold = Vec3::new(0.0, 0.0, -10.0);
        Scenario {
            name: "hover".into(),
            duration_s: 30.0,
            dt_s: DT_S,
            start_p_n_m: hold,
            start_yaw_rad: 0.0,
            rotor_limit_radps: None,
            waypoints: vec![Waypoint { t_s: 0.0, p_n_m: hold, yaw_rad: 0.0 }],
            error_window_start_s: 2.0,
            failures: Vec::new(),
        }
    }

    /// Experiment 2 (Section 4.3): exp1, then at 21 s a −4 m step of y and a reversed y ramp, and
    /// a yaw turn of 180° from 21 s to 41 s.
    pub fn exp2() -> Self {
        let z = -EXPERIMENT_ALTITUDE_M;
        let ramp = |t: f64| Vec3::new(0.4 * t, 0.2 * t, z);
        let after_step = |t: f64| Vec3::new(0.4 * t, 0.2 * 21.0 - 4.0 - 0.2 * (t - 21.0), z);
        let pi = std::f64::consts::PI;
        Scenario {
            name: "exp2".into(),
            waypoints: vec![
                Waypoint { t_s: 0.0, p_n_m: ramp(0.0), yaw_rad: 0.0 },
                Waypoint { t_s: 21.0, p_n_m: ramp(21.0), yaw_rad: 0.0 },
                Waypoint { t_s: 21.0, p_n_m: after_step(21.0), yaw_rad: 0.0 },
                Waypoint { t_s: 41.0, p_n_m: after_step(41.0), yaw_rad: pi },
                Waypoint { t_s: 50.0, p_n_m: after_step(50.0), yaw_rad: pi },
            ],
            ..Self::exp1()
        }
    }

    /// The setpoint at time `t_s` (held before the first and after the last corner; at a step, the
    /// later corner).
    pub fn path_at(&self, t_s: f64) -> PathPoint {
        let w = &self.waypoints;
        let hold = |p: &Waypoint| PathPoint { p_n_m: p.p_n_m, v_n_mps: Vec3::zeros(), yaw_rad: wrap_pi(p.yaw_rad) };
        if t_s < w[0].t_s {
            return hold(&w[0]);
        }
        // The last segment that starts at or before t.
        let Some(i) = (0..w.len() - 1).rev().find(|&i| w[i].t_s <= t_s && t_s < w[i + 1].t_s) else {
            return hold(&w[w.len() - 1]);
        };
        let (a, b) = (&w[i], &w[i + 1]);
        let span = b.t_s - a.t_s;
        let f = (t_s - a.t_s) / span;
        PathPoint {
            p_n_m: a.p_n_m + (b.p_n_m - a.p_n_m) * f,
            v_n_mps: (b.p_n_m - a.p_n_m) / span,
            yaw_rad: wrap_pi(a.yaw_rad + (b.yaw_rad - a.yaw_rad) * f),
        }
    }

    fn check(&self) -> Result<(), ScenarioError> {
        let bad = |message: String| Err(ScenarioError::Invalid { scenario: self.name.clone(), message });
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return bad(format!("duration {} s is not positive", self.duration_s));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= self.duration_s) {
            return bad(format!("time step {} s is not in (0, duration]", self.dt_s));
        }
        if self.waypoints.is_empty() {
            return bad("no waypoints".into());
        }
        if self.waypoints.windows(2).any(|p| p[1].t_s < p[0].t_s) {
            return bad("waypoints are not sorted by time".into());
        }
        Ok(())
    }
}

/// Why a flight could not be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario `{scenario}`: {message}")]
    Invalid { scenario: String, message: String },
    #[error("scenario `{scenario}`: {source}")]
    Physics {
        scenario: String,
        #[source]
        source: StepError,
    },
    /// An output file that could not be written.
    #[error("{file}: cannot {action}: {message}")]
    Output { file: String, action: &'static str, message: String },
    #[cfg(feature = "plots")]
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
}

/// What a flight looked like at one physics step (what observers of `simulate` see).
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    pub state: &'a State,
    /// What the autopilot flew on at this step.
    pub estimate: &'a Estimate,
    /// The reading of `SensorMode::Readings` flights (`None` otherwise).
    pub reading: Option<&'a Reading>,
    /// The latest value of every sensor of the suite.
    pub sensors: &'a Readings,
    pub path: &'a PathPoint,
    /// The autopilot's shaped reference (what its position and yaw loops track).
    pub reference: &'a Reference,
    pub command_radps: &'a [f64; MAX_ROTORS],
    /// The battery voltage the step flew with, V.
    pub vbat_v: f64,
    /// Rotors the autopilot has found failed (bit i: rotor i + 1).
    pub failed_rotors: u16,
}

/// Flies `scenario` with the cascade at every physics step, calling `observe` before each step
/// (and once at the end, `t = duration`). The autopilot sees the sensor reading (ideal when `noise`
/// is the default). Pure and deterministic: same inputs, same calls, bit for bit.
pub fn simulate(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    noise: SensorNoise,
    seed: u64,
    observe: impl FnMut(&StepView),
) -> Result<(), ScenarioError> {
    let sensors = if noise == SensorNoise::default() { SensorMode::Ideal } else { SensorMode::Readings(noise) };
    simulate_with(model, config, scenario, &SimConfig::new(sensors, seed), observe)
}

/// Flies `scenario` on the [`Simulation`] of `sim` (sensors, seed, estimator), the cascade at every
/// physics step, the scenario's failures at their times, the model's wind and turbulence; calls
/// `observe` before each step and once at the end. Pure and deterministic.
pub fn simulate_with(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    sim: &SimConfig,
    mut observe: impl FnMut(&StepView),
) -> Result<(), ScenarioError> {
    simulate_until(model, config, scenario, sim, |v| {
        observe(v);
        std::ops::ControlFlow::Continue(())
    })
}

/// [`simulate_with`] whose observer can end the flight early (`ControlFlow::Break`: a crash, a
/// geofence breach), as a sweep does.
pub fn simulate_until(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    sim: &SimConfig,
    mut observe: impl FnMut(&StepView) -> std::ops::ControlFlow<()>,
) -> Result<(), ScenarioError> {
    scenario.check()?;
    for f in &scenario.failures {
        f.failure.check(model.rotor_count).map_err(|e| ScenarioError::Invalid {
            scenario: scenario.name.clone(),
            message: format!("failure at {} s: {e}", f.t_s),
        })?;
    }
    let mut model = model.clone();
    if let Some(limit) = scenario.rotor_limit_radps {
        model.rotor_max_radps = limit;
    }
    let mut cascade = Cascade::new(&model, config);
    let mut start = State::at_rest(scenario.start_p_n_m, scenario.start_yaw_rad, model.gear_height_m);
    if !start.on_ground {
        // An airborne start is a hover: the rotors already turn at hover speed.
        start.rotor_speed_radps[..model.rotor_count].fill(model.hover_speed_radps());
    }
    let mut vehicle = Simulation::new(&model, start, sim, scenario.dt_s);
    vehicle.schedule(&scenario.failures);
    let steps = (scenario.duration_s / scenario.dt_s).round() as usize;
    let mut command = [0.0; MAX_ROTORS];
    for k in 0..=steps {
        let t_s = k as f64 * scenario.dt_s;
        let path = scenario.path_at(t_s);
        if let Some(esc) = vehicle.readings().esc_radps {
            cascade.sense_rotors(&esc);
        }
        let estimate = vehicle.estimate();
        command = match &estimate {
            Some(est) => cascade.update(&path.setpoint(), est, scenario.dt_s),
            // The estimator has not initialised yet: rotors stay as they were commanded.
            None => command,
        };
        let reference = cascade.diagnostics().map_or(
            Reference {
                p_n_m: path.p_n_m,
                v_n_mps: path.v_n_mps,
                a_n_mps2: Vec3::zeros(),
                yaw_rad: path.yaw_rad,
                yaw_rate_radps: 0.0,
            },
            |d| d.reference,
        );
        let estimate = estimate.unwrap_or_else(|| Estimate::from_state(vehicle.state()));
        let flow = observe(&StepView {
            state: vehicle.state(),
            estimate: &estimate,
            reading: vehicle.legacy_reading(),
            sensors: vehicle.latest_readings(),
            path: &path,
            reference: &reference,
            command_radps: &command,
            vbat_v: vehicle.inputs().vbat_v,
            failed_rotors: cascade.failed_rotors(),
        });
        if k == steps || flow.is_break() {
            break;
        }
        vehicle.step(&command).map_err(|source| ScenarioError::Physics { scenario: scenario.name.clone(), source })?;
    }
    Ok(())
}

/// The numbers of one flight (what `summary.json` holds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub duration_s: f64,
    pub physics_dt_s: f64,
    pub rotor_limit_radps: f64,
    /// First time the altitude came within `altitude_tolerance_m` of the first setpoint's
    /// altitude, s (the paper: about 3 s for 3 m); `null` if never.
    pub time_to_altitude_s: Option<f64>,
    pub target_altitude_m: f64,
    pub altitude_tolerance_m: f64,
    /// Tracking errors count from this time on, s.
    pub error_window_start_s: f64,
    /// RMS of setpoint − flown position per NED axis over the error window, m.
    pub rmse_x_m: f64,
    pub rmse_y_m: f64,
    pub rmse_z_m: f64,
    /// RMS of the wrapped heading error over the error window, deg.
    pub rmse_yaw_deg: f64,
    /// Largest tilt of the body z axis from vertical, deg.
    pub peak_tilt_deg: f64,
    /// Largest actual rotor speed, rad/s.
    pub peak_rotor_speed_radps: f64,
    /// Largest commanded rotor speed, rad/s.
    pub peak_rotor_command_radps: f64,
}

/// A flown scenario: the log samples (docs/log-format.md) and the setpoint at each, and the numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub samples: Vec<Sample>,
    /// The scenario's setpoint at each sample's time.
    pub path: Vec<PathPoint>,
    pub summary: Summary,
}

/// Running sums for the summary.
struct Tally {
    rotor_count: usize,
    target_altitude_m: f64,
    tolerance_m: f64,
    time_to_altitude_s: Option<f64>,
    window_start_s: f64,
    count: usize,
    sq: [f64; 4],
    /// The smallest cosine of the tilt so far (the peak tilt is its arccosine: one acos per
    /// flight, not per step).
    lowest_cos_tilt: f64,
    peak_speed: f64,
    peak_command: f64,
}

impl Tally {
    fn new(scenario: &Scenario, rotor_count: usize) -> Self {
        Tally {
            rotor_count,
            target_altitude_m: scenario.waypoints.first().map_or(0.0, |w| -w.p_n_m.z),
            tolerance_m: 0.05,
            time_to_altitude_s: None,
            window_start_s: scenario.error_window_start_s,
            count: 0,
            sq: [0.0; 4],
            lowest_cos_tilt: 1.0,
            peak_speed: 0.0,
            peak_command: 0.0,
        }
    }

    fn add(&mut self, v: &StepView) {
        let s = v.state;
        if self.time_to_altitude_s.is_none() && (-s.p_n_m.z - self.target_altitude_m).abs() <= self.tolerance_m {
            self.time_to_altitude_s = Some(s.t_s);
        }
        if s.t_s >= self.window_start_s {
            let e = v.path.p_n_m - s.p_n_m;
            let e_yaw = wrap_pi(v.path.yaw_rad - yaw_rad(&s.q_nb));
            for (sq, e) in self.sq.iter_mut().zip([e.x, e.y, e.z, e_yaw]) {
                *sq += e * e;
            }
            self.count += 1;
        }
        self.lowest_cos_tilt = self.lowest_cos_tilt.min(cos_tilt(&s.q_nb));
        for i in 0..self.rotor_count {
            self.peak_speed = self.peak_speed.max(s.rotor_speed_radps[i]);
            self.peak_command = self.peak_command.max(v.command_radps[i]);
        }
    }

    fn summary(&self, scenario: &Scenario, rotor_limit_radps: f64) -> Summary {
        let rms = |sq: f64| if self.count == 0 { 0.0 } else { (sq / self.count as f64).sqrt() };
        Summary {
            scenario: scenario.name.clone(),
            duration_s: scenario.duration_s,
            physics_dt_s: scenario.dt_s,
            rotor_limit_radps,
            time_to_altitude_s: self.time_to_altitude_s,
            target_altitude_m: self.target_altitude_m,
            altitude_tolerance_m: self.tolerance_m,
            error_window_start_s: scenario.error_window_start_s,
            rmse_x_m: rms(self.sq[0]),
            rmse_y_m: rms(self.sq[1]),
            rmse_z_m: rms(self.sq[2]),
            rmse_yaw_deg: rms(self.sq[3]).to_degrees(),
            peak_tilt_deg: self.lowest_cos_tilt.acos().to_degrees(),
            peak_rotor_speed_radps: self.peak_speed,
            peak_rotor_command_radps: self.peak_command,
        }
    }
}

/// Flies `scenario` and returns its numbers only, recording no samples (the fast path: what a
/// sweep or a benchmark needs).
pub fn summarize(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    noise: SensorNoise,
    seed: u64,
) -> Result<Summary, ScenarioError> {
    let mut tally = Tally::new(scenario, model.rotor_count);
    simulate(model, config, scenario, noise, seed, |v| tally.add(v))?;
    Ok(tally.summary(scenario, scenario.rotor_limit_radps.unwrap_or(model.rotor_max_radps)))
}

/// Flies `scenario` and records samples at `log_rate_hz` (ideal sensors when `noise` is
/// the default, else the noisy readings the autopilot flew on).
pub fn fly(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    noise: SensorNoise,
    seed: u64,
    log_rate_hz: f64,
) -> Result<Flight, ScenarioError> {
    let sensors = if noise == SensorNoise::default() { SensorMode::Ideal } else { SensorMode::Readings(noise) };
    fly_with(model, config, scenario, &SimConfig::new(sensors, seed), log_rate_hz)
}

/// `fly` on the [`Simulation`] of `sim`. The log holds what the autopilot knew: the truth
/// (`Ideal`), the readings (`Readings`), or the estimate with the IMU and ESC readings
/// (`Estimated`, as a PX4 log's vehicle_local_position, vehicle_attitude and sensor_combined).
pub fn fly_with(
    model: &Model,
    config: &AutopilotConfig,
    scenario: &Scenario,
    sim: &SimConfig,
    log_rate_hz: f64,
) -> Result<Flight, ScenarioError> {
    if !(log_rate_hz.is_finite() && log_rate_hz > 0.0) {
        return Err(ScenarioError::Invalid {
            scenario: scenario.name.clone(),
            message: format!("log rate {log_rate_hz} Hz is not positive"),
        });
    }
    let every = ((1.0 / log_rate_hz) / scenario.dt_s).round().max(1.0) as usize;
    let noise = match sim.sensors {
        SensorMode::Readings(noise) => noise,
        _ => SensorNoise::default(),
    };
    let mut rotor_noise = Sensors::new(noise, sim.seed ^ 0x9e37_79b9_7f4a_7c15);
    let n = model.rotor_count;
    let mut tally = Tally::new(scenario, n);
    let (mut samples, mut path) = (Vec::new(), Vec::new());
    let mut k = 0usize;
    let mut logged_model = model.clone();
    if let Some(limit) = scenario.rotor_limit_radps {
        logged_model.rotor_max_radps = limit;
    }
    simulate_with(model, config, scenario, sim, |v| {
        tally.add(v);
        if k.is_multiple_of(every) {
            let command = &v.command_radps[..n];
            samples.push(match (sim.sensors, v.reading) {
                (SensorMode::Readings(_), Some(reading)) => {
                    let speeds = rotor_noise.rotor_speeds(&logged_model, v.state);
                    Sample::from_reading(reading, speeds, command, v.vbat_v)
                }
                (SensorMode::Estimated(_), _) => Sample::from_estimate(v.estimate, v.sensors, n, command, v.vbat_v),
                _ => Sample::ideal(&logged_model, v.state, command, v.vbat_v),
            });
            path.push(*v.path);
        }
        k += 1;
    })?;
    let summary = tally.summary(scenario, logged_model.rotor_max_radps);
    Ok(Flight { samples, path, summary })
}

/// The log rate of `octosim scenario`, Hz.
pub const LOG_RATE_HZ: f64 = 200.0;

/// What `octosim scenario` flies, with which model and gains, and where it writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub scenario: Scenario,
    pub model: Model,
    pub autopilot: AutopilotConfig,
    /// Sensors, seed and estimator of the flight.
    pub sim: SimConfig,
    /// Folder for `log.csv`, `summary.json` and (with the `plots` feature) the SVG figures.
    pub out: PathBuf,
}

/// What [`run`] flew and wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub flight: Flight,
    pub log: PathBuf,
    pub summary: PathBuf,
    /// File names of the figures in the output folder (none without the `plots` feature).
    pub figures: Vec<String>,
}

/// `octosim scenario`: flies the scenario on `config.sim`, writes `log.csv` (at
/// [`LOG_RATE_HZ`]), the figures and `summary.json`.
pub fn run(config: &Config) -> Result<Written, ScenarioError> {
    let output = |path: &std::path::Path, action: &'static str| {
        let file = path.display().to_string();
        move |e: std::io::Error| ScenarioError::Output { file, action, message: e.to_string() }
    };
    let flight = fly_with(&config.model, &config.autopilot, &config.scenario, &config.sim, LOG_RATE_HZ)?;
    let dir = &config.out;
    std::fs::create_dir_all(dir).map_err(output(dir, "create"))?;
    let log_path = dir.join("log.csv");
    let mut log = LogWriter::create(&log_path, config.model.rotor_count).map_err(output(&log_path, "create"))?;
    for sample in &flight.samples {
        log.write(sample).map_err(output(&log_path, "write"))?;
    }
    log.flush().map_err(output(&log_path, "write"))?;
    #[cfg(feature = "plots")]
    let figures = plots::write_all(dir, &flight)?;
    #[cfg(not(feature = "plots"))]
    let figures = Vec::new();
    let summary_path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&flight.summary).expect("the summary serialises");
    std::fs::write(&summary_path, format!("{json}\n")).map_err(output(&summary_path, "write"))?;
    Ok(Written { flight, log: log_path, summary: summary_path, figures })
}

#[cfg(test)]
mod tests;
