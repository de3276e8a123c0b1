//! Sweep tests: plans, sampling, grids, seeds, shards.

use super::*;
use std::path::Path;

fn plan(text: &str) -> Result<Plan, PlanError> {
    Plan::from_toml_str(text, "test.toml", Path::new("."))
}

#[test]
fn grid_gives_every_point_once_and_runs_repeat_each() {
    let p = plan(
        "flight = \"exp1\"\nruns = 2\n[vary]\n\"body.mass_kg\" = { grid = [2.8, 3.0, 3.2] }\n\"effects.ground_effect\" = { grid = [false, true] }\n",
    )
    .unwrap();
    assert_eq!(p.run_count(), Some(12));
    let mut points: Vec<String> = (0..12).map(|i| format!("{:?}", p.spec(i).values)).collect();
    assert_eq!(points[0], points[1], "two runs per grid point, adjacent");
    points.dedup();
    points.sort();
    points.dedup();
    assert_eq!(points.len(), 6);
    let spec = p.spec(11);
    assert_eq!(spec.airframe.as_ref().unwrap().body.mass_kg, 3.2);
    assert!(spec.airframe.as_ref().unwrap().effects.ground_effect);
}

#[test]
fn seeds_depend_on_the_plan_seed_and_the_index_alone() {
    let a = plan(
        "flight = \"exp1\"\nruns = 50\nseed = 7\n[vary]\n\"body.mass_kg\" = { normal = { mean = 3.0, std = 0.1 } }\n",
    )
    .unwrap();
    let b =
        plan("flight = \"exp2\"\nruns = 5\nseed = 7\n[vary]\n\"aero.K_I\" = { uniform = { low = 0.0, high = 0.1 } }\n")
            .unwrap();
    for i in 0..5 {
        assert_eq!(a.spec(i).seed, b.spec(i).seed);
        assert_eq!(a.spec(i), a.spec(i));
    }
    assert_ne!(a.spec(0).seed, a.spec(1).seed);
    let masses: Vec<f64> = (0..50).map(|i| a.spec(i).values[0].as_number().unwrap()).collect();
    let mean = masses.iter().sum::<f64>() / 50.0;
    assert!((mean - 3.0).abs() < 0.05, "{mean}");
}

#[test]
fn shards_deal_the_runs_by_index() {
    let s = Shard::parse("1/4").unwrap();
    assert_eq!(s.runs(10).collect::<Vec<_>>(), vec![1, 5, 9]);
    assert!(Shard::parse("4/4").is_err() && Shard::parse("1/0").is_err() && Shard::parse("x").is_err());
    let all: Vec<u64> = (0..4).flat_map(|i| Shard::new(i, 4).unwrap().runs(10).collect::<Vec<_>>()).collect();
    let mut sorted = all.clone();
    sorted.sort();
    assert_eq!(sorted, (0..10).collect::<Vec<_>>());
}

#[test]
fn bad_plans_name_the_key() {
    let cases = [
        ("flight = \"exp1\"\n[vary]\n\"body.mas_kg\" = 3.0\n", "vary.\"body.mas_kg\"", "mas_kg"),
        (
            "flight = \"exp1\"\n[vary]\n\"body.mass_kg\" = { normal = { mean = 3.0, std = -1.0 } }\n",
            "vary.\"body.mass_kg\"",
            "negative",
        ),
        (
            "flight = \"exp1\"\n[vary]\n\"body.mass_kg\" = { uniform = { low = 3.0, high = 2.0 } }\n",
            "vary.\"body.mass_kg\"",
            "above",
        ),
        (
            "flight = \"exp1\"\n[vary]\n\"aero.K_I\" = { log_normal = { median = 0.0, sigma = 1.0 } }\n",
            "vary.\"aero.K_I\"",
            "median",
        ),
        (
            "flight = \"exp1\"\n[vary]\n\"body.mass_kg\" = { gaussian = { mean = 3.0, std = 1.0 } }\n",
            "vary.\"body.mass_kg\"",
            "gaussian",
        ),
        (
            "flight = \"exp1\"\n[vary]\n\"effects.wind\" = { uniform = { low = 0.0, high = 1.0 } }\n",
            "vary.\"effects.wind\"",
            "switch",
        ),
        ("flight = \"exp1\"\n[vary]\n\"failure.rotor\" = { grid = [0, 9] }\n", "vary.\"failure.rotor\"", "rotor 9"),
        ("flight = \"exp1\"\nrunz = 3\n", "runz", "unknown field"),
        ("flight = \"exp3\"\n", "flight", "exp3"),
        ("flight = \"exp1\"\nruns = 0\n", "runs", "at least 1"),
        ("flight = \"exp1\"\nsensors = \"perfect\"\n", "sensors", "ideal or typical"),
    ];
    for (text, key, words) in cases {
        let err = plan(text).unwrap_err();
        assert_eq!(err.key, key, "{err}");
        assert!(err.to_string().contains(words), "{err}");
        assert!(err.line > 0, "{err}");
    }
}

#[test]
fn a_sampled_airframe_outside_its_limits_is_an_invalid_run_not_an_error() {
    let p = plan("flight = \"exp1\"\n[vary]\n\"body.mass_kg\" = -1.0\n").unwrap();
    let row = fly_run(&p, 0);
    assert_eq!(row.metrics.outcome, Outcome::Invalid);
    assert!(row.metrics.reason.contains("mass_kg"), "{}", row.metrics.reason);
}

const SQUARE_PLAN: &str = include_str!("../../tests/data/square.plan");

#[test]
fn a_qgc_plan_becomes_the_items_a_qgc_upload_sends() {
    let m = mission::Mission::from_json_str(SQUARE_PLAN, "square.plan").unwrap();
    assert_eq!(m.home, [47.397742, 8.545594, 488.0]);
    use crate::link::codec::MissionCommand as C;
    assert!(matches!(m.items[0].command(), C::Takeoff));
    assert!(m.items[1..4].iter().all(|i| matches!(i.command(), C::Waypoint { yaw_deg: None, .. })));
    assert!(matches!(m.items[4].command(), C::ReturnToLaunch));
    assert_eq!(m.items[1].x, 473_979_220);
    assert_eq!(m.items[1].frame, 3);
    assert_eq!(m.items[1].z, 10.0);
    assert_eq!(m.items.iter().map(|i| i.seq).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
}

#[test]
fn a_qgc_plan_with_an_unsupported_item_names_it() {
    let survey = SQUARE_PLAN.replacen(
        "\"type\": \"SimpleItem\"\n            },\n            {",
        "\"type\": \"SimpleItem\"\n            },\n            { \"type\": \"ComplexItem\", \"complexItemType\": \"survey\" },\n            {",
        1,
    );
    let err = mission::Mission::from_json_str(&survey, "s.plan").unwrap_err();
    assert_eq!(err.key, "mission.items[1].type", "{err}");
    assert!(err.to_string().contains("survey"), "{err}");
    let servo = SQUARE_PLAN.replacen("\"command\": 16,", "\"command\": 183,", 1);
    let err = mission::Mission::from_json_str(&servo, "s.plan").unwrap_err();
    assert_eq!(err.key, "mission.items[1].command", "{err}");
    assert!(err.to_string().contains("183") && err.to_string().contains("NAV_WAYPOINT"), "{err}");
    let not_a_plan = SQUARE_PLAN.replacen("\"Plan\"", "\"Mission\"", 1);
    assert_eq!(mission::Mission::from_json_str(&not_a_plan, "s.plan").unwrap_err().key, "fileType");
}

#[test]
fn a_qgc_plan_flies_its_waypoints_and_lands_at_home() {
    let dir = std::env::temp_dir().join(format!("octosim-sweep-mission-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("square.plan"), SQUARE_PLAN).unwrap();
    let p = Plan::from_toml_str("flight = \"square.plan\"\n", "p.toml", &dir).unwrap();
    let typical = Plan::from_toml_str("flight = \"square.plan\"\nsensors = \"typical\"\n", "p.toml", &dir);
    assert_eq!(typical.unwrap_err().key, "sensors", "missions fly ideal sensors only");
    let Flight::Mission(mission) = &p.flight else { panic!("a mission") };
    let spec = p.spec(0);
    let model = crate::physics::Model::try_from(spec.airframe.as_ref().unwrap()).unwrap();
    let origin = crate::vehicle::commander::Geo { lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0 };
    // The waypoints in the local frame: 10 m up at the corners of the 20 m square.
    let corners: Vec<crate::math::Vec3> = mission.items[1..4]
        .iter()
        .map(|i| origin.to_ned(f64::from(i.x) * 1e-7, f64::from(i.y) * 1e-7, 488.0 + 10.0))
        .collect();
    assert!((corners[1] - corners[0]).norm() > 19.0, "{corners:?}");
    let mut closest = vec![f64::INFINITY; corners.len()];
    let mut last = None;
    let metrics = mission::fly_observed(&p, &spec, &model, mission, |s| {
        for (c, d) in corners.iter().zip(closest.iter_mut()) {
            *d = d.min((s.p_n_m - c).norm());
        }
        last = Some(*s);
    });
    assert_eq!(metrics.outcome, Outcome::Landed, "{metrics:?}");
    // PX4 counts a waypoint reached within its acceptance radius (NAV_ACC_RAD, 2 m) and turns
    // toward the next one from there.
    assert!(closest.iter().all(|&d| d < 2.0), "every waypoint within its 2 m acceptance radius: {closest:?}");
    let end = last.unwrap();
    assert!(end.on_ground && end.p_n_m.xy().norm() < 1.0, "back home: {:?}", end.p_n_m);
    assert!(metrics.time_to_complete_s.unwrap() > 30.0, "{metrics:?}");
}

#[test]
fn typical_sensors_fly_on_the_estimate_seeded_per_run() {
    let text = |sensors: &str| format!("flight = \"exp1\"\nruns = 2\nseed = 5\nsensors = \"{sensors}\"\n");
    let ideal = plan(&text("ideal")).unwrap();
    let typical = plan(&text("typical")).unwrap();
    let (a, b) = (fly_run(&ideal, 0).metrics, fly_run(&typical, 0).metrics);
    assert_eq!(b.outcome, Outcome::Completed, "{b:?}");
    // The estimate's noise shows in the tracking, a little: not the ideal run's numbers, and close.
    assert_ne!(a.tracking_rmse_m, b.tracking_rmse_m);
    let (rmse_a, rmse_b) = (a.tracking_rmse_m.unwrap(), b.tracking_rmse_m.unwrap());
    assert!((rmse_a - rmse_b).abs() < 0.2, "{a:?} {b:?}");
    assert_eq!(fly_run(&typical, 1).metrics, fly_run(&typical, 1).metrics, "deterministic");
    assert_ne!(fly_run(&typical, 1).metrics.tracking_rmse_m, b.tracking_rmse_m, "each run its own noise");
}

#[test]
fn the_judge_calls_a_tilt_past_the_limit_in_the_air_a_flip() {
    use super::judge::{Judge, Outcome};
    use crate::math::{quat_from_rpy, Vec3};
    use crate::physics::{Model, State};
    use std::ops::ControlFlow;
    let model = Model::try_from(&crate::airframe::Airframe::falcon_v5()).unwrap();
    let limits = plan::Limits { flip_tilt_deg: 90.0, ..Default::default() };
    let start = Vec3::new(0.0, 0.0, -10.0);
    let airborne_tilted = |roll_deg: f64| {
        let mut state = State::at_rest(start, 0.0, model.gear_height_m);
        state.on_ground = false;
        state.q_nb = quat_from_rpy(roll_deg.to_radians(), 0.0, 0.0);
        state
    };
    let mut judge = Judge::new(limits, start, 0.0, &model);
    assert_eq!(judge.add(&airborne_tilted(89.0), None, &[]), ControlFlow::Continue(()));
    assert_eq!(judge.add(&airborne_tilted(91.0), None, &[]), ControlFlow::Break(()));
    let (outcome, reason) = judge.ended.clone().unwrap();
    assert_eq!(outcome, Outcome::Crashed);
    assert!(reason.starts_with("flipped: tilted 91 deg"), "{reason}");
}
