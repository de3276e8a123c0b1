//! The CLI through the real binary: replay, bench, errors.

use crate::common::{run, temp_dir};

#[test]
fn bench_json_reports_both_figures() {
    let out = run(&["bench", "--json", "--steps", "20000"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in ["full_model_steps_per_s", "narrowed_model_steps_per_s"] {
        assert!(json[key].as_f64().unwrap() > 1000.0, "{key}: {json}");
    }
}

#[test]
fn unknown_effect_is_one_clear_error() {
    let dir = temp_dir("unknown-effect");
    let inputs = dir.join("in.csv");
    std::fs::write(
        &inputs,
        "t_s,w1_radps,w2_radps,w3_radps,w4_radps,w5_radps,w6_radps,w7_radps,w8_radps\n0,0,0,0,0,0,0,0,0\n",
    )
    .unwrap();
    let out = run(&[
        "replay",
        "--inputs",
        inputs.to_str().unwrap(),
        "--out",
        dir.join("o.csv").to_str().unwrap(),
        "--disable",
        "warp_drive",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("warp_drive"), "{stderr}");
}

fn write_inputs(path: &std::path::Path, rows: &[(f64, f64)]) {
    let mut text = String::from("t_s,w1_radps,w2_radps,w3_radps,w4_radps,w5_radps,w6_radps,w7_radps,w8_radps\n");
    for (t, w) in rows {
        text += &format!("{t}{}\n", format!(",{w}").repeat(8));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn replay_hovers_at_the_hover_speed_and_is_deterministic() {
    let dir = temp_dir("replay-hover");
    let inputs = dir.join("in.csv");
    let hover = (3.0_f64 * 9.81 / (8.0 * 1.2e-5)).sqrt();
    let rows: Vec<(f64, f64)> = (0..=100).map(|k| (k as f64 * 0.05, hover)).collect();
    write_inputs(&inputs, &rows);
    let outs: Vec<String> = (0..2)
        .map(|k| {
            let out = dir.join(format!("out{k}.csv"));
            let run_out = run(&["replay", "--inputs", inputs.to_str().unwrap(), "--out", out.to_str().unwrap()]);
            assert!(run_out.status.success(), "{}", String::from_utf8_lossy(&run_out.stderr));
            std::fs::read_to_string(out).unwrap()
        })
        .collect();
    assert_eq!(outs[0], outs[1], "same inputs must give identical bytes");
    let log = octosim::flightlog::FlightLog::parse(&outs[0], "out.csv", 8).unwrap();
    assert_eq!(log.samples.len(), 101);
    assert_eq!(log.samples[100].t_s, 5.0);
    let last = &log.samples[100];
    assert!((last.p_n_m.z + 10.0).abs() < 1e-3, "{:?}", last.p_n_m);
    assert!((last.accel_b_mps2.z + 9.81).abs() < 1e-6);
}

#[test]
fn replay_with_disable_changes_the_flight() {
    // Climbing forward-tilted flight: rotor drag matters; disabling it changes the result.
    let dir = temp_dir("replay-disable");
    let inputs = dir.join("in.csv");
    let mut text = String::from("t_s,w1_radps,w2_radps,w3_radps,w4_radps,w5_radps,w6_radps,w7_radps,w8_radps\n");
    for k in 0..=40 {
        let t = k as f64 * 0.05;
        // rear rotors (3-6) a little faster: pitch down, fly forward
        let (front, rear) = if t < 0.3 { (480.0, 500.0) } else { (495.0, 495.0) };
        text += &format!("{t},{front},{front},{rear},{rear},{rear},{rear},{front},{front}\n");
    }
    std::fs::write(&inputs, text).unwrap();
    let final_x = |extra: &[&str]| {
        let out = dir.join("o.csv");
        let mut args = vec!["replay", "--inputs", inputs.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let r = run(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let log = octosim::flightlog::FlightLog::read(&out, &crate::common::falcon_v5_model()).unwrap();
        log.samples.last().unwrap().p_n_m.x
    };
    let nominal = final_x(&[]);
    let no_drag = final_x(&["--disable", "rotor_drag", "--disable", "blade_flapping"]);
    assert!(nominal > 0.05, "it must fly forward: {nominal}");
    assert!(no_drag > nominal + 1e-3, "without drag it flies farther: {no_drag} vs {nominal}");
}

#[test]
fn replay_bad_inputs_name_file_line_and_column() {
    let dir = temp_dir("replay-bad");
    let inputs = dir.join("in.csv");
    std::fs::write(&inputs, "t_s,w1_radps,w2_radps,w3_radps,w4_radps,w5_radps,w6_radps,w7_radps,w8_radps\n0,1,1,1,1,1,1,1,1\n0.1,1,1,x,1,1,1,1,1\n").unwrap();
    let out = run(&["replay", "--inputs", inputs.to_str().unwrap(), "--out", dir.join("o.csv").to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("in.csv:3: column `w3_radps`"), "{stderr}");
    std::fs::write(&inputs, "t_s,w1_radps\n0,1\n").unwrap();
    let out = run(&["replay", "--inputs", inputs.to_str().unwrap(), "--out", dir.join("o.csv").to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("in.csv:1: missing column `w2_radps`"), "{stderr}");
}

#[test]
fn bad_airframe_is_one_line_naming_file_line_field() {
    let dir = temp_dir("bad-airframe");
    let frame = dir.join("frame.toml");
    std::fs::write(&frame, octosim::airframe::FALCON_V5_TOML.replace("mass_kg = 3.0", "mass_kg = -1.0")).unwrap();
    let out = run(&["bench", "--steps", "1"]);
    assert!(out.status.success());
    let inputs = dir.join("in.csv");
    write_inputs(&inputs, &[(0.0, 0.0)]);
    let out = run(&[
        "replay",
        "--airframe",
        frame.to_str().unwrap(),
        "--inputs",
        inputs.to_str().unwrap(),
        "--out",
        dir.join("o.csv").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("frame.toml:9: body.mass_kg"), "{stderr}");
}

/// `--help` of every command: each flag says what it takes; `--disable` lists every effect name,
/// `--instance` the ports it shifts; run, scenario and discrepancy end with examples.
#[test]
fn every_flag_is_explained_in_help() {
    let commands = ["run", "replay", "scenario", "tune", "discrepancy", "convert", "bench", "sweep", "gather"];
    for command in commands {
        let out = run(&[command, "--help"]);
        assert!(out.status.success(), "{command} --help: {}", String::from_utf8_lossy(&out.stderr));
        let help = String::from_utf8_lossy(&out.stdout).to_string();
        // A flag line: `  -x, --name <VALUE>  text` or `      --name  text`; the text must follow.
        for line in help.lines().filter(|l| l.trim_start().starts_with("--") || l.trim_start().starts_with("-h")) {
            let trimmed = line.trim_start();
            let flag_end = trimmed.find("  ").unwrap_or(trimmed.len());
            let text = trimmed[flag_end..].trim();
            // Long help puts the text on the next line; short help beside the flag.
            let described = !text.is_empty() || help.contains(&format!("{}\n          ", &trimmed[..flag_end]));
            assert!(described, "{command} --help: `{trimmed}` has no description\n{help}");
        }
        if command != "bench" && command != "sweep" && command != "gather" && command != "tune" {
            assert!(help.contains("--airframe"), "{command}");
        }
        if ["run", "scenario", "discrepancy"].contains(&command) {
            assert!(help.contains("Examples:\n  octosim "), "{command} --help has no examples\n{help}");
        }
        if command != "bench" && command != "sweep" && command != "gather" {
            for name in octosim::physics::EFFECT_NAMES.iter().chain(&octosim::physics::VALUE_EFFECT_NAMES) {
                assert!(help.contains(name), "{command} --help: --disable does not list `{name}`");
            }
        }
    }
    let run_help = String::from_utf8_lossy(&run(&["run", "--help"]).stdout).to_string();
    for port in ["18570+N", "14550", "14580+N", "14540+N", "N+1"] {
        assert!(run_help.contains(port), "run --help: --instance does not say {port}");
    }
}
