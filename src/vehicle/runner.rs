//! The runner: the one place that turns wall-clock time into simulated time. Fixed-step lockstep:
//! simulated time advances in 1 ms steps, as many as `speedup × wall time` allows; everything
//! inside (streams, timeouts, `time_boot_ms`) reads simulated time. Only the signing timestamps
//! and protocol retries read the wall clock. The caller binds the links and says when to stop.

use super::sim::Sim;
use super::{Config, VehicleError};
use crate::link::udp::Link;
use crate::physics::DT_S;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// How a run ended: the simulated time reached and the receive counters of every link.
#[derive(Debug, Clone, PartialEq)]
pub struct Stopped {
    pub sim_s: f64,
    pub counters: Vec<crate::link::udp::Counters>,
}

/// Runs the vehicle on `links` (bound by the caller) until `shutdown` completes; the logs are
/// flushed before it returns.
pub async fn run(
    config: Config,
    links: Vec<Link>,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<Stopped, VehicleError> {
    config.validate()?;
    let controller = super::control::for_airframe(&config.airframe)?;
    let mut sim = Sim::new(&config, controller, links)?;
    // Room for a burst of a few thousand datagrams; beyond that a flood is dropped here.
    let (tx, mut rx) = tokio::sync::mpsc::channel::<(usize, SocketAddr, Vec<u8>)>(8192);
    let mut receivers = Vec::new();
    for (i, socket) in sim.link_sockets().into_iter().enumerate() {
        let tx = tx.clone();
        receivers.push(tokio::spawn(async move {
            let mut buf = vec![0u8; 65_536];
            loop {
                match socket.recv_from(&mut buf).await {
                    Ok((n, addr)) => {
                        // A full queue means a flood: drop rather than stall the simulation.
                        if let Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) =
                            tx.try_send((i, addr, buf[..n].to_vec()))
                        {
                            break;
                        }
                    }
                    Err(_) => tokio::time::sleep(Duration::from_millis(1)).await,
                }
            }
        }));
    }
    drop(tx);
    tokio::pin!(shutdown);
    let start = Instant::now();
    let step_wall = Duration::from_secs_f64(DT_S / config.speedup);
    loop {
        while let Ok((link, addr, data)) = rx.try_recv() {
            sim.on_datagram(link, addr, &data);
        }
        let due = (start.elapsed().as_secs_f64() * config.speedup / DT_S) as u64;
        let batch_until = Instant::now() + Duration::from_millis(10);
        let mut k = 0u32;
        while sim.steps() < due {
            sim.step();
            k += 1;
            if k.is_multiple_of(32) && Instant::now() > batch_until {
                break; // let the network in
            }
        }
        sim.flush_links();
        let next = start + step_wall.mul_f64((sim.steps() + 1) as f64);
        // Behind (flat out): only look at the network, do not sleep.
        let wake =
            if sim.steps() < due { Instant::now() } else { next.max(Instant::now() + Duration::from_micros(500)) };
        tokio::select! {
            biased;
            _ = &mut shutdown => break,
            received = rx.recv() => {
                if let Some((link, addr, data)) = received {
                    sim.on_datagram(link, addr, &data);
                }
            }
            _ = tokio::time::sleep_until(wake.into()) => {}
        }
    }
    for receiver in receivers {
        receiver.abort();
    }
    sim.finish()?;
    Ok(Stopped { sim_s: sim.sim_s(), counters: sim.counters() })
}
