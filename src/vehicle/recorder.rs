//! The vehicle's flight log (`--log FILE`): the flight-log CSV, or a PX4 ULog when the file name
//! ends in `.ulg` (docs/log-format.md), one frame per 1 ms step.

use super::commander::{Commander, Target};
use super::params::Params;
use super::Config;
use crate::autopilot::YawSetpoint;
use crate::flightlog::ulog::write::{self, Frame, ParamValue, Rates, SetpointNed, Setup, Status, UlogWriter};
use crate::flightlog::{LogWriter, Sample};
use crate::link::codec::ParamType;
use crate::link::FlightMode;
use crate::math::Vec3;
use crate::physics::Model;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The open log.
pub(crate) enum Recorder {
    Csv(Box<LogWriter<BufWriter<File>>>),
    /// With the parameter values last logged (a change in flight is logged as one).
    Ulog(Box<UlogWriter<BufWriter<File>>>, Vec<f64>),
}

/// PX4's `vehicle_status.nav_state` of a flight mode.
pub fn nav_state(mode: FlightMode) -> u8 {
    match mode {
        FlightMode::Altitude => 1,
        FlightMode::Position => 2,
        FlightMode::Mission => 3,
        FlightMode::Hold => 4,
        FlightMode::Return => 5,
        FlightMode::Offboard => 14,
        FlightMode::Takeoff => 17,
        FlightMode::Land => 18,
        FlightMode::FollowTarget => 19,
    }
}

/// A parameter value as ULog stores it.
fn ulog_value(kind: ParamType, value: f64) -> ParamValue {
    match kind {
        ParamType::Int32 => ParamValue::Int(value as i32),
        ParamType::Real32 => ParamValue::Float(value as f32),
    }
}

/// The vehicle's parameters as ULog stores them.
fn ulog_params(params: &Params) -> Vec<(String, ParamValue)> {
    params.iter().map(|(def, value)| (def.name.to_string(), ulog_value(def.kind, value))).collect()
}

impl Recorder {
    /// Creates (truncates) `path`: a ULog with the vehicle's identity and parameters when it ends
    /// in `.ulg`, else the CSV.
    pub fn create(path: &Path, model: &Model, config: &Config, params: &Params) -> std::io::Result<Self> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ulg")) {
            let sysid = config.sysid;
            let setup = Setup {
                info: Setup::octosim_info(&config.airframe.name, sysid),
                params: ulog_params(params),
                rotor_count: model.rotor_count,
                rotor_max_radps: model.rotor_max_radps,
                ref_lat_deg: config.home.lat_deg,
                ref_lon_deg: config.home.lon_deg,
                ref_alt_m: config.home.alt_amsl_m,
                mav_type: write::mav_type(model.rotor_count),
                system_id: sysid,
                rates: Rates::default(),
            };
            let out = BufWriter::with_capacity(1 << 16, File::create(path)?);
            let values = params.iter().map(|(_, v)| v).collect();
            Ok(Recorder::Ulog(Box::new(UlogWriter::new(out, &setup)?), values))
        } else {
            Ok(Recorder::Csv(Box::new(LogWriter::create(path, model.rotor_count)?)))
        }
    }

    /// Logs one step; `battery_remaining` (0..1) is what the battery monitor reports.
    pub fn record(
        &mut self,
        sample: &Sample,
        commander: &Commander,
        target: &Target,
        battery_remaining: f64,
    ) -> std::io::Result<()> {
        match self {
            Recorder::Csv(csv) => csv.write(sample),
            Recorder::Ulog(ulog, _) => {
                let setpoint = match *target {
                    Target::Fly { p_n_m, v_n_mps, yaw } => Some(SetpointNed {
                        p_n_m: p_n_m.unwrap_or(Vec3::repeat(f64::NAN)),
                        v_n_mps: v_n_mps.unwrap_or(Vec3::repeat(f64::NAN)),
                        yaw_rad: match yaw {
                            YawSetpoint::Angle(a) => a,
                            YawSetpoint::Rate(_) => f64::NAN,
                        },
                    }),
                    Target::Off | Target::Idle | Target::Altitude(_) | Target::Attitude { .. } => None,
                };
                let status =
                    Status { armed: commander.armed(), nav_state: nav_state(commander.mode()), battery_remaining };
                ulog.write(&Frame { sample, status, setpoint })
            }
        }
    }

    /// Logs the parameters that changed since they were last logged (ULog; the CSV has none).
    pub fn params_changed(&mut self, params: &Params) -> std::io::Result<()> {
        let Recorder::Ulog(ulog, logged) = self else { return Ok(()) };
        for ((def, value), last) in params.iter().zip(logged.iter_mut()) {
            if value != *last {
                *last = value;
                ulog.param_changed(def.name, ulog_value(def.kind, value))?;
            }
        }
        Ok(())
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Recorder::Csv(csv) => csv.flush(),
            Recorder::Ulog(ulog, _) => ulog.flush(),
        }
    }
}
