//! The command line, as clap structs: one file per command holding its arguments, their
//! conversion into the library's config (`TryFrom<&Args>`) and the command's `run` (reading
//! flags, progress on stderr, the printed summary). Nothing in the library depends on this layer.

mod bench;
mod convert;
mod discrepancy;
mod replay;
mod run;
mod scenario;
mod sweep;
mod tune;

use clap::{Args, Parser, Subcommand, ValueEnum};
use octosim::airframe::Airframe;
use std::path::PathBuf;

/// octosim: the Falcon V5 coaxial octoquad, simulated.
#[derive(Debug, Parser)]
#[command(name = "octosim", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The SITL vehicle: MAVLink over UDP, until Ctrl-C (the default command).
    #[command(after_help = run::EXAMPLES)]
    Run(run::RunArgs),
    /// Open-loop physics from rotor-speed commands, no autopilot.
    Replay(replay::ReplayArgs),
    /// Headless runs of the paper's experiments (exp1, exp2): CSV log, SVG plots, JSON numbers.
    #[command(after_help = scenario::EXAMPLES)]
    Scenario(scenario::ScenarioArgs),
    /// PSO tuning of the 18 cascade gains (paper Section 4.1, eq. 50).
    Tune(tune::TuneArgs),
    /// Find where model and flight log disagree, name and fit the missing effect.
    #[command(after_help = discrepancy::EXAMPLES)]
    Discrepancy(discrepancy::DiscrepancyArgs),
    /// PX4 ULog to the flight-log CSV (docs/log-format.md).
    Convert(convert::ConvertArgs),
    /// Speed figures: the physics step (full and narrowed model) and closed-loop flights per second.
    Bench(bench::BenchArgs),
    /// Many headless closed-loop flights over a plan's varied parameters, weather, failures, gains.
    Sweep(sweep::SweepArgs),
    /// Merge sweep shards into the table one process writes.
    Gather(sweep::GatherArgs),
}

/// Runs one command line (no command: `run` with its defaults).
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command.unwrap_or_else(|| Command::Run(run::RunArgs { speedup: 1.0, ..run::RunArgs::default() })) {
        Command::Run(args) => run::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Scenario(args) => scenario::run(&args),
        Command::Tune(args) => tune::run(&args),
        Command::Discrepancy(args) => discrepancy::run(&args),
        Command::Convert(args) => convert::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Gather(args) => sweep::gather(&args),
    }
}

/// Flags shared by every command that loads an airframe.
#[derive(Debug, Clone, Default, Args)]
pub struct ModelArgs {
    /// Airframe TOML file (default: the embedded Falcon V5).
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    #[arg(long = "disable", value_name = "EFFECT", help = disable_help())]
    pub disable: Vec<String>,
}

/// `--disable`'s help: every effect name.
fn disable_help() -> String {
    use octosim::physics::{EFFECT_NAMES, VALUE_EFFECT_NAMES};
    format!(
        "Switch one effect of the model off; repeatable. Effects: {}; and those that live in values \
         (zeroed): {} (docs/model.md#effects)",
        EFFECT_NAMES.join(", "),
        VALUE_EFFECT_NAMES.join(", ")
    )
}

impl TryFrom<&ModelArgs> for Airframe {
    type Error = anyhow::Error;

    /// The airframe with the `--disable` flags applied.
    fn try_from(args: &ModelArgs) -> anyhow::Result<Airframe> {
        let mut airframe = Airframe::load_or_default(args.airframe.as_deref())?;
        airframe.disable_all(&args.disable)?;
        Ok(airframe)
    }
}

/// What the autopilot flies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum SensorsArg {
    /// The true state, exact sensors, no estimator.
    Ideal,
    /// PX4-class sensors (noise, bias, rates) fused by the onboard EKF.
    #[default]
    Typical,
}

impl SensorsArg {
    pub fn mode(self) -> octosim::simulation::SensorMode {
        match self {
            SensorsArg::Ideal => octosim::simulation::SensorMode::Ideal,
            SensorsArg::Typical => octosim::simulation::SensorMode::typical(),
        }
    }
}

/// Wind and turbulence on top of the airframe's (as ArduPilot's SIM_WIND_SPD, _DIR, _TURB).
#[derive(Debug, Clone, Default, Args)]
pub struct WindArgs {
    /// Mean wind speed, m/s (switches the `wind` effect on; replaces the airframe's wind).
    #[arg(long, value_name = "M/S")]
    pub wind: Option<f64>,
    /// Direction the wind comes from, deg (0 = from the north, 90 = from the east).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub wind_dir: f64,
    /// Dryden turbulence intensity (RMS of each horizontal gust component), m/s.
    #[arg(long, value_name = "M/S")]
    pub turbulence: Option<f64>,
}

impl WindArgs {
    /// Applies the flags to `airframe`.
    pub fn apply(&self, airframe: &mut Airframe) -> anyhow::Result<()> {
        if let Some(speed) = self.wind {
            anyhow::ensure!(speed.is_finite() && speed >= 0.0, "--wind {speed}: must be a speed >= 0 m/s");
            anyhow::ensure!(self.wind_dir.is_finite(), "--wind-dir {}: must be finite", self.wind_dir);
            airframe.environment.wind_n_mps = octosim::physics::wind::mean_wind_n_mps(speed, self.wind_dir).into();
            airframe.effects.wind |= speed > 0.0;
        }
        if let Some(sigma) = self.turbulence {
            anyhow::ensure!(sigma.is_finite() && sigma >= 0.0, "--turbulence {sigma}: must be >= 0 m/s");
            airframe.environment.turbulence_mps = sigma;
            airframe.effects.wind |= sigma > 0.0;
        }
        Ok(())
    }
}
