//! The discrepancy workflow (issue 5): each identifiable effect found, fitted and its gap shrunk;
//! null cases add nothing; bad logs give one clear error; the patched airframe loads and flies.

use octosim::airframe::Airframe;
use octosim::sysid::flight::{excitation_flight, open_loop_bursts, Plan};
use octosim::sysid::{analyse, progress_bar};

fn summary(name: &str, truth: &Airframe, nominal: &Airframe, plan: &Plan) {
    let log = if std::env::var("BURSTS").is_ok() { open_loop_bursts(truth, plan) } else { excitation_flight(truth, plan) };
    let t = std::time::Instant::now();
    let a = analyse(nominal, &log, "flight.csv", &progress_bar(0)).expect("analysis runs");
    let added: Vec<String> = a
        .added
        .iter()
        .map(|e| {
            let c: Vec<String> =
                e.coefficients.iter().map(|(n, v, (lo, hi))| format!("{n}={v:.4e} [{lo:.4e},{hi:.4e}]")).collect();
            format!("{} {:?} {}", e.effect, e.group, c.join(" "))
        })
        .collect();
    eprintln!(
        "{name:>12} ({:.2}s): F {:.3}->{:.3} T {:.5}->{:.5} | {}",
        t.elapsed().as_secs_f64(),
        a.gap_before.force_rmse_n,
        a.gap_after.force_rmse_n,
        a.gap_before.torque_rmse_nm,
        a.gap_after.torque_rmse_nm,
        added.join(" ; ")
    );
}

#[test]
fn dev_probe() {
    let truth = Airframe::falcon_v5();
    let plan = Plan { duration_s: 90.0, ..Plan::default() };
    let ideal = Plan { noise: Default::default(), ..plan };
    summary("null", &truth, &truth, &plan);
    summary("null-ideal", &truth, &truth, &ideal);
    for name in ["gyroscopic", "angular_friction", "linear_friction", "blade_flapping", "rotor_drag", "motor_lag"] {
        let mut nominal = truth.clone();
        nominal.effects.disable_all(&[name]).unwrap();
        summary(name, &truth, &nominal, &plan);
    }
    let mut n = truth.clone();
    n.body.mass_kg = 3.3;
    summary("mass", &truth, &n, &plan);
    let mut n = truth.clone();
    n.rotors.thrust_coefficient = 1.3e-5;
    summary("b", &truth, &n, &plan);
    let mut n = truth.clone();
    n.rotors.torque_coefficient = 1.6e-7;
    summary("d", &truth, &n, &plan);
    let mut n = truth.clone();
    let i = &mut n.body.inertia_kgm2;
    (i.xx, i.yy, i.zz) = (0.072, 0.072, 0.132);
    summary("inertia", &truth, &n, &plan);
    for name in ["ground_effect", "coaxial_interference", "wind", "battery_sag"] {
        let mut t = truth.clone();
        t.effects.set(name, true).unwrap();
        t.environment.wind_n_mps = [2.0, -1.0, 0.0];
        summary(name, &t, &truth, &plan);
    }
}

#[test]
fn dev_ge() {
    let truth = Airframe::falcon_v5();
    let plan = Plan { duration_s: 90.0, ..Plan::default() };
    let ideal = Plan { noise: Default::default(), ..plan };
    let mut t = truth.clone();
    t.effects.ground_effect = true;
    summary("ge-ideal", &t, &truth, &ideal);
    let noise = octosim::physics::sensors::SensorNoise { gps_pos_std_m: 0.0, ..plan.noise };
    summary("ge-nopos", &t, &truth, &Plan { noise, ..plan });
    let noise = octosim::physics::sensors::SensorNoise { accel_std_mps2: 0.0, rotor_speed_std_radps: 0.0, ..Default::default() };
    summary("ge-gps", &t, &truth, &Plan { noise: octosim::physics::sensors::SensorNoise { gps_pos_std_m: 0.01, ..noise }, ..plan });
}

#[test]
fn dev_heights() {
    let mut t = Airframe::falcon_v5();
    t.effects.ground_effect = true;
    let log = excitation_flight(&t, &Plan { duration_s: 90.0, ..Plan::default() });
    let mut hist = [0usize; 12];
    for s in &log.samples {
        let h = -s.p_n_m.z;
        let k = ((h - 0.05) / 0.025).floor().clamp(0.0, 11.0) as usize;
        hist[k] += 1;
    }
    eprintln!("{hist:?}");
    let mut prev = 0.0;
    for s in log.samples.iter().step_by(20) {
        let h = -s.p_n_m.z;
        if h < 0.4 && (s.t_s - prev) > 0.2 { eprint!("{:.1}:{:.3} ", s.t_s, h); prev = s.t_s; }
    }
}

#[test]
fn dev_ge_resid() {
    let mut t = Airframe::falcon_v5();
    t.effects.ground_effect = true;
    let noise = octosim::physics::sensors::SensorNoise { gps_pos_std_m: 0.01, ..Default::default() };
    let log = excitation_flight(&t, &Plan { duration_s: 90.0, noise, ..Plan::default() });
    let a = analyse(&t, &log, "f", &progress_bar(0)).unwrap();
    let mut idx: Vec<usize> = (0..a.data.rows.len()).collect();
    idx.sort_by(|x, y| a.residual_before[*y][2].abs().total_cmp(&a.residual_before[*x][2].abs()));
    for &k in idx.iter().take(15) {
        let pt = a.data.rows[k].pt;
        eprintln!("t={:.3} z_log={:.4} z_smooth={:.4} rz={:.4}", a.data.t(k), a.data.samples[pt].p_n_m.z, a.data.states[pt].p_n_m.z, a.residual_before[k][2]);
    }
}
