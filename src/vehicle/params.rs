//! The parameter table: PX4-named parameters the clients read, plus the autopilot's gains and
//! limits. PX4 identity: only INT32 and REAL32, INT32 sent bytewise in the float field.

use std::collections::HashMap;

/// MAV_PARAM_TYPE of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Int32,
    Real32,
}

impl Kind {
    /// MAV_PARAM_TYPE number.
    pub fn mav_type(self) -> u8 {
        match self {
            Kind::Int32 => 6,
            Kind::Real32 => 9,
        }
    }
}

/// One parameter: name (≤ 16 chars), type, value and its admissible range.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    pub kind: Kind,
    pub value: f64,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    /// Unit and meaning, for `docs/vehicle.md`.
    pub doc: &'static str,
}

impl Param {
    pub fn real(name: &str, default: f64, min: f64, max: f64, doc: &'static str) -> Self {
        Param { name: name.into(), kind: Kind::Real32, value: default, default, min, max, doc }
    }
    pub fn int(name: &str, default: i32, min: i32, max: i32, doc: &'static str) -> Self {
        Param {
            name: name.into(),
            kind: Kind::Int32,
            value: default.into(),
            default: default.into(),
            min: min.into(),
            max: max.into(),
            doc,
        }
    }

    /// The value as it goes on the wire (bytewise for INT32).
    pub fn wire_value(&self) -> f32 {
        match self.kind {
            Kind::Int32 => f32::from_bits(self.value as i32 as u32),
            Kind::Real32 => self.value as f32,
        }
    }
}

/// Why a PARAM_SET was refused (the old value is echoed, a STATUSTEXT says this).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter {0} does not exist")]
    Unknown(String),
    #[error("parameter {name}: {value} is not a finite number")]
    NotFinite { name: String, value: f64 },
    #[error("parameter {name}: {value} is outside [{min}, {max}]")]
    OutOfRange { name: String, value: f64, min: f64, max: f64 },
}

/// The table; indices never change after construction (clients cache them).
#[derive(Debug, Clone)]
pub struct Params {
    list: Vec<Param>,
    index: HashMap<String, usize>,
}

impl Params {
    pub fn new(list: Vec<Param>) -> Self {
        let index = list.iter().enumerate().map(|(i, p)| (p.name.clone(), i)).collect();
        Params { list, index }
    }

    /// The PX4-named parameters; `sysid` is reported as MAV_SYS_ID.
    pub fn px4(sysid: u8) -> Vec<Param> {
        vec![
            Param::real(
                "MIS_TAKEOFF_ALT",
                2.5,
                0.0,
                80.0,
                "m above home: takeoff altitude when NAV_TAKEOFF gives none",
            ),
            Param::real("MPC_TKO_SPEED", 1.5, 0.5, 5.0, "m/s: climb speed of takeoff"),
            Param::real("MPC_LAND_SPEED", 0.7, 0.2, 3.0, "m/s: descent speed of land"),
            Param::real("MPC_XY_CRUISE", 5.0, 0.5, 20.0, "m/s: horizontal speed of missions, go-to and return"),
            Param::real("MPC_XY_VEL_MAX", 12.0, 0.5, 20.0, "m/s: limit of any horizontal velocity setpoint"),
            Param::real("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s: limit of climb setpoints"),
            Param::real("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s: limit of descent setpoints"),
            Param::real("NAV_ACC_RAD", 2.0, 0.05, 200.0, "m: waypoint acceptance radius when the item gives none"),
            Param::real("RTL_RETURN_ALT", 60.0, 0.0, 150.0, "m above home: return altitude"),
            Param::real("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s: offboard setpoint timeout"),
            Param::int("COM_OBL_RC_ACT", 5, 0, 7, "offboard loss action: 3 Return, 4 Land, otherwise Hold (no RC)"),
            Param::real("COM_DISARM_LAND", 2.0, -1.0, 20.0, "s: auto-disarm after landing (<= 0: off)"),
            Param::real("COM_DISARM_PRFLT", 10.0, -1.0, 20.0, "s: auto-disarm when armed but no takeoff (<= 0: off)"),
            Param::int("COM_DL_LOSS_T", 10, 5, 300, "s: ground-station heartbeat timeout"),
            Param::int("NAV_DLL_ACT", 0, 0, 6, "GCS lost action: 0 off, 1 Hold, 2 Return, 3 Land"),
            Param::int("NAV_RCL_ACT", 2, 0, 6, "RC lost action (no RC in SITL; reported for clients)"),
            Param::int("COM_RC_IN_MODE", 4, 0, 4, "4: no RC input (SITL)"),
            Param::int("COM_ARM_WO_GPS", 1, 0, 2, "reported for clients"),
            Param::int("MAV_SYS_ID", sysid.into(), 1, 255, "system id (read at start; --sysid)"),
            Param::int("MAV_COMP_ID", 1, 1, 255, "component id of the autopilot"),
            Param::int("SYS_AUTOSTART", 12001, 0, 9_999_999, "airframe id (PX4 octo coaxial)"),
            Param::int("SYS_HITL", 0, 0, 2, "reported for clients"),
            Param::int("CAL_ACC0_ID", 1_310_988, 0, i32::MAX, "simulated accelerometer id (non-zero = calibrated)"),
            Param::int("CAL_GYRO0_ID", 1_310_988, 0, i32::MAX, "simulated gyro id (non-zero = calibrated)"),
            Param::int("CAL_MAG0_ID", 197_388, 0, i32::MAX, "simulated magnetometer id (non-zero = calibrated)"),
            Param::int("BAT1_N_CELLS", 4, 1, 16, "cells of the simulated battery"),
            Param::int("BAT1_SOURCE", 0, 0, 2, "reported for clients"),
        ]
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }
    pub fn all(&self) -> &[Param] {
        &self.list
    }
    pub fn by_index(&self, i: usize) -> Option<&Param> {
        self.list.get(i)
    }
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }
    pub fn by_name(&self, name: &str) -> Option<&Param> {
        self.index_of(name).map(|i| &self.list[i])
    }

    /// The value of a parameter the vehicle defines (a missing name is a programming error and
    /// yields NaN, which every caller treats as "not set").
    pub fn get(&self, name: &str) -> f64 {
        self.by_name(name).map_or(f64::NAN, |p| p.value)
    }

    /// Sets a parameter from a PARAM_SET value and type; returns the index.
    pub fn set_from_wire(&mut self, name: &str, value: f32, param_type: u8) -> Result<usize, ParamError> {
        let i = self.index_of(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let value = match (self.list[i].kind, param_type) {
            // INT32 values travel bytewise in the float (PX4); other integer types as a C cast.
            (Kind::Int32, 6) => f64::from(value.to_bits() as i32),
            (Kind::Int32, _) => f64::from(value).round(),
            (Kind::Real32, _) => f64::from(value),
        };
        self.set(i, value)?;
        Ok(i)
    }

    /// Sets by index after validation.
    pub fn set(&mut self, i: usize, value: f64) -> Result<(), ParamError> {
        let p = &mut self.list[i];
        if !value.is_finite() {
            return Err(ParamError::NotFinite { name: p.name.clone(), value });
        }
        if value < p.min || value > p.max {
            return Err(ParamError::OutOfRange { name: p.name.clone(), value, min: p.min, max: p.max });
        }
        p.value = value;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn int_params_travel_bytewise() {
        let mut params = Params::new(Params::px4(3));
        let p = params.by_name("MAV_SYS_ID").unwrap();
        assert_eq!(p.wire_value().to_bits(), 3);
        let i = params.set_from_wire("NAV_DLL_ACT", f32::from_bits(2), 6).unwrap();
        assert_eq!(params.by_index(i).unwrap().value, 2.0);
    }

    #[test]
    fn hostile_values_are_refused_and_leave_the_old_value() {
        let mut params = Params::new(Params::px4(1));
        assert!(matches!(params.set_from_wire("MIS_TAKEOFF_ALT", f32::NAN, 9), Err(ParamError::NotFinite { .. })));
        assert!(matches!(params.set_from_wire("MIS_TAKEOFF_ALT", 1e9, 9), Err(ParamError::OutOfRange { .. })));
        assert!(matches!(params.set_from_wire("NO_SUCH", 1.0, 9), Err(ParamError::Unknown(_))));
        assert_eq!(params.get("MIS_TAKEOFF_ALT"), 2.5);
    }

    #[test]
    fn names_fit_the_16_byte_field_and_are_unique() {
        let params = Params::new(Params::px4(1));
        assert_eq!(params.index.len(), params.len());
        assert!(params.all().iter().all(|p| p.name.len() <= 16 && p.default >= p.min && p.default <= p.max));
    }
}
