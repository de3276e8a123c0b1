//! The discrepancy workflow. Being built in issue 5.

/// `octosim discrepancy`.
pub fn run(_args: &crate::cli::DiscrepancyArgs) -> anyhow::Result<()> {
    anyhow::bail!("the discrepancy workflow is not built yet (issue 5)")
}
