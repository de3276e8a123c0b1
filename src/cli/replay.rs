//! `octosim replay`: open-loop physics from rotor-speed commands.

use super::ModelArgs;
use clap::Args;
use octosim::airframe::Airframe;
use octosim::physics::Model;
use octosim::replay;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// CSV with t_s, w1_radps … wN_radps (and optionally vbat_v), or a flight log (CSV or PX4 ULog).
    #[arg(long, value_name = "FILE.csv")]
    pub inputs: PathBuf,
    /// Flight log to write: the simulated state at every input row (docs/log-format.md).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

impl TryFrom<&ReplayArgs> for replay::Config {
    type Error = anyhow::Error;

    fn try_from(args: &ReplayArgs) -> anyhow::Result<replay::Config> {
        let model = Model::try_from(&Airframe::try_from(&args.model)?)?;
        Ok(replay::Config { model, inputs: args.inputs.clone(), out: args.out.clone() })
    }
}

pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    replay::run(&replay::Config::try_from(args)?)?;
    Ok(())
}
