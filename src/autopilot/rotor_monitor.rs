//! Rotor-failure detection from what the autopilot senses: each ESC reports its rotor's speed, and
//! the monitor compares it with the speed the command should give through the motor model (the
//! airframe's first-order lag). A rotor whose measured speed stays off the expected one for
//! `detect_s` is failed; one that follows its command again for `recover_s` is healthy again.
//!
//! This is PX4's actuator failure detector (FD_ACT_EN; a motor is checked only above the throttle
//! FD_ACT_MOT_THR, and the fault must last FD_ACT_MOT_TOUT) with the ESC's speed report in place of
//! its current: PX4 compares the current an ESC draws with its throttle, the simulated ESCs
//! report speed, which tells the same story (a motor that is not turning draws nothing). What the
//! allocation does with a failed rotor is the cascade's [`FailureMode`](super::cascade::FailureMode)
//! (PX4's CA_FAILURE_MODE).

use crate::physics::{Model, MAX_ROTORS};

/// The detector's settings (PX4's FD_ACT_* parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailureDetection {
    /// FD_ACT_EN: the detector runs; off, no rotor is ever found failed.
    pub enabled: bool,
    /// FD_ACT_MOT_TOUT (there in ms): how long a mismatch must last to call a rotor failed, s.
    pub detect_s: f64,
    /// FD_ACT_MOT_THR: a rotor is checked only while its expected speed is above this fraction of
    /// the maximum (an idling rotor says little).
    pub min_throttle: f64,
}

impl Default for FailureDetection {
    /// PX4's defaults: on, 100 ms, 0.2.
    fn default() -> Self {
        FailureDetection { enabled: true, detect_s: 0.1, min_throttle: 0.2 }
    }
}
/// How long a failed rotor must follow its command again to be healthy, s.
const RECOVER_S: f64 = 1.0;
/// Time constant of the filter on the measured speeds used for a failed rotor's thrust, s.
const MEASURED_FILTER_S: f64 = 0.02;

/// What one rotor is doing as far as the autopilot can tell.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Watch {
    /// The speed the commands should have given, rad/s.
    expected_radps: f64,
    /// The last ESC reading, low-passed, rad/s.
    measured_radps: f64,
    have_measurement: bool,
    mismatch_s: f64,
    match_s: f64,
    failed: bool,
    /// The command a failed rotor keeps receiving (what it was sent when it failed), rad/s.
    held_command_radps: f64,
}

/// The rotor monitor of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorMonitor {
    rotor_count: usize,
    /// Motor time constant, s (0: the rotor follows instantly).
    tau_s: f64,
    /// The motor lag's response over one control step, 1 − e^(−dt/τ), with the dt (s) it is for:
    /// the step rarely changes, so the exponential is taken when it does.
    lag_step: (f64, f64),
    min_radps: f64,
    max_radps: f64,
    watches: [Watch; MAX_ROTORS],
    last_measurement_s: Option<f64>,
    t_s: f64,
    /// Commands were given since the last measurement (else the loop was not running and the
    /// expected speeds are stale).
    commanded_since_measurement: bool,
    detection: FailureDetection,
}

impl RotorMonitor {
    pub fn new(model: &Model) -> Self {
        RotorMonitor {
            rotor_count: model.rotor_count,
            tau_s: if model.effects.motor_lag { model.motor_time_constant_s } else { 0.0 },
            lag_step: (f64::NAN, 1.0),
            min_radps: model.rotor_min_radps,
            max_radps: model.rotor_max_radps,
            watches: [Watch::default(); MAX_ROTORS],
            last_measurement_s: None,
            t_s: 0.0,
            commanded_since_measurement: false,
            detection: FailureDetection::default(),
        }
    }

    /// New detector settings; switched off, every failure found so far is forgotten.
    pub fn set_detection(&mut self, detection: FailureDetection) {
        if !detection.enabled {
            for w in &mut self.watches {
                w.failed = false;
                w.mismatch_s = 0.0;
            }
        }
        self.detection = detection;
    }

    pub fn detection(&self) -> FailureDetection {
        self.detection
    }

    /// Advances the expected speeds by `dt_s` after `command_radps` was sent.
    pub fn commanded(&mut self, command_radps: &[f64; MAX_ROTORS], dt_s: f64) {
        self.t_s += dt_s;
        self.commanded_since_measurement = true;
        if self.lag_step.0 != dt_s {
            self.lag_step = (dt_s, if self.tau_s > 0.0 { 1.0 - (-dt_s / self.tau_s).exp() } else { 1.0 });
        }
        let alpha = self.lag_step.1;
        for (w, &cmd) in self.watches.iter_mut().zip(command_radps).take(self.rotor_count) {
            let target = cmd.clamp(self.min_radps, self.max_radps);
            w.expected_radps += (target - w.expected_radps) * alpha;
        }
    }

    /// One ESC telemetry sample. Returns true when the set of failed rotors changed.
    pub fn measured(&mut self, measured_radps: &[f64; MAX_ROTORS], last_command_radps: &[f64; MAX_ROTORS]) -> bool {
        if !self.detection.enabled {
            return false;
        }
        if !std::mem::take(&mut self.commanded_since_measurement) {
            // The control loop was not running: start over from what the ESCs say.
            self.resync(measured_radps);
            return false;
        }
        let dt = self.last_measurement_s.map_or(0.0, |last| (self.t_s - last).max(0.0));
        self.last_measurement_s = Some(self.t_s);
        let alpha = if dt > 0.0 { 1.0 - (-dt / MEASURED_FILTER_S).exp() } else { 1.0 };
        let tolerance_floor = 0.05 * self.max_radps;
        let mut changed = false;
        for (i, w) in self.watches.iter_mut().enumerate().take(self.rotor_count) {
            let m = measured_radps[i];
            if !m.is_finite() {
                continue;
            }
            w.measured_radps = if w.have_measurement { w.measured_radps + (m - w.measured_radps) * alpha } else { m };
            w.have_measurement = true;
            let off = (m - w.expected_radps).abs() > (0.2 * w.expected_radps).max(tolerance_floor);
            let checked = w.expected_radps >= self.detection.min_throttle * self.max_radps;
            if off && (checked || w.failed) {
                w.mismatch_s += dt;
                w.match_s = 0.0;
            } else {
                w.match_s += dt;
                w.mismatch_s = 0.0;
            }
            if !w.failed && w.mismatch_s >= self.detection.detect_s {
                w.failed = true;
                w.held_command_radps = last_command_radps[i];
                changed = true;
            } else if w.failed && w.match_s >= RECOVER_S {
                w.failed = false;
                changed = true;
            }
        }
        changed
    }

    /// Bit i set: rotor i + 1 is failed.
    pub fn failed_mask(&self) -> u16 {
        self.watches
            .iter()
            .take(self.rotor_count)
            .enumerate()
            .fold(0, |m, (i, w)| if w.failed { m | 1 << i } else { m })
    }

    pub fn is_failed(&self, index: usize) -> bool {
        self.watches.get(index).is_some_and(|w| w.failed)
    }

    /// The command rotor `index` keeps receiving while failed.
    pub fn held_command_radps(&self, index: usize) -> f64 {
        self.watches[index].held_command_radps
    }

    /// The measured (filtered) speed of rotor `index`, rad/s.
    pub fn measured_radps(&self, index: usize) -> f64 {
        self.watches[index].measured_radps
    }

    /// Starts the expected speeds over from the measured ones (when the control loop takes over
    /// again); the failures found so far stay.
    pub fn resync(&mut self, measured_radps: &[f64; MAX_ROTORS]) {
        for (w, &m) in self.watches.iter_mut().zip(measured_radps).take(self.rotor_count) {
            if m.is_finite() {
                w.expected_radps = m;
                w.measured_radps = m;
                w.have_measurement = true;
            }
            w.mismatch_s = 0.0;
            w.match_s = 0.0;
        }
        self.last_measurement_s = Some(self.t_s);
    }

    /// The last measured speeds (filtered), rad/s.
    pub fn measured_all(&self) -> [f64; MAX_ROTORS] {
        std::array::from_fn(|i| self.watches[i].measured_radps)
    }

    /// Forgets every failure.
    pub fn clear(&mut self) {
        self.watches = [Watch::default(); MAX_ROTORS];
        self.last_measurement_s = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::Airframe;

    /// Runs the monitor against a first-order rotor that follows `effective(cmd)`, ESC at 100 Hz.
    fn watch(effective: impl Fn(usize, f64, f64) -> f64, seconds: f64) -> (RotorMonitor, Vec<(f64, u16)>) {
        let model = Airframe::falcon_v5().model();
        let mut monitor = RotorMonitor::new(&model);
        let mut speed = [0.0; MAX_ROTORS];
        let mut history = Vec::new();
        let dt = 1e-3;
        for k in 0..(seconds / dt) as usize {
            let t = k as f64 * dt;
            let cmd = [550.0 + 30.0 * (3.0 * t).sin(); MAX_ROTORS];
            for i in 0..8 {
                let target = effective(i, t, cmd[i]);
                speed[i] += (target - speed[i]) * (1.0 - (-dt / model.motor_time_constant_s).exp());
            }
            monitor.commanded(&cmd, dt);
            if k % 10 == 0 && monitor.measured(&speed, &cmd) {
                history.push((t, monitor.failed_mask()));
            }
        }
        (monitor, history)
    }

    #[test]
    fn healthy_rotors_following_their_commands_are_never_flagged() {
        let (monitor, history) = watch(|_, _, cmd| cmd, 10.0);
        assert_eq!(monitor.failed_mask(), 0);
        assert!(history.is_empty());
    }

    #[test]
    fn an_off_rotor_is_found_within_two_tenths_of_a_second_and_a_healed_one_comes_back() {
        let (monitor, history) = watch(|i, t, cmd| if i == 4 && (2.0..5.0).contains(&t) { 0.0 } else { cmd }, 8.0);
        assert_eq!(monitor.failed_mask(), 0, "healed at 5 s");
        assert_eq!(history[0].1, 1 << 4);
        assert!(history[0].0 > 2.0 && history[0].0 < 2.2, "{history:?}");
        assert!(history[1].0 > 6.0 && history[1].0 < 6.3, "{history:?}");
    }

    #[test]
    fn switched_off_or_below_its_throttle_threshold_the_detector_finds_nothing() {
        let model = Airframe::falcon_v5().model();
        for detection in [
            FailureDetection { enabled: false, ..FailureDetection::default() },
            // 550 rad/s is below 0.9 of the maximum.
            FailureDetection { min_throttle: 0.9, ..FailureDetection::default() },
        ] {
            let mut monitor = RotorMonitor::new(&model);
            monitor.set_detection(detection);
            let cmd = [550.0; MAX_ROTORS];
            let mut speed = cmd;
            speed[2] = 0.0;
            for k in 0..2000 {
                monitor.commanded(&cmd, 1e-3);
                if k % 10 == 0 {
                    monitor.measured(&speed, &cmd);
                }
            }
            assert_eq!(monitor.failed_mask(), 0, "{detection:?}");
        }
    }

    #[test]
    fn the_detection_time_is_fd_act_mot_tout() {
        let model = Airframe::falcon_v5().model();
        for detect_s in [0.05, 0.5] {
            let mut monitor = RotorMonitor::new(&model);
            monitor.set_detection(FailureDetection { detect_s, ..FailureDetection::default() });
            let cmd = [550.0; MAX_ROTORS];
            let mut speed = [0.0; MAX_ROTORS];
            let mut found = None;
            for k in 0..3000 {
                let t = k as f64 * 1e-3;
                for (i, s) in speed.iter_mut().enumerate().take(8) {
                    let target = if i == 6 && t >= 1.0 { 0.0 } else { cmd[i] };
                    *s += (target - *s) * (1.0 - (-1e-3 / model.motor_time_constant_s).exp());
                }
                monitor.commanded(&cmd, 1e-3);
                if k % 10 == 0 && monitor.measured(&speed, &cmd) && found.is_none() {
                    found = Some(t - 1.0);
                }
            }
            let found = found.expect("found");
            assert!(found > detect_s && found < detect_s + 0.1, "{detect_s}: {found}");
        }
    }

    #[test]
    fn stuck_and_slow_rotors_are_found() {
        let (monitor, _) = watch(
            |i, t, cmd| match i {
                1 if t > 1.0 => 300.0,
                6 if t > 1.0 => cmd * std::f64::consts::FRAC_1_SQRT_2,
                _ => cmd,
            },
            3.0,
        );
        assert_eq!(monitor.failed_mask(), (1 << 1) | (1 << 6));
        assert!((monitor.measured_radps(1) - 300.0).abs() < 5.0);
    }
}
