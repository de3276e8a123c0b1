//! The named, switchable effects (docs/model.md#effects; the paper's "narrowed (simplified) model").

use serde::{Deserialize, Serialize};

/// Which effects the model includes. Field names are the effect names of docs/model.md, used verbatim in
/// airframe files, reports and `--disable NAME`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    /// Rotor gyroscopic torque `ω × L_r` (eq. 25-29).
    pub gyroscopic: bool,
    /// Rigid-body transport term `−ω × v` (eq. 46, consistent form).
    pub coriolis: bool,
    /// Viscous friction in rotation `b_w ∘ ω ∘ |ω|` (eq. 30).
    pub angular_friction: bool,
    /// Viscous friction in translation `b_v ∘ v ∘ |v|` (eq. 48).
    pub linear_friction: bool,
    /// Thrust-vector tilt with horizontal speed and body rate (eq. 31-33).
    pub blade_flapping: bool,
    /// `K_I·v_p` per rotor (eq. 34).
    pub rotor_drag: bool,
    /// `K_T1·v_p` per rotor, or the `K_T2` form (eq. 35-36).
    pub translational_drag: bool,
    /// `K_P·v_p` per rotor (eq. 37).
    pub profile_drag: bool,
    /// First-order motor lag with time constant τ_m (Section 5).
    pub motor_lag: bool,
    /// Thrust gain near the ground (beyond the paper).
    pub ground_effect: bool,
    /// Lower rotors' thrust times κ (beyond the paper).
    pub coaxial_interference: bool,
    /// Constant earth-frame wind; drag terms use air-relative velocity (beyond the paper).
    pub wind: bool,
    /// Thrust follows the battery voltage (beyond the paper).
    pub battery_sag: bool,
}

/// Every effect name, in the order of docs/model.md's table.
pub const EFFECT_NAMES: [&str; 13] = [
    "gyroscopic",
    "coriolis",
    "angular_friction",
    "linear_friction",
    "blade_flapping",
    "rotor_drag",
    "translational_drag",
    "profile_drag",
    "ground_effect",
    "coaxial_interference",
    "motor_lag",
    "wind",
    "battery_sag",
];

/// The effects that live in parameter values rather than in a switch: switching one off zeroes
/// its values (`Airframe::disable_all`).
pub const VALUE_EFFECT_NAMES: [&str; 5] =
    ["accel_bias", "gyro_bias", "actuator_delay", "cg_offset", "thrust_imbalance"];

/// An effect name that is not one of [`EFFECT_NAMES`] or [`VALUE_EFFECT_NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown effect `{0}` (expected one of: {switches}, {values})", switches = EFFECT_NAMES.join(", "), values = VALUE_EFFECT_NAMES.join(", "))]
pub struct UnknownEffect(pub String);

impl Default for Effects {
    /// Every effect of the paper plus motor lag on; the beyond-paper effects off.
    fn default() -> Self {
        Effects {
            gyroscopic: true,
            coriolis: true,
            angular_friction: true,
            linear_friction: true,
            blade_flapping: true,
            rotor_drag: true,
            translational_drag: true,
            profile_drag: true,
            motor_lag: true,
            ground_effect: false,
            coaxial_interference: false,
            wind: false,
            battery_sag: false,
        }
    }
}

impl Effects {
    /// Every effect off: the bare rigid body with ideal, instantaneous rotors.
    pub fn none() -> Self {
        Effects {
            gyroscopic: false,
            coriolis: false,
            angular_friction: false,
            linear_friction: false,
            blade_flapping: false,
            rotor_drag: false,
            translational_drag: false,
            profile_drag: false,
            motor_lag: false,
            ground_effect: false,
            coaxial_interference: false,
            wind: false,
            battery_sag: false,
        }
    }

    /// The switch for `name`, for reading or writing.
    pub fn flag_mut(&mut self, name: &str) -> Result<&mut bool, UnknownEffect> {
        Ok(match name {
            "gyroscopic" => &mut self.gyroscopic,
            "coriolis" => &mut self.coriolis,
            "angular_friction" => &mut self.angular_friction,
            "linear_friction" => &mut self.linear_friction,
            "blade_flapping" => &mut self.blade_flapping,
            "rotor_drag" => &mut self.rotor_drag,
            "translational_drag" => &mut self.translational_drag,
            "profile_drag" => &mut self.profile_drag,
            "ground_effect" => &mut self.ground_effect,
            "coaxial_interference" => &mut self.coaxial_interference,
            "motor_lag" => &mut self.motor_lag,
            "wind" => &mut self.wind,
            "battery_sag" => &mut self.battery_sag,
            other => return Err(UnknownEffect(other.to_string())),
        })
    }

    /// Whether `name` is on.
    pub fn get(&self, name: &str) -> Result<bool, UnknownEffect> {
        let mut copy = *self;
        copy.flag_mut(name).map(|flag| *flag)
    }

    /// Switches `name` on or off.
    pub fn set(&mut self, name: &str, on: bool) -> Result<(), UnknownEffect> {
        *self.flag_mut(name)? = on;
        Ok(())
    }

    /// Switches off every named effect (the `--disable NAME` flags).
    pub fn disable_all<S: AsRef<str>>(&mut self, names: &[S]) -> Result<(), UnknownEffect> {
        names.iter().try_for_each(|name| self.set(name.as_ref(), false))
    }

    /// The names that are on, in [`EFFECT_NAMES`] order.
    pub fn enabled_names(&self) -> Vec<&'static str> {
        EFFECT_NAMES.iter().copied().filter(|name| self.get(name) == Ok(true)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_has_a_switch() {
        let mut effects = Effects::none();
        for name in EFFECT_NAMES {
            effects.set(name, true).unwrap();
        }
        assert_eq!(effects.enabled_names().len(), EFFECT_NAMES.len());
        assert!(effects.set("coriolis_force", false).is_err());
    }

    #[test]
    fn defaults_follow_spec_5() {
        let on = Effects::default().enabled_names();
        assert!(on.contains(&"motor_lag") && on.contains(&"blade_flapping"));
        assert!(!on.contains(&"ground_effect") && !on.contains(&"wind"));
    }
}
