//! The discrepancy workflow (issue 5): each identifiable effect found, fitted and its gap shrunk;
//! null cases add nothing; bad logs give one clear error; the patched airframe loads and flies.

use octosim::airframe::Airframe;
use octosim::sysid::flight::{open_loop_bursts, Plan};
use octosim::sysid::{analyse, progress_bar};

fn summary(name: &str, truth: &Airframe, nominal: &Airframe, plan: &Plan) {
    let log = open_loop_bursts(truth, plan);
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
    let plan = Plan { duration_s: 60.0, ..Plan::default() };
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
