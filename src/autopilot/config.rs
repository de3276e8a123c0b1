//! The autopilot's gains and limits: a serde struct (the airframe's optional `[autopilot]` table, or
//! a gains file written by `octosim tune`), with defaults and validation. Every field is documented
//! in `airframes/README.md` under "[autopilot]".

use super::pid::PidGains;
use serde::{Deserialize, Serialize};

/// Gains and limits of the cascade.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    pub gains: Gains,
    pub limits: Limits,
}

/// The 18 gains of the paper's six PID loops (Section 4.1, Figure 4).
///
/// Position loops (NED axes): error in m, output a desired acceleration in m/s²; the derivative
/// acts on the velocity error. Attitude loops (roll, pitch, yaw): error in rad mapped to the body
/// axes, output a desired angular acceleration in rad/s² (times the inertia gives the torque, so
/// the same gains suit vehicles of different size); the derivative acts on the body-rate error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    pub x: PidGains,
    pub y: PidGains,
    pub z: PidGains,
    pub roll: PidGains,
    pub pitch: PidGains,
    pub yaw: PidGains,
}

impl Default for Gains {
    /// Hand-tuned: attitude ω_n ≈ 11 rad/s, ζ ≈ 0.8 (well below the 33 rad/s motor-lag corner);
    /// yaw ω_n ≈ 4 rad/s (the reaction torque gives little yaw authority); position ω_n ≈ 2 rad/s,
    /// ζ ≈ 1, five times slower than attitude, so the loops stay separated.
    fn default() -> Self {
        Gains {
            x: PidGains::new(4.0, 2.0, 4.0),
            y: PidGains::new(4.0, 2.0, 4.0),
            z: PidGains::new(6.0, 2.0, 5.0),
            roll: PidGains::new(120.0, 30.0, 18.0),
            pitch: PidGains::new(120.0, 30.0, 18.0),
            yaw: PidGains::new(16.0, 2.0, 8.0),
        }
    }
}

impl Gains {
    /// The six loops in the order x, y, z, roll, pitch, yaw.
    pub fn loops(&self) -> [PidGains; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }

    pub fn from_loops(loops: [PidGains; 6]) -> Self {
        Gains { x: loops[0], y: loops[1], z: loops[2], roll: loops[3], pitch: loops[4], yaw: loops[5] }
    }

    /// The loops' names as in the file.
    pub const NAMES: [&'static str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
}

/// Flight envelope and reference shaping. Defaults after PX4's multicopter parameters (named in
/// each field's doc) where one exists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Largest tilt of the thrust axis from vertical, deg (MPC_TILTMAX_AIR = 45).
    pub max_tilt_deg: f64,
    /// Largest horizontal speed of the reference, m/s (MPC_XY_VEL_MAX = 12).
    pub max_speed_xy_mps: f64,
    /// Largest climb speed, m/s (MPC_Z_VEL_MAX_UP = 3).
    pub max_climb_mps: f64,
    /// Largest descent speed, m/s (MPC_Z_VEL_MAX_DN = 1.5).
    pub max_descent_mps: f64,
    /// Largest yaw rate of the reference, deg/s (MC_YAWRATE_MAX = 200).
    pub max_yaw_rate_degps: f64,
    /// Largest horizontal acceleration of the reference, m/s² (MPC_ACC_HOR = 3, auto modes).
    pub max_accel_xy_mps2: f64,
    /// Largest upward acceleration of the reference, m/s² (MPC_ACC_UP_MAX = 4).
    pub max_accel_up_mps2: f64,
    /// Largest downward acceleration of the reference, m/s² (MPC_ACC_DOWN_MAX = 3).
    pub max_accel_down_mps2: f64,
    /// Rate at which the position reference closes on a held setpoint, 1/s (the reference speed
    /// is this times the remaining distance, within the speed and braking limits).
    pub approach_gain_per_s: f64,
    /// Rate at which the yaw reference closes on a yaw setpoint, 1/s (within the yaw-rate limit).
    pub yaw_approach_gain_per_s: f64,
    /// Largest distance the position reference may run ahead of the vehicle, m (a leash: a vehicle
    /// that cannot keep up does not accumulate an ever larger error).
    pub max_position_error_m: f64,
    /// Largest yaw error the yaw reference may run ahead of the vehicle, deg.
    pub max_yaw_error_deg: f64,
    /// Smallest collective thrust as a fraction of the largest, so attitude control keeps
    /// authority while descending (MPC_THR_MIN = 0.12).
    pub min_thrust_fraction: f64,
    /// Bound on each position integrator's contribution, m/s².
    pub position_integral_limit_mps2: f64,
    /// Bound on each attitude integrator's contribution, rad/s².
    pub attitude_integral_limit_radps2: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_tilt_deg: 45.0,
            max_speed_xy_mps: 12.0,
            max_climb_mps: 3.0,
            max_descent_mps: 1.5,
            max_yaw_rate_degps: 200.0,
            max_accel_xy_mps2: 3.0,
            max_accel_up_mps2: 4.0,
            max_accel_down_mps2: 3.0,
            approach_gain_per_s: 2.0,
            yaw_approach_gain_per_s: 3.0,
            max_position_error_m: 2.0,
            max_yaw_error_deg: 10.0,
            min_thrust_fraction: 0.1,
            position_integral_limit_mps2: 3.0,
            attitude_integral_limit_radps2: 20.0,
        }
    }
}

/// A field that fails validation: its dotted path below `[autopilot]` and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigViolation {
    /// The table below `autopilot`, e.g. `gains.roll` or `limits`.
    pub table: String,
    pub key: String,
    pub message: String,
}

/// A gains file or `[autopilot]` table that is not valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {field}: {message}")]
pub struct ConfigError {
    pub file: String,
    pub line: usize,
    pub field: String,
    pub message: String,
}

impl AutopilotConfig {
    /// Every field that is out of range. Gains must be finite and ≥ 0 (a negative gain inverts a
    /// loop); limits must be finite and > 0, the tilt below 90° and the thrust fraction below 1.
    pub fn violations(&self) -> Vec<ConfigViolation> {
        let mut out = Vec::new();
        for (name, gains) in Gains::NAMES.iter().zip(self.gains.loops()) {
            for (key, value) in [("kp", gains.kp), ("ki", gains.ki), ("kd", gains.kd)] {
                if !(value.is_finite() && value >= 0.0) {
                    out.push(ConfigViolation {
                        table: format!("gains.{name}"),
                        key: key.into(),
                        message: format!("must be finite and >= 0, got {value}"),
                    });
                }
            }
        }
        let l = &self.limits;
        let positive = [
            ("max_speed_xy_mps", l.max_speed_xy_mps),
            ("max_climb_mps", l.max_climb_mps),
            ("max_descent_mps", l.max_descent_mps),
            ("max_yaw_rate_degps", l.max_yaw_rate_degps),
            ("max_accel_xy_mps2", l.max_accel_xy_mps2),
            ("max_accel_up_mps2", l.max_accel_up_mps2),
            ("max_accel_down_mps2", l.max_accel_down_mps2),
            ("approach_gain_per_s", l.approach_gain_per_s),
            ("yaw_approach_gain_per_s", l.yaw_approach_gain_per_s),
            ("max_position_error_m", l.max_position_error_m),
            ("max_yaw_error_deg", l.max_yaw_error_deg),
            ("position_integral_limit_mps2", l.position_integral_limit_mps2),
            ("attitude_integral_limit_radps2", l.attitude_integral_limit_radps2),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                out.push(ConfigViolation {
                    table: "limits".into(),
                    key: key.into(),
                    message: format!("must be finite and > 0, got {value}"),
                });
            }
        }
        if !(l.max_tilt_deg > 0.0 && l.max_tilt_deg < 90.0) {
            out.push(ConfigViolation {
                table: "limits".into(),
                key: "max_tilt_deg".into(),
                message: format!("must be in (0, 90), got {}", l.max_tilt_deg),
            });
        }
        if !(l.min_thrust_fraction >= 0.0 && l.min_thrust_fraction < 1.0) {
            out.push(ConfigViolation {
                table: "limits".into(),
                key: "min_thrust_fraction".into(),
                message: format!("must be in [0, 1), got {}", l.min_thrust_fraction),
            });
        }
        out
    }

    /// Parses and validates a gains file (the TOML `octosim tune` writes: `[gains.x]` … and an
    /// optional `[limits]`); `file` names the source in errors.
    pub fn from_toml_str(source: &str, file: &str) -> Result<Self, ConfigError> {
        let config: AutopilotConfig = toml::from_str(source).map_err(|e| ConfigError {
            file: file.into(),
            line: e.span().map(|s| source[..s.start.min(source.len())].matches('\n').count() + 1).unwrap_or(0),
            field: "file".into(),
            message: e.message().trim().to_string(),
        })?;
        if let Some(v) = config.violations().into_iter().next() {
            let header = format!("[{}]", v.table);
            let line = source
                .lines()
                .position(|l| l.trim() == header)
                .map(|h| {
                    source
                        .lines()
                        .enumerate()
                        .skip(h + 1)
                        .take_while(|(_, l)| !l.trim_start().starts_with('['))
                        .find(|(_, l)| l.split('=').next().map(str::trim) == Some(v.key.as_str()))
                        .map_or(h + 1, |(n, _)| n + 1)
                })
                .unwrap_or(1);
            return Err(ConfigError {
                file: file.into(),
                line,
                field: format!("{}.{}", v.table, v.key),
                message: v.message,
            });
        }
        Ok(config)
    }

    /// The file text of this config (what `octosim tune` writes).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let config = AutopilotConfig::default();
        assert!(config.violations().is_empty());
        let text = config.to_toml_string();
        assert_eq!(AutopilotConfig::from_toml_str(&text, "gains.toml").unwrap(), config);
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let config = AutopilotConfig::from_toml_str("[gains.roll]\nkp = 50.0\nki = 1.0\nkd = 5.0\n", "g.toml").unwrap();
        assert_eq!(config.gains.roll, PidGains::new(50.0, 1.0, 5.0));
        assert_eq!(config.gains.pitch, Gains::default().pitch);
        assert_eq!(config.limits, Limits::default());
    }

    #[test]
    fn negative_gain_names_line_and_field() {
        let source = "[gains.z]\nkp = 1.0\nki = -2.0\nkd = 1.0\n";
        let err = AutopilotConfig::from_toml_str(source, "g.toml").unwrap_err();
        assert_eq!((err.line, err.field.as_str()), (3, "gains.z.ki"), "{err}");
    }

    #[test]
    fn unknown_field_is_an_error_with_its_line() {
        let err = AutopilotConfig::from_toml_str("[limits]\nmax_tilt = 30.0\n", "g.toml").unwrap_err();
        assert_eq!(err.line, 2, "{err}");
        assert!(err.message.contains("max_tilt"), "{err}");
    }
}

#[cfg(test)]
mod airframe_table_tests {
    use super::*;
    use crate::airframe::{Airframe, FALCON_V5_TOML};

    #[test]
    fn airframe_without_autopilot_table_gets_defaults() {
        assert_eq!(Airframe::falcon_v5().autopilot, AutopilotConfig::default());
    }

    #[test]
    fn airframe_autopilot_table_is_read_and_validated() {
        let source = format!("{FALCON_V5_TOML}\n[autopilot.gains]\nroll = {{ kp = 80.0, ki = 10.0, kd = 12.0 }}\n\n[autopilot.limits]\nmax_tilt_deg = 30.0\n");
        let airframe = Airframe::from_toml_str(&source, "a.toml").unwrap();
        assert_eq!(airframe.autopilot.gains.roll, PidGains::new(80.0, 10.0, 12.0));
        assert_eq!(airframe.autopilot.limits.max_tilt_deg, 30.0);
        assert_eq!(airframe.autopilot.gains.yaw, Gains::default().yaw);

        let bad = source.replace("max_tilt_deg = 30.0", "max_tilt_deg = 95.0");
        let err = Airframe::from_toml_str(&bad, "a.toml").unwrap_err();
        assert_eq!(err.field, "autopilot.limits.max_tilt_deg", "{err}");
        assert_eq!(err.line, bad.lines().position(|l| l.starts_with("max_tilt_deg")).unwrap() + 1, "{err}");

        let bad = source.replace("ki = 10.0", "ki = -1.0");
        let err = Airframe::from_toml_str(&bad, "a.toml").unwrap_err();
        assert_eq!(err.field, "autopilot.gains.roll.ki", "{err}");
        assert_eq!(err.line, bad.lines().position(|l| l.starts_with("roll =")).unwrap() + 1, "{err}");
    }
}

#[cfg(test)]
mod readme_tests {
    use super::*;

    /// The `[autopilot]` section of airframes/README.md states the defaults the code has.
    #[test]
    fn airframes_readme_states_the_defaults() {
        let readme = include_str!("../../airframes/README.md");
        let section = &readme[readme.find("## `[autopilot]`").expect("the [autopilot] section")..];
        let row = |key: &str| -> Vec<String> {
            let line = section
                .lines()
                .find(|l| l.starts_with(&format!("| {key} |")))
                .unwrap_or_else(|| panic!("no row for {key}"));
            line.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect()
        };
        let limits = toml::Value::try_from(Limits::default()).unwrap();
        for (key, value) in limits.as_table().unwrap() {
            let cells = row(&format!("`{key}`"));
            let documented: f64 = cells.last().unwrap().parse().unwrap();
            assert_eq!(documented, value.as_float().unwrap(), "limits.{key}");
        }
        let g = Gains::default();
        for (keys, gains) in [("`x`, `y`", g.x), ("`z`", g.z), ("`roll`, `pitch`", g.roll), ("`yaw`", g.yaw)] {
            let cells = row(keys);
            let documented: Vec<f64> = cells.last().unwrap().split(',').map(|v| v.trim().parse().unwrap()).collect();
            assert_eq!(documented, gains.to_array().to_vec(), "gains {keys}");
        }
        assert_eq!((g.x, g.roll), (g.y, g.pitch), "the README states them as one row each");
    }
}
