//! `octosim tune --out FILE`: PSO tuning of the cascade gains, with a progress bar on stderr.

use super::ModelArgs;
use clap::Args;
use octosim::airframe::Airframe;
use octosim::autopilot::Gains;
use octosim::physics::Model;
use octosim::tune::{self, Stage, TuneOptions};
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub struct TuneArgs {
    /// Gains file (TOML) to write; fly it with `scenario --gains FILE` or copy it into an
    /// airframe's `[autopilot]` table.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Random seed of the swarm (the same seed gives the same gains).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Particles of the swarm, per stage (more search the gains more widely, and take longer).
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub particles: usize,
    /// PSO iterations per stage.
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub iterations: usize,
}

impl TryFrom<&TuneArgs> for tune::Config {
    type Error = anyhow::Error;

    fn try_from(args: &TuneArgs) -> anyhow::Result<tune::Config> {
        anyhow::ensure!(args.particles >= 1, "--particles must be at least 1, got {}", args.particles);
        let airframe = Airframe::try_from(&args.model)?;
        Ok(tune::Config {
            model: Model::try_from(&airframe)?,
            initial: airframe.autopilot,
            options: TuneOptions { particles: args.particles, iterations: args.iterations, seed: args.seed },
            out: args.out.clone(),
        })
    }
}

pub fn run(args: &TuneArgs) -> anyhow::Result<()> {
    let config = tune::Config::try_from(args)?;
    let options = config.options;
    let total = (Stage::ALL.len() * options.iterations) as u64;
    let bar = indicatif::ProgressBar::new(total).with_style(
        indicatif::ProgressStyle::with_template("{prefix:>28} [{bar:30}] {pos}/{len} iterations, {elapsed}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    eprintln!(
        "PSO (eq. 50: c1 = c2 = 1.8, ξ = 0.73, ω = 1.2): {} particles × {} iterations per stage, seed {}, {} threads",
        options.particles,
        options.iterations,
        options.seed,
        rayon::current_num_threads()
    );
    let started = std::time::Instant::now();
    let mut current = usize::MAX;
    let tuned = tune::run(&config, |stage, _| {
        if stage != current {
            current = stage;
            bar.set_prefix(Stage::ALL[stage].name());
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    let tuned = tuned?;
    let seconds = started.elapsed().as_secs_f64();
    for report in &tuned.outcome.stages {
        // Within 1 % of the final cost from this iteration on.
        let settled = report.history.iter().position(|c| *c <= report.cost_after * 1.01).unwrap_or(0);
        println!(
            "stage {:<28} cost {:.4e} -> {:.4e} ({:.1} % lower, {} flights, within 1 % of final from iteration {settled})",
            report.stage.name(),
            report.cost_before,
            report.cost_after,
            100.0 * (1.0 - report.cost_after / report.cost_before),
            report.evaluations
        );
    }
    println!("tuned in {seconds:.1} s wall time");
    let g = tuned.outcome.config.gains;
    for (name, gains) in Gains::NAMES.iter().zip(g.loops()) {
        println!("  {name:<5} kp {:>9.4}  ki {:>9.4}  kd {:>9.4}", gains.kp, gains.ki, gains.kd);
    }
    println!("wrote {} and {}", tuned.gains_file.display(), tuned.convergence_svg.display());
    Ok(())
}
