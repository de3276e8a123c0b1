//! Telemetry: the snapshot the codec turns into messages, the streams of every link (default
//! rates, SET_MESSAGE_INTERVAL), one-off messages (REQUEST_MESSAGE), PING, TIMESYNC, the FTP NAK,
//! the routing of replies to their peers, and the tlog.

use super::commander::BatteryWarning;
use super::outputs::OUTPUTS;
use super::reply::{Client, Dest, Reply};
use super::sim::Sim;
use crate::estimator::{EstimatorStatus, SolutionFlags};
use crate::link::codec::telemetry::{can_send, message_interval, ping_reply, stream_payload, timesync_reply};
use crate::link::codec::{
    id, BatteryOut, CommandResult, GpsOut, Imu, Interval, LinkRequest, SensorHealth, Snapshot, Truth, VehicleCommand,
};
use crate::link::udp::Stream;
use crate::link::wire::{self, Payload};
use crate::math::{euler_rpy, Vec3};
use crate::physics::sensor_suite::GpsFix;
use crate::simulation::SensorMode;
use mavlink::dialects::common::{MavBatteryChargeState, MavMessage};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::time::{SystemTime, UNIX_EPOCH};

/// Default stream rates, Hz of simulated time (PX4's set, at lower rates).
pub const DEFAULT_RATES_HZ: [(u32, f64); 16] = [
    (id::HEARTBEAT, 1.0),
    (id::SYS_STATUS, 2.0),
    (id::SYSTEM_TIME, 1.0),
    (id::GPS_RAW_INT, 5.0),
    (id::ATTITUDE, 20.0),
    (id::ATTITUDE_QUATERNION, 10.0),
    (id::LOCAL_POSITION_NED, 20.0),
    (id::GLOBAL_POSITION_INT, 10.0),
    (id::SERVO_OUTPUT_RAW, 2.0),
    (id::MISSION_CURRENT, 1.0),
    (id::VFR_HUD, 4.0),
    (id::POSITION_TARGET_LOCAL_NED, 5.0),
    (id::POSITION_TARGET_GLOBAL_INT, 5.0),
    (id::BATTERY_STATUS, 1.0),
    (id::EXTENDED_SYS_STATE, 2.0),
    // PX4's "normal" (ground station) link rate.
    (id::ESTIMATOR_STATUS, 0.5),
];
/// What PX4's "onboard" link (the API link of its SITL, where MAVSDK and scripts talk) streams on
/// top, or faster: HIGHRES_IMU at 50 Hz, ESTIMATOR_STATUS at 1 Hz (mavlink_main.cpp,
/// MAVLINK_MODE_ONBOARD).
pub const ONBOARD_RATES_HZ: [(u32, f64); 2] = [(id::HIGHRES_IMU, 50.0), (id::ESTIMATOR_STATUS, 1.0)];
/// The link that streams PX4's onboard profile: the second of `LinkSpec::defaults` (the API link,
/// 14580+N → 14540+N, which PX4's SITL starts with `-m onboard`).
pub(super) const ONBOARD_LINK: usize = 1;
/// Float slack of a stream's due time against the step's time (a tenth of a microsecond), so that
/// streams of one rate leave in the same step however their times were summed.
const STEP_SLACK_S: f64 = 1e-7;
/// How long a sensor may stay silent before SYS_STATUS calls it unhealthy, s.
const SENSOR_TIMEOUT_S: f64 = 0.5;
/// How long after its last fix the GPS reports no fix, s.
pub(super) const GPS_TIMEOUT_S: f64 = 1.0;
/// HOME_POSITION is sent every 2 s (harmless, and clients that missed the request get it).
const HOME_INTERVAL_S: f64 = 2.0;
/// The shortest stream interval SET_MESSAGE_INTERVAL may ask, s.
const MIN_INTERVAL_S: f64 = 0.001;

/// The streams a new link starts with; `onboard`: PX4's onboard profile on top.
pub(super) fn default_streams(onboard: bool) -> Vec<Stream> {
    let mut streams: Vec<Stream> = DEFAULT_RATES_HZ
        .iter()
        .map(|&(message_id, hz)| Stream { message_id, interval_s: 1.0 / hz, next_s: 0.0 })
        .collect();
    if onboard {
        for &(message_id, hz) in &ONBOARD_RATES_HZ {
            let stream = Stream { message_id, interval_s: 1.0 / hz, next_s: 0.0 };
            match streams.iter_mut().find(|s| s.message_id == message_id) {
                Some(s) => *s = stream,
                None => streams.push(stream),
            }
        }
    }
    streams.push(Stream { message_id: id::HOME_POSITION, interval_s: HOME_INTERVAL_S, next_s: 0.0 });
    streams
}

pub(super) fn unix_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_micros() as u64).unwrap_or(0)
}

/// The signing clock (the wall clock: signatures are checked against real time).
pub(super) fn signing_now() -> u64 {
    wire::signing_time_10us(u128::from(unix_us()))
}

/// Appends one frame to the tlog (stops logging on the first write error).
pub(super) fn tlog_write(tlog: &mut Option<BufWriter<File>>, unix_us: u64, bytes: &[u8]) {
    if let Some(t) = tlog.as_mut() {
        if t.write_all(&unix_us.to_be_bytes()).and_then(|_| t.write_all(bytes)).is_err() {
            eprintln!("octosim: writing the --tlog failed; telemetry logging stopped");
            *tlog = None;
        }
    }
}

/// The fix an ideal GPS gives: the true position and velocity.
fn p_true_fix(s: &crate::physics::State) -> GpsFix {
    GpsFix { p_n_m: s.p_n_m, v_n_mps: s.v_n_mps() }
}

impl Sim {
    /// The telemetry snapshot of now: what the vehicle knows (the estimate, the battery monitor)
    /// for the ordinary streams, the true state for the ground-truth ones.
    pub fn snapshot(&self) -> Snapshot {
        let view = self.view();
        let c = &self.commander;
        let s = self.sim.state();
        let e = &self.estimate;
        let model = self.model();
        let n = model.rotor_count;
        let origin = c.origin();
        let (lat, lon, alt) = origin.from_ned(&e.p_n_m);
        let (true_lat, true_lon, true_alt) = origin.from_ned(&s.p_n_m);
        let (home_lat, home_lon, home_alt) = origin.from_ned(&c.home_n_m());
        let max = model.rotor_max_radps.max(1.0);
        let speeds = &s.rotor_speed_radps[..n];
        let (seq, total, mission_state) = c.snapshot_mission();
        let q = e.q_nb.quaternion();
        let q_true = s.q_nb.quaternion();
        let inputs = self.sim.inputs();
        let f_b_mps2 = model.specific_force_b(s, inputs);
        let truth = Truth {
            q_nb_wxyz: [q_true.w, q_true.i, q_true.j, q_true.k],
            rpy_rad: euler_rpy(&s.q_nb),
            w_b_radps: s.w_b_radps,
            v_n_mps: s.v_n_mps(),
            lat_deg: true_lat,
            lon_deg: true_lon,
            alt_amsl_m: true_alt,
            f_b_mps2,
        };
        let ideal = self.sim.config().sensors == SensorMode::Ideal;
        let spec = *self.sim.sensor_suite().spec();
        // The sensors' last values; ideal sensors (none simulated) read the truth.
        let last = self.sim.latest_readings();
        let imu = Imu {
            f_b_mps2: last.accel_b_mps2.filter(|_| !ideal).unwrap_or(f_b_mps2),
            w_b_radps: last.gyro_b_radps.filter(|_| !ideal).unwrap_or(s.w_b_radps),
            mag_b_gauss: last
                .mag_b_gauss
                .filter(|_| !ideal)
                .unwrap_or_else(|| s.q_nb.inverse_transform_vector(&Vec3::from(spec.field_n_gauss))),
            baro_alt_amsl_m: origin.alt_amsl_m - last.baro_alt_m.filter(|_| !ideal).map_or(s.p_n_m.z, |h| -h),
        };
        let now_s = self.sim.t_s();
        let fresh = |k: usize| ideal || now_s - self.sensor_seen_s[k] <= SENSOR_TIMEOUT_S;
        let gps_fix = if ideal { Some((now_s, p_true_fix(s))) } else { self.last_gps };
        let gps = match gps_fix.filter(|(t, _)| now_s - t <= GPS_TIMEOUT_S) {
            Some((_, fix)) => {
                let (lat_deg, lon_deg, alt_amsl_m) = origin.from_ned(&fix.p_n_m);
                GpsOut {
                    fix: true,
                    satellites: 16,
                    lat_deg,
                    lon_deg,
                    alt_amsl_m,
                    v_n_mps: fix.v_n_mps,
                    eph: 70,
                    epv: 90,
                    h_acc_m: spec.gps_horizontal_noise_m,
                    v_acc_m: spec.gps_vertical_noise_m,
                    vel_acc_mps: spec.gps_velocity_noise_mps,
                }
            }
            None => GpsOut { lat_deg: lat, lon_deg: lon, alt_amsl_m: alt, ..GpsOut::default() },
        };
        let health = SensorHealth { gyro: fresh(0), accel: fresh(1), mag: fresh(2), baro: fresh(3), gps: gps.fix };
        let estimator = self.sim.estimator_status().unwrap_or(EstimatorStatus {
            flags: SolutionFlags(
                SolutionFlags::ATTITUDE
                    | SolutionFlags::VELOCITY_HORIZ
                    | SolutionFlags::VELOCITY_VERT
                    | SolutionFlags::POS_HORIZ_REL
                    | SolutionFlags::POS_HORIZ_ABS
                    | SolutionFlags::POS_VERT_ABS
                    | SolutionFlags::PRED_POS_HORIZ_REL
                    | SolutionFlags::PRED_POS_HORIZ_ABS,
            ),
            gps_age_s: 0.0,
            ..EstimatorStatus::default()
        });
        let b = &self.battery;
        let battery = BatteryOut {
            voltage_v: b.voltage_v,
            current_a: b.current_a,
            consumed_mah: self.sim.battery().map(|battery| battery.drawn_mah()),
            remaining: b.remaining,
            monitor_ok: b.monitor_ok,
        };
        Snapshot {
            time_boot_ms: (self.sim_s() * 1000.0) as u32,
            time_unix_us: self.time_unix_us(),
            rotor_count: n,
            mode: c.mode(),
            armed: c.armed(),
            p_n_m: e.p_n_m,
            v_n_mps: e.v_n_mps,
            rpy_rad: euler_rpy(&e.q_nb),
            q_nb_wxyz: [q.w, q.i, q.j, q.k],
            w_b_radps: e.w_b_radps,
            lat_deg: lat,
            lon_deg: lon,
            alt_amsl_m: alt,
            home_lat_deg: home_lat,
            home_lon_deg: home_lon,
            home_alt_amsl_m: home_alt,
            home_p_n_m: c.home_n_m(),
            landed_state: c.landed_state(),
            prearm_ok: c.armed() || c.prearm(&view).is_ok(),
            battery,
            battery_charge_state: match c.battery_warning() {
                BatteryWarning::None => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                BatteryWarning::Low => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
                BatteryWarning::Critical => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL,
                BatteryWarning::Emergency => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY,
            },
            health,
            gps,
            estimator,
            geofence: c.geofence_enabled().then(|| !c.geofence_breached()),
            failsafe: c.failsafe_active(),
            throttle_pct: (100.0 * speeds.iter().sum::<f64>() / (n as f64 * max)) as u16,
            output_pwm: self
                .outputs
                .pwm_us
                .iter()
                .copied()
                .chain(
                    (OUTPUTS..n).map(|i| (1000.0 + 1000.0 * (inputs.rotor_cmd_radps[i] / max).clamp(0.0, 1.0)) as u16),
                )
                .collect(),
            mission_seq: seq,
            mission_total: total,
            mission_state,
            target: c.target_out(),
            sysid: self.sender.system_id,
            truth,
            imu,
        }
    }

    /// Queues every stream that is due onto its link's outgoing datagram, for every live peer.
    /// What is queued leaves at [`Sim::flush_links`]: the runner calls it after each batch of
    /// steps, so at real time every step's frames leave in that step, and a fast vehicle sends
    /// a few full datagrams per batch rather than one per step (most of its time was the kernel's,
    /// sending).
    pub(super) fn streams(&mut self) {
        let sim_s = self.sim_s();
        let due = self
            .links
            .iter()
            .any(|l| l.has_peers() && l.streams.iter().any(|s| s.interval_s > 0.0 && s.next_s <= sim_s + STEP_SLACK_S));
        if !due {
            return;
        }
        let snap = self.snapshot();
        let now = signing_now();
        let mut built: HashMap<u32, Option<Payload>> = HashMap::new();
        for li in 0..self.links.len() {
            if !self.links[li].has_peers() {
                continue;
            }
            for si in 0..self.links[li].streams.len() {
                let stream = self.links[li].streams[si];
                if stream.interval_s <= 0.0 || stream.next_s > sim_s + STEP_SLACK_S {
                    continue;
                }
                // Catch up without bursts: the next one is due one interval after now.
                let next = (stream.next_s + stream.interval_s).max(sim_s + stream.interval_s * 0.5);
                self.links[li].streams[si].next_s = next;
                let payload =
                    built.entry(stream.message_id).or_insert_with(|| stream_payload(stream.message_id, &snap));
                if let Some(payload) = payload {
                    let bytes = self.links[li].queue(self.sender, payload, now);
                    if li == 0 {
                        tlog_write(&mut self.tlog, snap.time_unix_us, &bytes);
                    }
                }
                if stream.message_id == id::BATTERY_STATUS {
                    // Every other battery of the system follows the vehicle's own, with its id.
                    for battery in &self.external_batteries {
                        let payload = Payload::of(&MavMessage::BATTERY_STATUS(battery.clone()));
                        let bytes = self.links[li].queue(self.sender, &payload, now);
                        if li == 0 {
                            tlog_write(&mut self.tlog, snap.time_unix_us, &bytes);
                        }
                    }
                }
            }
        }
    }

    /// Sends the waiting replies: to the one client through its link, or queued for every peer
    /// with the streams. Either way a link's frames leave in the order they were framed.
    pub(super) fn flush_replies(&mut self) {
        if self.replies.is_empty() {
            return;
        }
        let now = signing_now();
        let unix = self.time_unix_us();
        for reply in std::mem::take(&mut self.replies) {
            match reply.dest {
                Dest::All => {
                    for li in 0..self.links.len() {
                        let bytes = self.links[li].queue(self.sender, &reply.payload, now);
                        if li == 0 {
                            tlog_write(&mut self.tlog, unix, &bytes);
                        }
                    }
                }
                Dest::To(client) => {
                    let peer = client.peer;
                    let Some(link) = self.links.get_mut(peer.link) else { continue };
                    if let Some(bytes) = link.send_to(self.sender, &reply.payload, peer.peer, now) {
                        tlog_write(&mut self.tlog, unix, &bytes);
                    }
                }
            }
        }
    }

    /// Sends what every link has queued.
    pub fn flush_links(&mut self) {
        for link in &mut self.links {
            link.flush();
        }
    }

    /// A request about the link: streams, one-off messages, PING, TIMESYNC, FTP.
    pub(super) fn link_request(&mut self, from: Client, request: LinkRequest) {
        let to = (from.sysid, from.compid);
        match request {
            LinkRequest::Ping { seq, time_usec } => self.replies.push(Reply::to(from, ping_reply(seq, time_usec, to))),
            LinkRequest::Timesync { ts1 } => {
                let now_ns = (self.sim_s() * 1e9) as i64;
                self.replies.push(Reply::to(from, timesync_reply(now_ns, ts1, to)));
            }
            LinkRequest::Ftp(request) => self.ftp_request(from, request),
            LinkRequest::Command(command) => {
                let (result, reply) = self.link_command(from.peer.link, command.command);
                self.replies.push(Reply::to(from, command.ack(result, to)));
                if let Some(payload) = reply {
                    self.replies.push(Reply::to(from, payload));
                }
            }
        }
    }

    /// SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL and REQUEST_MESSAGE on link `link`: the result,
    /// and the message to send after the ACK.
    fn link_command(&mut self, link: usize, command: VehicleCommand) -> (CommandResult, Option<Payload>) {
        match command {
            VehicleCommand::SetMessageInterval { message_id, interval } => {
                if !id::STREAMABLE.contains(&message_id) {
                    return (CommandResult::Denied, None);
                }
                let onboard = link == ONBOARD_LINK;
                let default = ONBOARD_RATES_HZ
                    .iter()
                    .filter(|_| onboard)
                    .chain(&DEFAULT_RATES_HZ)
                    .find(|(m, _)| *m == message_id)
                    .map_or(0.0, |(_, hz)| 1.0 / hz);
                let interval_s = match interval {
                    Interval::Off => 0.0,
                    Interval::Default => default,
                    Interval::Us(us) => (us * 1e-6).max(MIN_INTERVAL_S),
                };
                // The first one at the next multiple of the interval: streams of one rate leave in
                // the same step (a client can pair SIM_STATE, which has no time, with ATTITUDE).
                let sim_s = self.sim_s();
                let next_s = if interval_s > 0.0 { (sim_s / interval_s - 1e-9).ceil() * interval_s } else { sim_s };
                let streams = &mut self.links[link].streams;
                match streams.iter_mut().find(|s| s.message_id == message_id) {
                    Some(s) => {
                        s.interval_s = interval_s;
                        s.next_s = next_s;
                    }
                    None => streams.push(Stream { message_id, interval_s, next_s }),
                }
                (CommandResult::Accepted, None)
            }
            VehicleCommand::GetMessageInterval { message_id } => {
                let interval_us = match self.links[link].streams.iter().find(|s| s.message_id == message_id) {
                    Some(s) if s.interval_s > 0.0 => (s.interval_s * 1e6) as i32,
                    Some(_) => -1,
                    None if can_send(message_id) => -1,
                    None => 0,
                };
                (CommandResult::Accepted, Some(message_interval(message_id as u16, interval_us)))
            }
            VehicleCommand::RequestMessage { message_id } => match stream_payload(message_id, &self.snapshot()) {
                Some(payload) => (CommandResult::Accepted, Some(payload)),
                None => (CommandResult::Unsupported, None),
            },
            _ => (CommandResult::Unsupported, None),
        }
    }
}
