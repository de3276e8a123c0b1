//! Airframe reader tests: the reference files, and one clear error for each kind of bad file.

use super::*;
use crate::airframe::{AirframeError, FALCON_V5_TOML};

fn error_for(edit: impl Fn(&str) -> String) -> AirframeError {
    Airframe::from_toml_str(&edit(FALCON_V5_TOML), "bad.toml").unwrap_err()
}

#[test]
fn falcon_v5_holds_the_spec_values() {
    let airframe = Airframe::falcon_v5();
    let model = Model::try_from(&airframe).unwrap();
    assert_eq!(model.rotor_count, 8);
    assert_eq!(model.mass_kg, 3.0);
    assert_eq!(model.rotor_max_radps, 1200.0);
    assert_eq!(model.gear_height_m, 0.10);
    assert_eq!((model.inertia.kgm2()[(0, 0)], model.inertia.kgm2()[(2, 2)]), (0.060, 0.110));
    assert_eq!((model.flapping.a_1c, model.flapping.a_1s), (0.6, 0.1));
    assert_eq!((model.k_rotor_drag, model.k_translational_1, model.k_profile_drag), (0.02, 0.01, 0.01));
    assert_eq!(model.effects, crate::physics::Effects::default());
    assert!(model.rotors().iter().all(|r| r.thrust_coefficient == 1.2e-5 && r.torque_coefficient == 2.0e-7));
}

#[test]
fn quad_x_comes_from_the_same_code() {
    let model = Model::try_from(&Airframe::quad_x()).unwrap();
    assert_eq!(model.rotor_count, 4);
    assert!(model.rotors().iter().all(|r| r.p_b_m.z == 0.0 && !r.lower));
    let spin_sum: f64 = model.rotors().iter().map(|r| r.spin).sum();
    assert_eq!(spin_sum, 0.0);
}

#[test]
fn writes_what_it_reads() {
    let airframe = Airframe::falcon_v5();
    let again = Airframe::from_toml_str(&airframe.to_toml_string(), "round-trip.toml").unwrap();
    assert_eq!(again, airframe);
}

#[test]
fn unknown_key_names_line_and_field() {
    let err = error_for(|s| s.replace("mass_kg = 3.0", "mass_kg = 3.0\nmas_kg = 3.0"));
    assert_eq!(err.file, "bad.toml");
    assert_eq!(err.field, "mas_kg");
    assert_eq!(err.line, FALCON_V5_TOML.lines().position(|l| l.starts_with("mass_kg")).unwrap() + 2);
    assert!(err.to_string().contains("unknown field"), "{err}");
}

#[test]
fn missing_field_is_named() {
    let err = error_for(|s| s.replace("gear_height_m = 0.10\n", ""));
    assert_eq!(err.field, "gear_height_m", "{err}");
    assert!(err.to_string().contains("missing field"), "{err}");
}

#[test]
fn negative_mass_is_rejected_at_its_line() {
    let err = error_for(|s| s.replace("mass_kg = 3.0", "mass_kg = -3.0"));
    assert_eq!(err.field, "body.mass_kg");
    assert_eq!(err.line, FALCON_V5_TOML.lines().position(|l| l.starts_with("mass_kg")).unwrap() + 1);
    assert!(err.message.contains("-3"), "{err}");
}

#[test]
fn non_positive_definite_inertia_is_rejected() {
    let err = error_for(|s| s.replace("xy = 0.0", "xy = 0.2"));
    assert_eq!(err.field, "body.inertia_kgm2.xx");
    assert!(err.message.contains("positive definite"), "{err}");
    assert_eq!(err.line, FALCON_V5_TOML.lines().position(|l| l.starts_with("inertia_kgm2")).unwrap() + 1);
}

#[test]
fn coaxial_pair_with_equal_spin_is_rejected() {
    let err = error_for(|s| s.replacen("spin = [\"ccw\", \"cw\"]", "spin = [\"cw\", \"cw\"]", 1));
    assert_eq!(err.field, "rotors.arm.spin (arm 2)", "{err}");
    assert!(err.message.contains("counter-rotate"), "{err}");
    let second_arm_spin = FALCON_V5_TOML.lines().enumerate().filter(|(_, l)| l.starts_with("spin")).nth(1).unwrap().0;
    assert_eq!(err.line, second_arm_spin + 1);
}

#[test]
fn wrong_type_and_bad_spin_name_are_syntax_errors_with_lines() {
    let err = error_for(|s| s.replace("mass_kg = 3.0", "mass_kg = \"heavy\""));
    assert!(err.line > 0, "{err}");
    let err = error_for(|s| s.replacen("\"cw\"", "\"sideways\"", 1));
    assert!(err.message.contains("sideways") || err.message.contains("variant"), "{err}");
    assert!(err.line > 0);
}

#[test]
fn rotor_limits_and_counts_are_checked() {
    let err = error_for(|s| s.replace("max_speed_radps = 1200.0", "max_speed_radps = -1.0"));
    assert_eq!(err.field, "rotors.max_speed_radps");
    let err = error_for(|s| s.replace("time_constant_s = 0.03", "time_constant_s = 0.0"));
    assert_eq!(err.field, "rotors.time_constant_s");
    let err = error_for(|s| s.replace("coaxial_kappa = 0.8", "coaxial_kappa = nan"));
    assert_eq!(err.field, "beyond.coaxial_kappa");
}

#[test]
fn unreadable_file_names_the_file() {
    let err = Airframe::load(std::path::Path::new("/nonexistent/frame.toml")).unwrap_err();
    assert!(err.to_string().starts_with("/nonexistent/frame.toml"), "{err}");
}

#[test]
fn an_airframe_changed_in_code_is_checked_when_it_becomes_a_model() {
    let mut airframe = Airframe::falcon_v5();
    airframe.body.mass_kg = -1.0;
    let err = Model::try_from(&airframe).unwrap_err();
    assert_eq!((err.field.as_str(), err.line), ("body.mass_kg", 0), "{err}");
    let mut airframe = Airframe::falcon_v5();
    airframe.body.inertia_kgm2.xy = 1.0; // not positive definite
    assert_eq!(Model::try_from(&airframe).unwrap_err().field, "body.inertia_kgm2.xx");
    let mut model = Model::try_from(&Airframe::falcon_v5()).unwrap();
    assert!(model.set_inertia(crate::math::Mat3::from_diagonal_element(f64::NAN)).is_err());
    assert!(model.set_inertia(crate::math::Mat3::from_diagonal_element(-1.0)).is_err());
    model.set_inertia(crate::math::Mat3::from_diagonal_element(0.5)).unwrap();
    assert!((model.inertia.inverse()[(1, 1)] - 2.0).abs() < 1e-12, "the inverse follows");
}

#[test]
fn the_battery_table_and_turbulence_are_read_and_checked() {
    // The Falcon V5's own pack, replaced by another.
    let start = FALCON_V5_TOML.find("[battery]").expect("falcon_v5.toml has a [battery] table");
    let end = start + FALCON_V5_TOML[start..].find("\n[effects]").expect("[effects] follows");
    let without = format!("{}{}", &FALCON_V5_TOML[..start], &FALCON_V5_TOML[end..]);
    let with = format!(
        "{without}\n[battery]\ncells = 6\ncapacity_mah = 8000.0\ncell_resistance_ohm = 0.004\nopen_circuit_v = [[0.0, 3.3], [1.0, 4.2]]\npropulsion_efficiency = 0.75\navionics_current_a = 1.0\n"
    )
    .replace("wind_n_mps = [0.0, 0.0, 0.0]", "wind_n_mps = [0.0, 0.0, 0.0]\nturbulence_mps = 1.5");
    let a = Airframe::from_toml_str(&with, "x.toml").unwrap();
    let model = Model::try_from(&a).unwrap();
    assert_eq!(model.turbulence_mps, 1.5);
    assert_eq!(model.battery.as_ref().unwrap().cells, 6);
    let bad = with.replace("open_circuit_v = [[0.0, 3.3], [1.0, 4.2]]", "open_circuit_v = [[0.0, 3.3], [0.5, 4.2]]");
    let err = Airframe::from_toml_str(&bad, "x.toml").unwrap_err().to_string();
    assert!(err.contains("battery.open_circuit_v") && err.contains("x.toml:"), "{err}");
    let negative = with.replace("turbulence_mps = 1.5", "turbulence_mps = -1.0");
    assert!(Airframe::from_toml_str(&negative, "x.toml").unwrap_err().to_string().contains("turbulence_mps"));
    // Round trip through the writer (what `discrepancy` writes).
    assert_eq!(Airframe::from_toml_str(&a.to_toml_string(), "y.toml").unwrap(), a);
}

#[test]
fn the_offset_effects_live_in_values_and_disable_to_zero() {
    let mut airframe = Airframe::quad_x();
    airframe.sensors.accel_bias_mps2 = [0.1, 0.2, 0.3];
    airframe.sensors.gyro_bias_radps = [0.01, 0.0, 0.0];
    airframe.rotors.actuator_delay_s = 0.02;
    airframe.body.cg_offset_m = [0.01, 0.0, 0.0];
    airframe.rotors.arm[0].thrust_coefficients = Some(vec![1.3e-5]);
    let again = Airframe::from_toml_str(&airframe.to_toml_string(), "offsets.toml").unwrap();
    assert_eq!(again, airframe);
    let model = Model::try_from(&again).unwrap();
    // The CG offset is folded into the rotor positions: the front-right hub is 1 cm closer in x.
    let plain = Model::try_from(&Airframe::quad_x()).unwrap();
    assert!((model.rotors[0].p_b_m.x - (plain.rotors[0].p_b_m.x - 0.01)).abs() < 1e-15);
    airframe
        .disable_all(&["accel_bias", "gyro_bias", "actuator_delay", "cg_offset", "thrust_imbalance", "wind"])
        .unwrap();
    let off = Model::try_from(&airframe).unwrap();
    assert_eq!((off.accel_bias_b_mps2.norm(), off.gyro_bias_b_radps.norm(), off.actuator_delay_s), (0.0, 0.0, 0.0));
    assert_eq!(off.rotors[0].p_b_m, plain.rotors[0].p_b_m);
    let b = off.rotors().iter().map(|r| r.thrust_coefficient).collect::<Vec<_>>();
    assert!(b.iter().all(|v| (v - b[0]).abs() < 1e-20) && (b[0] - (3.0 * 1.2e-5 + 1.3e-5) / 4.0).abs() < 1e-18);
    assert!(airframe.disable_all(&["windd"]).is_err());
}
