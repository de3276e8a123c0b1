//! The paper's experiments. Being built in issue 3.

/// `octosim scenario`.
pub fn run(_args: &crate::cli::ScenarioArgs) -> anyhow::Result<()> {
    anyhow::bail!("scenarios are not built yet (issue 3)")
}
