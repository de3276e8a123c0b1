//! PSO tuning. Being built in issue 3.

/// `octosim tune`.
pub fn run(_args: &crate::cli::TuneArgs) -> anyhow::Result<()> {
    anyhow::bail!("tuning is not built yet (issue 3)")
}
