//! The MAVLink SITL vehicle (`octosim run`): a PX4-like [`commander`] (modes, arming, failsafes,
//! missions; pure), its [`params`] and [`mission`] protocol, and the [`runner`] that wires the
//! clock, the physics, the autopilot ([`control`]) and the links.

pub mod commander;
pub mod control;
pub mod mission;
pub mod modes;
pub mod params;
pub mod reply;
pub mod runner;

use crate::cli::RunArgs;
use crate::link::{wire, LinkSpec};
use anyhow::{bail, Context};
use commander::Geo;
use std::path::PathBuf;

/// Physics and control step, s (1 kHz, SPEC §3).
pub const DT_S: f64 = 0.001;

/// `octosim run`, validated.
#[derive(Debug, Clone)]
pub struct Config {
    pub airframe: crate::airframe::Airframe,
    pub speedup: f64,
    pub sysid: u8,
    pub home: Geo,
    pub links: Vec<LinkSpec>,
    pub signing_key: Option<[u8; 32]>,
    pub log: Option<PathBuf>,
    pub tlog: Option<PathBuf>,
}

impl Config {
    pub fn from_args(args: &RunArgs) -> anyhow::Result<Config> {
        let airframe = args.model.airframe()?;
        if !(args.speedup.is_finite() && args.speedup > 0.0 && args.speedup <= 10_000.0) {
            bail!("--speedup {}: must be a number in (0, 10000]", args.speedup);
        }
        let sysid = match args.sysid {
            Some(s) if (1..=255).contains(&s) => s as u8,
            Some(s) => bail!("--sysid {s}: must be in 1..=255 (MAVLink system ids are one byte)"),
            None if args.instance <= 254 => (args.instance + 1) as u8,
            None => bail!("--instance {}: the default sysid instance+1 exceeds 255; give --sysid", args.instance),
        };
        if u32::from(args.instance) + 18570 > u32::from(u16::MAX) {
            bail!("--instance {}: the ports 18570+N and 14580+N must fit in 65535", args.instance);
        }
        let home = match &args.home {
            Some(text) => Geo::parse(text).map_err(anyhow::Error::msg)?,
            None => Geo::PX4_DEFAULT,
        };
        let mut links: Vec<LinkSpec> = LinkSpec::defaults(args.instance).into();
        for spec in &args.links {
            links.push(LinkSpec::parse(spec)?);
        }
        let signing_key = args.signing_key.as_deref().map(wire::parse_key).transpose().map_err(anyhow::Error::msg)?;
        Ok(Config {
            airframe,
            speedup: args.speedup,
            sysid,
            home,
            links,
            signing_key,
            log: args.log.clone(),
            tlog: args.tlog.clone(),
        })
    }

    /// MAV_TYPE of the airframe (SPEC §9).
    pub fn mav_type(&self) -> u8 {
        match self.airframe.rotor_list().len() {
            4 => 2,
            6 => 13,
            _ => 14,
        }
    }
}

/// `octosim run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let config = Config::from_args(&args)?;
    let runtime =
        tokio::runtime::Builder::new_current_thread().enable_all().build().context("starting the tokio runtime")?;
    runtime.block_on(runner::run(config))
}
