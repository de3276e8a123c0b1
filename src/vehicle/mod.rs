//! The MAVLink SITL vehicle (`octosim run`). Being built in issue 4.

/// `octosim run`.
pub fn run(_args: crate::cli::RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("the MAVLink vehicle is not built yet (issue 4)")
}
