//! `octosim discrepancy --log FILE... [--validate FILE]... --out DIR`: the discrepancy workflow,
//! with a progress bar.

use super::ModelArgs;
use clap::Args;
use octosim::airframe::Airframe;
use octosim::sysid::{self, Progress};
use std::path::PathBuf;

/// `octosim discrepancy --help`'s examples.
pub const EXAMPLES: &str = "\
Examples:
  octosim scenario exp2 --airframe airframes/falcon_v5_coaxial.toml --out ex
  octosim discrepancy --log ex/log.csv --out ex/report    names coaxial_interference, fits it
  octosim discrepancy --airframe airframes/crazyflie.toml \\
      --log B2.csv --log B3.csv --validate B10.csv --out cf    real flights, one held out
  octosim discrepancy --log flight.ulg --out report        a PX4 ULog as it is

It writes report.md (read this first), report.json, the improved airframe.toml and SVG plots.
More: docs/sysid.md.";

#[derive(Debug, Clone, Args)]
pub struct DiscrepancyArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Flight log: the CSV of docs/log-format.md or a PX4 ULog (.ulg); repeatable: several flights
    /// are fitted together (the vehicle's parameters shared, each flight's wind and sensor offsets
    /// its own).
    #[arg(long, value_name = "FILE", required = true)]
    pub log: Vec<PathBuf>,
    /// A whole flight the fit never sees, scored before and after; repeatable.
    #[arg(long, value_name = "FILE")]
    pub validate: Vec<PathBuf>,
    /// Output folder for report.json, report.md, airframe.toml and plots.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

impl TryFrom<&DiscrepancyArgs> for sysid::Config {
    type Error = anyhow::Error;

    fn try_from(args: &DiscrepancyArgs) -> anyhow::Result<sysid::Config> {
        Ok(sysid::Config {
            nominal: Airframe::try_from(&args.model)?,
            logs: args.log.clone(),
            validate: args.validate.clone(),
            out: args.out.clone(),
        })
    }
}

pub fn run(args: &DiscrepancyArgs) -> anyhow::Result<()> {
    let config = sysid::Config::try_from(args)?;
    let started = std::time::Instant::now();
    // A progress bar on stderr (hidden when stderr is not a terminal).
    let bar = indicatif::ProgressBar::new(1).with_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
            .expect("valid template"),
    );
    let analysis = sysid::run(&config, &mut |p: Progress<'_>| {
        bar.set_length(p.total);
        bar.set_position(p.done);
        bar.set_message(p.message.to_string());
    });
    bar.finish_and_clear();
    let analysis = analysis?;
    eprintln!("{}", sysid::report::summary_line(&analysis, started.elapsed().as_secs_f64(), &config.out));
    Ok(())
}
