//! The simulated vehicle between two wall-clock moments: one 1 ms [`Sim::step`] (commander,
//! autopilot, physics, log, telemetry) and one datagram ([`Sim::on_datagram`]: the link accepts
//! it, the codec decodes it, and the one dispatch hands each request to whoever answers it).

use super::commander::{BatteryView, Commander, EstimateHealth, Event, Now, Target, Throttle, View};
use super::control::Controller;
use super::ftp::FtpServer;
use super::params::{self, Param, Params};
use super::recorder::Recorder;
use super::reply::{Client, Reply};
use super::{outputs, telemetry, Config, VehicleError};
use crate::flightlog::Sample;
use crate::link::codec::ftp::FtpRequest;
use crate::link::codec::{self, id, Inbound, WireValue};
use crate::link::udp::{Counters, Link};
use crate::link::wire::Sender;
use crate::math::{euler_rpy, Vec3};
use crate::physics::{self, Inputs, Model, State, DT_S, MAX_ROTORS};
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::time::Instant;

/// Rotor speed of an armed vehicle waiting on the ground, as a fraction of the hover speed.
const IDLE_FRACTION: f64 = 0.3;

/// The simulation and its links.
pub struct Sim {
    pub(super) model: Model,
    pub(super) state: State,
    pub(super) inputs: Inputs,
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
    /// The actuator's pure delay (`[rotors] actuator_delay_s`) between command and motor.
    delay: physics::CommandDelay,
    /// MAVLink FTP's sessions.
    ftp: FtpServer,
}

impl Sim {
    pub fn new(config: &Config, controller: Box<dyn Controller>, links: Vec<Link>) -> Result<Sim, VehicleError> {
        let model = Model::try_from(&config.airframe)?;
        let commander = Commander::new(Params::new(config.sysid, controller.params()), config.home);
        let mut links = links;
        for (i, link) in links.iter_mut().enumerate() {
            // A link's place in this list is how replies find it (whatever it was bound as).
            link.index = i;
            link.streams = telemetry::default_streams();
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
        let delay = physics::CommandDelay::new(model.actuator_delay_s, [0.0; MAX_ROTORS]);
        Ok(Sim {
            inputs: Inputs::from_speeds(&[], commander.battery_v()),
            model,
            state,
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
            delay,
            ftp: FtpServer::default(),
        })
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

    pub(super) fn view(&self) -> View {
        View {
            p_n_m: self.state.p_n_m,
            v_n_mps: self.state.v_n_mps(),
            yaw_rad: euler_rpy(&self.state.q_nb).z,
            w_b_radps: self.state.w_b_radps,
            on_ground: self.state.on_ground,
            healthy: self.state.is_finite(),
            throttle: Throttle { now: self.throttle, ..self.controller.throttle() },
            battery: BatteryView {
                voltage_v: self.commander.battery_v(),
                current_a: 0.0,
                remaining: self.commander.battery_remaining_pct() / 100.0,
                monitor_ok: true,
            },
            // The vehicle flies on the true state.
            estimate: EstimateHealth { attitude_ok: true, horizontal_ok: true, vertical_ok: true },
        }
    }

    /// One 1 ms step: commander, autopilot, physics, log, streams.
    pub fn step(&mut self) {
        let now = self.now();
        let view = self.view();
        let tick = self.commander.tick(now, DT_S, &view, &mut self.replies);
        self.on_events(&tick.events);
        let n = self.model.rotor_count;
        let mut cmd = [0.0; MAX_ROTORS];
        match tick.target {
            Target::Off => self.throttle = 0.0,
            Target::Idle => {
                cmd[..n].fill(self.idle_radps);
                self.throttle = self.idle_radps / self.model.rotor_max_radps;
            }
            Target::Fly { .. } | Target::Altitude(_) | Target::Attitude { .. } => {
                cmd = self.controller.update(&tick.target, &self.state, DT_S);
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
            self.model.rotor_max_radps,
            &self.commander.actuator_set(),
        );
        let cmd = self.outputs.rotor_cmd_radps;
        self.inputs = Inputs { rotor_cmd_radps: cmd, vbat_v: self.commander.battery_v(), ..self.inputs };
        // The log row of this instant: the state now and the command given now (the motors are
        // asked for it from now on, through the actuator delay).
        if let Some(log) = self.log.as_mut() {
            let sample = Sample::ideal(&self.model, &self.state, &cmd[..n], self.inputs.vbat_v);
            if log.record(&sample, &self.commander, &tick.target).is_err() {
                eprintln!("octosim: writing the --log failed; logging stopped");
                self.log = None;
            }
        }
        let applied = Inputs { rotor_cmd_radps: self.delay.apply(now.sim_s, cmd), ..self.inputs };
        match physics::step(&self.model, &self.state, &applied, DT_S) {
            Ok(next) => self.state = next,
            Err(e) => {
                // Never crash: terminate, put the vehicle back on the ground, disarmed.
                if !self.step_error_reported {
                    self.step_error_reported = true;
                    eprintln!("octosim: physics step failed: {e}; vehicle reset to the ground");
                }
                self.commander.terminate(Some("Physics diverged: vehicle reset"), &mut self.replies);
                let p = self.state.p_n_m;
                let p = if p.iter().all(|c| c.is_finite()) { p } else { Vec3::zeros() };
                self.state = State::at_rest(Vec3::new(p.x, p.y, 0.0), 0.0, self.model.gear_height_m);
                self.state.t_s = now.sim_s + DT_S;
            }
        }
        self.steps += 1;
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
                    params::serve(
                        self.commander.params_mut(),
                        self.controller.as_mut(),
                        from,
                        request,
                        &mut self.replies,
                    );
                    if let Some(log) = self.log.as_mut() {
                        if log.params_changed(self.commander.params()).is_err() {
                            eprintln!("octosim: writing the --log failed; logging stopped");
                            self.log = None;
                        }
                    }
                }
                Inbound::Link(request) => self.link_request(from, request),
                Inbound::Other(_) => {}
            }
        }
        self.flush_replies();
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
    /// file sets its parameters as PARAM_SETs would (each change broadcast as a PARAM_VALUE).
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
                match params::set(self.commander.params_mut(), self.controller.as_mut(), &entry.name, value) {
                    Ok(i) => self.replies.push(Reply::all(self.commander.params().payload(i))),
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
