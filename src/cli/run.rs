//! `octosim run` (and `octosim` alone): the SITL vehicle on UDP until Ctrl-C or SIGTERM.

use super::{ModelArgs, SensorsArg};
use anyhow::Context;
use clap::Args;
use octosim::airframe::Airframe;
use octosim::link::udp::Link;
use octosim::link::{wire, LinkSpec};
use octosim::vehicle::{self, Geo};
use std::path::PathBuf;

/// `octosim run --help`'s examples.
pub const EXAMPLES: &str = "\
Examples:
  octosim run                                  the Falcon V5 on PX4 SITL's ports (14550, 14540)
  octosim run --instance 1                     a second vehicle: ports 18571, 14581 -> 14541, sysid 2
  octosim run --speedup 10 --log flight.ulg    ten times real time, a PX4 ULog of the flight
  octosim run --airframe airframes/quad_x.toml --disable blade_flapping
  octosim run --link udpout:192.168.1.20:14550 a ground station on another machine

Connect QGroundControl (it listens on 14550) or MAVSDK/pymavlink on udpin://0.0.0.0:14540.
More: docs/vehicle.md.";

#[derive(Debug, Clone, Default, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Simulated seconds per wall-clock second: 1 is real time, 10 flies ten times faster
    /// (up to 10000; where one core cannot keep up, the vehicle flies as fast as it can).
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub speedup: f64,
    /// Instance number N, for several vehicles on one machine, as PX4 SITL: the ground-station
    /// link binds UDP 18570+N and sends to 14550, the API link binds 14580+N and sends to
    /// 14540+N, and the system id defaults to N+1 (docs/vehicle.md#identity-and-ports).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub instance: u16,
    /// MAVLink system id, 1 to 255 (default: instance + 1).
    #[arg(long, value_name = "ID")]
    pub sysid: Option<u16>,
    /// Home position as LAT,LON,ALT in degrees, degrees and metres above mean sea level
    /// (default: PX4 SITL's home, 47.397742,8.545594,488).
    #[arg(long, value_name = "LAT,LON,ALT")]
    pub home: Option<String>,
    /// An extra MAVLink link: udpout:HOST:PORT sends to HOST:PORT (a ground station that
    /// listens), udpin:ADDR:PORT listens on ADDR:PORT and answers whoever sends; repeatable.
    #[arg(long = "link", value_name = "KIND:ADDR:PORT")]
    pub links: Vec<String>,
    /// MAVLink 2 signing key, 32 bytes as 64 hex digits: every frame sent is signed, and
    /// unsigned or wrongly signed input is dropped and counted.
    #[arg(long, value_name = "HEX64")]
    pub signing_key: Option<String>,
    /// Flight log, one row every 1 ms step: the CSV of docs/log-format.md, or a PX4 ULog (for
    /// Flight Review, PlotJuggler, pyulog) when the name ends in .ulg. Flushed on Ctrl-C.
    #[arg(long, value_name = "FILE.csv|FILE.ulg")]
    pub log: Option<PathBuf>,
    /// MAVLink telemetry log (every frame in and out, as QGroundControl and MAVProxy write it).
    #[arg(long, value_name = "FILE.tlog")]
    pub tlog: Option<PathBuf>,
    /// What the autopilot and the telemetry fly on: typical (PX4-class IMU, baro, magnetometer and
    /// GPS with their noise, bias and rates, fused by the onboard EKF) or ideal (the true state).
    #[arg(long, value_enum, default_value_t = SensorsArg::Typical)]
    pub sensors: SensorsArg,
    /// Seed of the sensor noise, the turn-on biases and the turbulence (same seed, same flight).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `octosim run`, validated: the vehicle's config and the links to bind for it.
pub struct Run {
    pub vehicle: vehicle::Config,
    pub links: Vec<LinkSpec>,
    pub signing_key: Option<[u8; 32]>,
}

impl TryFrom<&RunArgs> for Run {
    type Error = anyhow::Error;

    fn try_from(args: &RunArgs) -> anyhow::Result<Run> {
        let airframe = Airframe::try_from(&args.model)?;
        let sysid = match args.sysid {
            Some(s) if (1..=255).contains(&s) => s as u8,
            Some(s) => anyhow::bail!("--sysid {s}: must be in 1..=255 (MAVLink system ids are one byte)"),
            None if args.instance <= 254 => (args.instance + 1) as u8,
            None => {
                anyhow::bail!("--instance {}: the default sysid instance+1 exceeds 255; give --sysid", args.instance)
            }
        };
        if u32::from(args.instance) + 18570 > u32::from(u16::MAX) {
            anyhow::bail!("--instance {}: the ports 18570+N and 14580+N must fit in 65535", args.instance);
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
        let vehicle = vehicle::Config {
            speedup: args.speedup,
            home,
            log: args.log.clone(),
            tlog: args.tlog.clone(),
            sensors: args.sensors.mode(),
            seed: args.seed,
            ..vehicle::Config::new(airframe, sysid)
        };
        vehicle.validate()?;
        Ok(Run { vehicle, links, signing_key })
    }
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let Run { vehicle, links: specs, signing_key } = Run::try_from(args)?;
    let runtime =
        tokio::runtime::Builder::new_current_thread().enable_all().build().context("starting the tokio runtime")?;
    runtime.block_on(async {
        let mut links = Vec::new();
        for (i, spec) in specs.iter().enumerate() {
            links.push(Link::bind(spec.clone(), signing_key, i).await.with_context(|| format!("link {}", i + 1))?);
        }
        // Handlers installed before the first datagram: a signal at any time stops the vehicle.
        let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .context("installing the SIGTERM handler")?;
        let shutdown = async move {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = sigterm.recv() => {}
            }
        };
        eprintln!(
            "octosim: sysid {} flying {} at {}x, {} sensors, seed {}; links: {}",
            vehicle.sysid,
            vehicle.airframe.name,
            vehicle.speedup,
            if vehicle.sensors == vehicle::SensorMode::Ideal { "ideal" } else { "typical" },
            vehicle.seed,
            specs.iter().map(|l| format!("{l:?}")).collect::<Vec<_>>().join(", ")
        );
        let stopped = vehicle::run(vehicle, links, shutdown).await?;
        let c = &stopped.counters;
        eprintln!(
            "octosim: stopped at t = {:.3} s simulated; received frames {}, garbage datagrams {}, unsigned {}, bad signature {}, replayed {}",
            stopped.sim_s,
            c.iter().map(|c| c.frames).sum::<u64>(),
            c.iter().map(|c| c.garbage).sum::<u64>(),
            c.iter().map(|c| c.unsigned).sum::<u64>(),
            c.iter().map(|c| c.bad_signature).sum::<u64>(),
            c.iter().map(|c| c.replayed).sum::<u64>(),
        );
        Ok(())
    })
}
