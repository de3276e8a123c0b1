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
