//! The simulated vehicle between two wall-clock moments: one 1 ms [`Sim::step`] (commander,
//! autopilot, simulation, log, telemetry) and one datagram ([`Sim::on_datagram`]: the link accepts
//! it, the codec decodes it, and the one dispatch hands each request to whoever answers it).
//!
//! The vehicle flies through one [`Simulation`] (the type `scenario`, `sweep` and `tune` fly
//! through): physics in its wind and turbulence, the battery, the sensors and their failures, the
//! estimator. The commander and the autopilot know only what the estimator and the ESC telemetry
//! tell them; the truth goes to the log, SIM_STATE and HIL_STATE_QUATERNION.

use super::commander::{BatteryView, Commander, EstimateHealth, Event, Now, Target, Throttle, View};
use super::control::Controller;
use super::ftp::FtpServer;
use super::param_changes::ParamChanges;
use super::params::{self, Param, Params};
use super::recorder::Recorder;
use super::reply::{Client, Reply};
use super::{outputs, telemetry, Config, VehicleError};
use crate::autopilot::Estimate;
use crate::estimator::SolutionFlags;
use crate::flightlog::Sample;
use crate::link::codec::ftp::FtpRequest;
use crate::link::codec::{self, id, Inbound, WireValue};
use crate::link::udp::{Counters, Link};
use crate::link::wire::Sender;
use crate::math::{yaw_rad, Quat, Vec3};
use crate::physics::sensor_suite::GpsFix;
use crate::physics::{Model, State, DT_S, MAX_ROTORS};
use crate::simulation::{SimConfig, Simulation};
use mavlink::dialects::common::BATTERY_STATUS_DATA;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::time::Instant;

/// Rotor speed of an armed vehicle waiting on the ground, as a fraction of the hover speed.
const IDLE_FRACTION: f64 = 0.3;

/// The battery of an airframe without a `[battery]` table: a linear 30-minute battery that armed
/// time drains (voltage linear in the charge between these two).
const LINEAR_ENDURANCE_S: f64 = 1800.0;
const LINEAR_FULL_V: f64 = 16.8;
const LINEAR_EMPTY_V: f64 = 14.0;
/// Electrical to shaft power of the linear battery's motors (the `[battery]` default).
const LINEAR_EFFICIENCY: f64 = 0.7;

/// The estimator's 1σ accuracies below which its boot solution counts as settled, m (about 0.3 s
/// after boot with the typical sensors).
const SETTLED_HORIZONTAL_M: f64 = 0.2;
const SETTLED_VERTICAL_M: f64 = 0.3;

/// The simulation and its links.
pub struct Sim {
    /// The simulated vehicle: truth, sensors, estimator.
    pub(super) sim: Simulation,
    /// What the vehicle knows of itself: the latest estimate (before the estimator has
    /// initialised, the vehicle at rest where it boots).
    pub(super) estimate: Estimate,
    pub(super) estimate_health: EstimateHealth,
    /// The estimator's position solution has converged since boot.
    estimate_settled: bool,
    /// What the battery monitor reports.
    pub(super) battery: BatteryView,
    /// Armed time drained from the linear battery, s (airframes without `[battery]`).
    linear_drained_s: f64,
    /// The last GPS fix and its time, s (GPS_RAW_INT).
    pub(super) last_gps: Option<(f64, GpsFix)>,
    /// When gyro, accelerometer, magnetometer, barometer and GPS last delivered, s.
    pub(super) sensor_seen_s: [f64; 5],
    /// SIM_WIND_SPD, _DIR, _TURB as last applied to the model.
    wind_params: [f64; 3],
    /// The last target was one the autopilot flies (not Off or Idle).
    flying_target: bool,
    controller: Box<dyn Controller>,
    pub(super) commander: Commander,
    pub(super) links: Vec<Link>,
    steps: u64,
    pub(super) sender: Sender,
    /// Unix time at the start, µs (SYSTEM_TIME and the tlog count simulated time from it).
    pub(super) boot_unix_us: u64,
    wall_start: Instant,
    log: Option<Recorder>,
    pub(super) tlog: Option<BufWriter<File>>,
    /// Replies waiting to go out (sent at the end of every step and datagram).
    pub(super) replies: Vec<Reply>,
    idle_radps: f64,
    /// The collective throttle commanded in the last step.
    throttle: f64,
    /// The PWM outputs of the last step.
    pub(super) outputs: outputs::Outputs,
    step_error_reported: bool,
    /// MAVLink FTP's sessions.
    ftp: FtpServer,
    /// Parameters changed by clients, announced to every link as PX4 does.
    param_changes: ParamChanges,
    /// Batteries other components of this system report (BATTERY_STATUS), by id, in the order
    /// they first came; re-sent with the vehicle's own in its BATTERY_STATUS stream.
    pub(super) external_batteries: Vec<BATTERY_STATUS_DATA>,
}

/// How many batteries besides its own the vehicle keeps (PX4 has four battery slots).
const EXTERNAL_BATTERIES: usize = 3;

impl Sim {
    pub fn new(config: &Config, controller: Box<dyn Controller>, links: Vec<Link>) -> Result<Sim, VehicleError> {
        let model = Model::try_from(&config.airframe)?;
        let commander = Commander::new(Params::new(config.sysid, controller.params()), config.home);
        let mut links = links;
        for (i, link) in links.iter_mut().enumerate() {
            // A link's place in this list is how replies find it (whatever it was bound as).
            link.index = i;
            link.streams = telemetry::default_streams(i == telemetry::ONBOARD_LINK);
        }
        let log_error = |what: &'static str, path: &std::path::Path| {
            let file = path.display().to_string();
            move |source| VehicleError::Log { what, file, source }
        };
        let log = match &config.log {
            Some(path) => {
                Some(Recorder::create(path, &model, config, commander.params()).map_err(log_error("--log", path))?)
            }
            None => None,
        };
        let tlog = match &config.tlog {
            Some(path) => Some(BufWriter::new(File::create(path).map_err(log_error("--tlog", path))?)),
            None => None,
        };
        let state = State::at_rest(Vec3::zeros(), 0.0, model.gear_height_m);
        let idle_radps = IDLE_FRACTION * model.hover_speed_radps();
        let sim_config = SimConfig { constant_vbat_v: LINEAR_FULL_V, ..SimConfig::new(config.sensors, config.seed) };
        let sim = Simulation::new(&model, state, &sim_config, DT_S);
        let estimate = Estimate {
            t_s: 0.0,
            p_n_m: state.p_n_m,
            v_n_mps: Vec3::zeros(),
            q_nb: Quat::identity(),
            w_b_radps: Vec3::zeros(),
        };
        let mut vehicle = Sim {
            sim,
            estimate,
            estimate_health: EstimateHealth::NONE,
            estimate_settled: false,
            battery: BatteryView::FULL,
            linear_drained_s: 0.0,
            last_gps: None,
            sensor_seen_s: [0.0; 5],
            wind_params: [0.0; 3],
            flying_target: false,
            controller,
            commander,
            links,
            steps: 0,
            sender: Sender { system_id: config.sysid, component_id: 1 },
            boot_unix_us: telemetry::unix_us(),
            wall_start: Instant::now(),
            log,
            tlog,
            replies: Vec::new(),
            idle_radps,
            throttle: 0.0,
            outputs: outputs::Outputs { pwm_us: [0; outputs::OUTPUTS], rotor_cmd_radps: [0.0; MAX_ROTORS] },
            step_error_reported: false,
            ftp: FtpServer::default(),
            param_changes: ParamChanges::default(),
            external_batteries: Vec::new(),
        };
        vehicle.wind_params_from_model();
        vehicle.sense();
        Ok(vehicle)
    }

    /// SIM_WIND_SPD, _DIR, _TURB start from the airframe's wind (zero when its `wind` effect is
    /// off).
    fn wind_params_from_model(&mut self) {
        let m = self.sim.model();
        let (speed_mps, from_deg, turbulence_mps) = if m.effects.wind {
            let (speed, from) = crate::physics::wind::speed_and_from_deg(&m.wind_n_mps);
            (speed, from, m.turbulence_mps)
        } else {
            (0.0, 0.0, 0.0)
        };
        let p = self.commander.params_mut();
        for (param, value) in [
            (Param::SIM_WIND_SPD, speed_mps),
            (Param::SIM_WIND_DIR, from_deg.rem_euclid(360.0)),
            (Param::SIM_WIND_TURB, turbulence_mps),
        ] {
            // Clamped into the parameter's range (an airframe may blow harder than 50 m/s).
            let d = param.def();
            let _ = p.set(param, value.clamp(d.min, d.max));
        }
        self.wind_params = self.wind_param_values();
    }

    fn wind_param_values(&self) -> [f64; 3] {
        let p = self.commander.params();
        [p.get(Param::SIM_WIND_SPD), p.get(Param::SIM_WIND_DIR), p.get(Param::SIM_WIND_TURB)]
    }

    /// A PARAM_SET of SIM_WIND_SPD, _DIR or _TURB reaches the simulation for the next step: the
    /// mean wind (its vertical part stays the airframe's), the turbulence, and the `wind` effect
    /// (on while either is above zero).
    fn apply_wind_params(&mut self) {
        let values = self.wind_param_values();
        if values == self.wind_params {
            return;
        }
        self.wind_params = values;
        let [speed_mps, from_deg, turbulence_mps] = values;
        let m = self.sim.model_mut();
        let mean = crate::physics::wind::mean_wind_n_mps(speed_mps, from_deg);
        m.wind_n_mps = Vec3::new(mean.x, mean.y, m.wind_n_mps.z);
        m.turbulence_mps = turbulence_mps;
        m.effects.wind = speed_mps > 0.0 || turbulence_mps > 0.0;
    }

    pub(super) fn model(&self) -> &Model {
        self.sim.model()
    }

    /// Takes in what the sensors said in the last step: the estimate and its health, the ESC
    /// telemetry (to the autopilot's rotor monitor), the battery monitor, the GPS fix.
    fn sense(&mut self) {
        let readings = *self.sim.readings();
        if let Some(esc) = readings.esc_radps {
            self.controller.sense_rotors(&esc);
        }
        if let Some(fix) = readings.gps {
            self.last_gps = Some((readings.t_s, fix));
        }
        let delivered = [
            readings.gyro_b_radps.is_some(),
            readings.accel_b_mps2.is_some(),
            readings.mag_b_gauss.is_some(),
            readings.baro_alt_m.is_some(),
            readings.gps.is_some(),
        ];
        for (seen, delivered) in self.sensor_seen_s.iter_mut().zip(delivered) {
            if delivered {
                *seen = readings.t_s;
            }
        }
        match self.sim.estimate() {
            Some(estimate) => {
                self.estimate = estimate;
                self.estimate_health = match self.sim.estimator() {
                    Some(ekf) => {
                        let status = ekf.status();
                        // The boot's convergence, once (PX4's EKF2 uses GPS only after its
                        // start-up checks): a vehicle armed on the first fix would take off from
                        // where that one noisy fix put it.
                        self.estimate_settled |= status.pos_horiz_accuracy_m <= SETTLED_HORIZONTAL_M
                            && status.pos_vert_accuracy_m <= SETTLED_VERTICAL_M;
                        let flags = status.flags;
                        EstimateHealth {
                            attitude_ok: flags.has(SolutionFlags::ATTITUDE),
                            horizontal_ok: ekf.horizontal_ok() && self.estimate_settled,
                            vertical_ok: flags.has(SolutionFlags::POS_VERT_ABS) && self.estimate_settled,
                        }
                    }
                    None => EstimateHealth::GOOD,
                };
            }
            None => self.estimate_health = EstimateHealth::NONE,
        }
        self.battery = if self.model().battery.is_some() {
            match self.sim.battery() {
                Some(b) => BatteryView {
                    voltage_v: b.voltage_v(),
                    current_a: b.current_a(),
                    remaining: b.state_of_charge(),
                    monitor_ok: true,
                },
                None => BatteryView { monitor_ok: false, ..self.battery },
            }
        } else {
            let remaining = (1.0 - self.linear_drained_s / LINEAR_ENDURANCE_S).clamp(0.0, 1.0);
            let voltage_v = LINEAR_EMPTY_V + (LINEAR_FULL_V - LINEAR_EMPTY_V) * remaining;
            self.sim.set_supply_v(voltage_v);
            let power_w = self.model().shaft_power_w(&self.sim.state().rotor_speed_radps) / LINEAR_EFFICIENCY;
            let monitor_ok = self.sim.battery_monitor_ok();
            if monitor_ok {
                BatteryView { voltage_v, current_a: power_w / voltage_v, remaining, monitor_ok }
            } else {
                BatteryView { monitor_ok, ..self.battery }
            }
        };
    }

    /// Simulated time, s.
    pub fn sim_s(&self) -> f64 {
        self.steps as f64 * DT_S
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn now(&self) -> Now {
        Now { sim_s: self.sim_s(), link_s: self.wall_start.elapsed().as_secs_f64() }
    }

    /// What the commander knows: the estimate, the battery monitor, the estimator's health. The
    /// ground contact is the physics' (what the landing gear's weight-on-wheels would say).
    pub(super) fn view(&self) -> View {
        let e = &self.estimate;
        View {
            p_n_m: e.p_n_m,
            v_n_mps: e.v_n_mps,
            yaw_rad: yaw_rad(&e.q_nb),
            w_b_radps: e.w_b_radps,
            on_ground: self.sim.state().on_ground,
            healthy: e.is_finite(),
            throttle: Throttle { now: self.throttle, ..self.controller.throttle() },
            battery: self.battery,
            estimate: self.estimate_health,
            motor_failures: self.controller.detected_rotors(),
            gnss_p_n_m: self.gnss_p_n_m(),
        }
    }

    /// The GNSS position the geofence may read: the last fix while fresh (ideal sensors: the
    /// truth, as their GPS_RAW_INT).
    fn gnss_p_n_m(&self) -> Option<Vec3> {
        if self.sim.config().sensors == crate::simulation::SensorMode::Ideal {
            return Some(self.sim.state().p_n_m);
        }
        let now_s = self.sim.t_s();
        self.last_gps.filter(|(t, _)| now_s - t <= super::telemetry::GPS_TIMEOUT_S).map(|(_, fix)| fix.p_n_m)
    }

    /// One 1 ms step: commander, autopilot, simulation, log, streams.
    pub fn step(&mut self) {
        let now = self.now();
        let view = self.view();
        let tick = self.commander.tick(now, DT_S, &view, &mut self.replies);
        self.on_events(&tick.events);
        let was_flying = std::mem::replace(
            &mut self.flying_target,
            matches!(tick.target, Target::Fly { .. } | Target::Altitude(_) | Target::Attitude { .. }),
        );
        let n = self.model().rotor_count;
        let rotor_max_radps = self.model().rotor_max_radps;
        let mut cmd = [0.0; MAX_ROTORS];
        match tick.target {
            Target::Off => self.throttle = 0.0,
            Target::Idle => {
                if was_flying {
                    // Landed (or about to be): integrators and reference start afresh, as PX4's
                    // controllers reset theirs on the ground.
                    self.controller.reset();
                }
                cmd[..n].fill(self.idle_radps);
                self.throttle = self.idle_radps / rotor_max_radps;
            }
            Target::Fly { .. } | Target::Altitude(_) | Target::Attitude { .. } => {
                self.controller.configure(self.commander.params());
                cmd = self.controller.update(&tick.target, &self.estimate, DT_S);
                for c in &mut cmd[..n] {
                    if !c.is_finite() {
                        *c = 0.0;
                    }
                }
                self.throttle = self.controller.throttle().now;
            }
        }
        self.outputs = outputs::drive(
            self.commander.params(),
            self.commander.armed(),
            &cmd,
            n,
            rotor_max_radps,
            &self.commander.actuator_set(),
        );
        let stopped = (0..n)
            .filter(|&i| self.sim.inputs().rotor_faults.0[i] == crate::physics::RotorFault::Off)
            .fold(0u16, |mask, i| mask | 1 << i);
        self.outputs.cut(self.commander.params(), stopped);
        let cmd = self.outputs.rotor_cmd_radps;
        // The log row of this instant: the true state now (the flight as it happened, whatever
        // the estimator made of it) and the command given now (the motors are asked for it from
        // now on, through the actuator delay).
        if let Some(log) = self.log.as_mut() {
            let sample = Sample::ideal(self.sim.model(), self.sim.state(), &cmd[..n], self.sim.inputs().vbat_v);
            if log.record(&sample, &self.commander, &tick.target, self.battery.remaining).is_err() {
                eprintln!("octosim: writing the --log failed; logging stopped");
                self.log = None;
            }
        }
        if let Err(e) = self.sim.step(&cmd) {
            // Never crash: terminate, put the vehicle back on the ground, disarmed.
            if !self.step_error_reported {
                self.step_error_reported = true;
                eprintln!("octosim: physics step failed: {e}; vehicle reset to the ground");
            }
            self.commander.terminate(Some("Physics diverged: vehicle reset"), &mut self.replies);
            let p = self.sim.state().p_n_m;
            let p = if p.iter().all(|c| c.is_finite()) { p } else { Vec3::zeros() };
            self.sim.reset_to_ground(p);
            // At rest on the ground with the rotors stopped the step cannot fail; it keeps the
            // simulation's clock with the vehicle's.
            if let Err(e) = self.sim.step(&[0.0; MAX_ROTORS]) {
                eprintln!("octosim: physics step failed again after the reset: {e}");
            }
        }
        self.steps += 1;
        if self.commander.armed() {
            self.linear_drained_s += DT_S;
        }
        self.sense();
        for i in self.param_changes.due(self.sim_s()) {
            self.replies.push(Reply::all(self.commander.params().payload(i)));
        }
        self.flush_replies();
        self.streams();
    }

    /// What the rest of the vehicle does when the commander reports something.
    fn on_events(&mut self, events: &[Event]) {
        for event in events {
            match event {
                Event::Armed => self.controller.reset(),
                Event::HomeMoved => {
                    if let Some(home) = codec::telemetry::stream_payload(id::HOME_POSITION, &self.snapshot()) {
                        self.replies.push(Reply::all(home));
                    }
                }
                Event::FailureInjected(failure) => {
                    // The commander accepted it as PX4 does; a motor this airframe lacks fails
                    // nothing.
                    if let Err(e) = self.sim.inject(failure) {
                        eprintln!("octosim: failure injection: {e}");
                    }
                }
                Event::Disarmed | Event::ModeChanged(_) | Event::TookOff | Event::Landed | Event::Terminated => {}
            }
        }
    }

    /// A datagram from `addr` on link `link`.
    pub fn on_datagram(&mut self, link: usize, addr: SocketAddr, data: &[u8]) {
        let accepted = self.links[link].accept(addr, data, telemetry::signing_now());
        let Some(peer) = accepted.from else { return };
        let unix = self.time_unix_us();
        telemetry::tlog_write(&mut self.tlog, unix, data);
        for frame in accepted.frames {
            if frame.system_id == self.sender.system_id && frame.component_id == self.sender.component_id {
                continue; // our own echo (a loop in someone's router)
            }
            self.forward(link, &frame);
            let Some(inbound) = codec::decode(&frame, self.sender.system_id, self.sender.component_id) else {
                continue;
            };
            let from = Client { peer, sysid: frame.system_id, compid: frame.component_id };
            match inbound {
                Inbound::Vehicle(request) => {
                    let view = self.view();
                    let events = self.commander.handle(self.now(), from, request, &view, &mut self.replies);
                    self.on_events(&events);
                }
                Inbound::Param(request) => {
                    let changed = params::serve(
                        self.commander.params_mut(),
                        self.controller.as_mut(),
                        from,
                        request,
                        &mut self.replies,
                    );
                    if let Some(i) = changed {
                        self.param_changes.changed(i, self.sim_s());
                    }
                    self.apply_wind_params();
                    if let Some(log) = self.log.as_mut() {
                        if log.params_changed(self.commander.params()).is_err() {
                            eprintln!("octosim: writing the --log failed; logging stopped");
                            self.log = None;
                        }
                    }
                }
                Inbound::Link(request) => self.link_request(from, request),
                Inbound::Battery(battery) => self.external_battery(battery),
                Inbound::Other(_) => {}
            }
        }
        self.flush_replies();
    }

    /// Keeps another component's battery report: replaces the one of the same id, or takes a free
    /// slot (a battery that finds none is not reported).
    fn external_battery(&mut self, battery: BATTERY_STATUS_DATA) {
        let kept = &mut self.external_batteries;
        if let Some(slot) = kept.iter().position(|b| b.id == battery.id) {
            kept[slot] = battery;
        } else if kept.len() < EXTERNAL_BATTERIES {
            kept.push(battery);
        }
    }

    /// Whether link `link` forwards (MAV_0_FORWARD the ground-station link, MAV_1_FORWARD the API
    /// link, MAV_2_FORWARD every `--link`).
    fn forwarding(&self, link: usize) -> bool {
        let param = match link {
            0 => Param::MAV_0_FORWARD,
            1 => Param::MAV_1_FORWARD,
            _ => Param::MAV_2_FORWARD,
        };
        self.commander.params().int(param) == 1
    }

    /// PX4's forwarding: a frame that arrived on a forwarding link and is not addressed to this
    /// autopilot alone (target system and component both ours) goes, unchanged, to the peers of
    /// every other forwarding link; HEARTBEATs only while MAV_HB_FORW_EN is 1.
    fn forward(&mut self, link: usize, frame: &crate::link::wire::Frame) {
        if !self.forwarding(link) {
            return;
        }
        let (target_system, target_component) = frame.targets();
        if target_system == self.sender.system_id && target_component == self.sender.component_id {
            return;
        }
        if frame.message_id == id::HEARTBEAT && self.commander.params().int(Param::MAV_HB_FORW_EN) != 1 {
            return;
        }
        for other in 0..self.links.len() {
            if other != link && self.forwarding(other) {
                self.links[other].forward(&frame.raw);
            }
        }
    }

    /// A MAVLink FTP request: the answers go back to `from`; a finished upload of the parameter
    /// file sets its parameters as PARAM_SETs would (each change announced to every link).
    pub(super) fn ftp_request(&mut self, from: Client, request: FtpRequest) {
        let to = (from.sysid, from.compid);
        let outcome = self.ftp.handle(to, &request, self.commander.params());
        if let Some(entries) = outcome.params_uploaded {
            for entry in entries {
                let param_type = match entry.kind {
                    codec::ParamType::Int32 => codec::ParamType::Int32.code(),
                    codec::ParamType::Real32 => codec::ParamType::Real32.code(),
                };
                let value = WireValue { value: f32::from_bits(entry.bits), param_type };
                let before = self.commander.params().index_of(&entry.name).map(|i| self.commander.params().value(i));
                match params::set(self.commander.params_mut(), self.controller.as_mut(), &entry.name, value) {
                    Ok(i) => {
                        if before != Some(self.commander.params().value(i)) {
                            self.param_changes.changed(i, self.sim_s());
                        }
                    }
                    Err(why) => self.replies.push(Reply::all(codec::telemetry::statustext(
                        mavlink::dialects::common::MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("param.pck: {why}"),
                    ))),
                }
            }
            if let Some(log) = self.log.as_mut() {
                if log.params_changed(self.commander.params()).is_err() {
                    eprintln!("octosim: writing the --log failed; logging stopped");
                    self.log = None;
                }
            }
        }
        for response in outcome.responses {
            self.replies.push(Reply::to(from, response.payload(to)));
        }
    }

    /// Unix time of the simulated now, µs.
    pub(super) fn time_unix_us(&self) -> u64 {
        self.boot_unix_us + (self.sim_s() * 1e6) as u64
    }

    /// Writes out the logs (on exit).
    pub fn finish(&mut self) -> Result<(), VehicleError> {
        use std::io::Write;
        self.flush_links();
        let flush_error = |what: &'static str| move |source| VehicleError::Flush { what, source };
        if let Some(log) = self.log.as_mut() {
            log.flush().map_err(flush_error("--log"))?;
        }
        if let Some(t) = self.tlog.as_mut() {
            t.flush().map_err(flush_error("--tlog"))?;
        }
        Ok(())
    }

    pub fn link_sockets(&self) -> Vec<std::sync::Arc<tokio::net::UdpSocket>> {
        self.links.iter().map(|l| l.socket.clone()).collect()
    }

    /// Receive counters of every link.
    pub fn counters(&self) -> Vec<Counters> {
        self.links.iter().map(|l| l.counters).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::Airframe;
    use crate::link::codec::{Command, Request, VehicleCommand};
    use crate::link::PeerId;

    /// A vehicle without links, logging to `log`, typical sensors seeded by `seed`.
    fn vehicle(seed: u64, log: &std::path::Path) -> Sim {
        let config = Config { log: Some(log.to_path_buf()), seed, ..Config::new(Airframe::falcon_v5(), 1) };
        let controller = super::super::control::for_airframe(&config.airframe).unwrap();
        Sim::new(&config, controller, Vec::new()).unwrap()
    }

    fn command(sim: &mut Sim, command: VehicleCommand) {
        let gcs = Client { peer: PeerId { link: 0, peer: 0 }, sysid: 255, compid: 190 };
        let view = sim.view();
        let events =
            sim.commander.handle(sim.now(), gcs, Request::Command(Command::new(command)), &view, &mut sim.replies);
        sim.on_events(&events);
    }

    fn set(sim: &mut Sim, param: Param, value: f64) {
        sim.commander.params_mut().set(param, value).unwrap();
        sim.apply_wind_params();
    }

    /// Arms at 0.6 s, takes off at 0.7 s, hovers in 8 m/s of wind with 2 m/s of turbulence, loses
    /// rotor 3 at 8 s; returns the `--log` CSV of 15 s.
    fn fly(seed: u64, name: &str) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("octosim-sim-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("log.csv");
        let mut sim = vehicle(seed, &log);
        set(&mut sim, Param::SIM_WIND_SPD, 8.0);
        set(&mut sim, Param::SIM_WIND_TURB, 2.0);
        sim.commander.params_mut().set(Param::SYS_FAILURE_EN, 1.0).unwrap();
        for k in 0..15_000 {
            match k {
                600 => command(&mut sim, VehicleCommand::Arm { force: false }),
                700 => command(&mut sim, VehicleCommand::Takeoff { altitude: None, yaw_deg: None }),
                8_000 => {
                    let failure = crate::simulation::Failure {
                        unit: crate::simulation::FailureUnit::Motor,
                        instance: 3,
                        kind: crate::simulation::FailureKind::Off,
                    };
                    command(&mut sim, VehicleCommand::InjectFailure(Some(failure)));
                }
                _ => {}
            }
            sim.step();
        }
        assert!(sim.commander.armed(), "armed and flying");
        assert!(sim.sim.state().p_n_m.z < -2.0, "airborne at {:?}", sim.sim.state().p_n_m);
        assert_eq!(sim.sim.inputs().rotor_faults.0[2], crate::physics::RotorFault::Off, "rotor 3 failed");
        sim.finish().unwrap();
        let bytes = std::fs::read(&log).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    }

    #[test]
    fn the_same_seed_and_commands_give_the_same_flight_bit_for_bit() {
        let a = fly(7, "a");
        let b = fly(7, "b");
        assert!(a.len() > 1_000_000, "15 000 rows logged");
        assert!(a == b, "two flights with seed 7 differ");
        let c = fly(8, "c");
        assert!(a != c, "another seed, other noise: another flight");
    }

    #[test]
    fn the_autopilot_flies_the_estimate_and_the_battery_drains_the_cell_model() {
        let dir = std::env::temp_dir().join(format!("octosim-sim-{}-estimate", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut sim = vehicle(3, &dir.join("log.csv"));
        assert!(!sim.view().estimate.horizontal_ok, "not on the first fix");
        for _ in 0..500 {
            sim.step();
        }
        assert!(sim.view().estimate.horizontal_ok, "settled within half a second");
        command(&mut sim, VehicleCommand::Arm { force: false });
        command(&mut sim, VehicleCommand::Takeoff { altitude: None, yaw_deg: None });
        for _ in 0..10_000 {
            sim.step();
        }
        let truth = sim.sim.state().p_n_m;
        let view = sim.view();
        assert!(view.p_n_m != truth, "the view is the estimate, not the truth");
        assert!((view.p_n_m - truth).norm() < 0.5, "estimate {:?} vs truth {truth:?}", view.p_n_m);
        let b = view.battery;
        assert!(b.monitor_ok && b.remaining < 1.0 && b.remaining > 0.95, "{b:?}");
        assert!(b.current_a > 10.0 && b.voltage_v < 16.8 && b.voltage_v > 14.0, "hover draws current: {b:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
