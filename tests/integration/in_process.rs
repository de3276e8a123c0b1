//! The vehicle run in-process (`octosim::vehicle::run` with a link on 127.0.0.1:0 and a shutdown
//! channel), driven by the `mavlink` crate as the client: the MAVLink surface in fast Rust tests,
//! beside the real pymavlink, MAVSDK and MAVProxy ones. Every test has its own OS-chosen port.

use mavlink::dialects::common::*;
use mavlink::{Connectable, MavConnection, MavHeader, UdpConfig, UdpMode};
use octosim::airframe::Airframe;
use octosim::link::udp::Link;
use octosim::link::LinkSpec;
use octosim::vehicle::{self, Stopped};
use std::time::{Duration, Instant};

const SYSID: u8 = 1;
const GCS: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };

/// A vehicle on its own thread and runtime, listening on an OS-chosen loopback port.
struct InProcess {
    port: u16,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<Stopped, vehicle::VehicleError>>>,
}

impl InProcess {
    fn start(speedup: f64) -> InProcess {
        let (port_tx, port_rx) = std::sync::mpsc::channel();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
            runtime.block_on(async move {
                let spec = LinkSpec::UdpIn { local: "127.0.0.1:0".parse().unwrap() };
                let link = Link::bind(spec, None, 0).await.expect("binds port 0");
                port_tx.send(link.local_addr().unwrap().port()).unwrap();
                let config = vehicle::Config { speedup, ..vehicle::Config::new(Airframe::falcon_v5(), SYSID) };
                vehicle::run(config, vec![link], async {
                    let _ = stopped.await;
                })
                .await
            })
        });
        let port = port_rx.recv_timeout(Duration::from_secs(10)).expect("the vehicle binds its link");
        InProcess { port, stop: Some(stop), thread: Some(thread) }
    }

    /// A client on the vehicle's link that has said hello (the link learns its peers from them).
    fn client(&self) -> Client {
        let config = UdpConfig::new(format!("127.0.0.1:{}", self.port), UdpMode::Udpout)
            .read_timeout(Duration::from_millis(200));
        let mut conn = config.connect::<MavMessage>().expect("client socket");
        conn.set_allow_recv_any_version(true);
        let client = Client { conn };
        client.heartbeat();
        client
    }

    /// Stops the vehicle as the caller's shutdown future would, and returns how it ended.
    fn stop(mut self) -> Stopped {
        let _ = self.stop.take().unwrap().send(());
        self.thread.take().unwrap().join().expect("the vehicle thread").expect("a clean stop")
    }
}

impl Drop for InProcess {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

struct Client {
    conn: mavlink::Connection<MavMessage>,
}

impl Client {
    fn send(&self, message: &MavMessage) {
        self.conn.send(&GCS, message).expect("send");
    }

    fn heartbeat(&self) {
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }

    /// The first message from the vehicle for which `pick` returns Some, within `limit`.
    fn wait<T>(&self, limit: Duration, mut pick: impl FnMut(&MavMessage) -> Option<T>) -> Option<T> {
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            if let Ok((header, message)) = self.conn.recv() {
                if header.system_id == u32::from(SYSID) {
                    if let Some(found) = pick(&message) {
                        return Some(found);
                    }
                }
            }
        }
        None
    }

    /// Sends a COMMAND_LONG and returns the ACK's result for it.
    fn command(&self, command: MavCmd, params: [f32; 7]) -> MavResult {
        self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: SYSID,
            target_component: 1,
            confirmation: 0,
        }));
        self.wait(Duration::from_secs(5), |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => {
                assert_eq!((a.target_system, a.target_component), (255, 190), "ACK to the sender");
                Some(a.result)
            }
            _ => None,
        })
        .expect("an ACK")
    }

    fn armed(&self) -> bool {
        self.wait(Duration::from_secs(5), |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)),
            _ => None,
        })
        .expect("a heartbeat")
    }
}

#[test]
fn in_process_vehicle_is_a_px4_octorotor_and_stops_when_told() {
    let vehicle = InProcess::start(1.0);
    let client = vehicle.client();
    let heartbeat = client
        .wait(Duration::from_secs(5), |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("the vehicle streams to a client that said hello");
    assert_eq!(
        (heartbeat.mavtype, heartbeat.autopilot),
        (MavType::MAV_TYPE_OCTOROTOR, MavAutopilot::MAV_AUTOPILOT_PX4)
    );
    assert_eq!(heartbeat.custom_mode, (4 << 16) | (3 << 24), "boots in Hold");
    let result = client.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
    let version = client.wait(Duration::from_secs(5), |m| match m {
        MavMessage::AUTOPILOT_VERSION(v) => Some(v.flight_sw_version),
        _ => None,
    });
    assert!(version.is_some_and(|v| v != 0), "AUTOPILOT_VERSION after the ACK");
    let stopped = vehicle.stop();
    assert!(stopped.sim_s > 0.0);
    assert!(stopped.counters[0].frames >= 2, "{:?}", stopped.counters);
}

#[test]
fn in_process_arm_takeoff_land_and_auto_disarm() {
    let vehicle = InProcess::start(20.0);
    let client = vehicle.client();
    // As PX4, arming waits for the estimator's boot solution (a fraction of a second here).
    let deadline = Instant::now() + Duration::from_secs(5);
    while client.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        != MavResult::MAV_RESULT_ACCEPTED
    {
        assert!(Instant::now() < deadline, "arming accepted once the estimate has settled");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(client.armed());
    let nan = f32::NAN;
    let takeoff = [0.0, 0.0, 0.0, nan, nan, nan, nan];
    assert_eq!(client.command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_ACCEPTED);
    let climbed = client.wait(Duration::from_secs(10), |m| match m {
        MavMessage::LOCAL_POSITION_NED(p) if p.z < -2.3 => Some(p.z),
        _ => None,
    });
    assert!(climbed.is_some(), "climbs to MIS_TAKEOFF_ALT = 2.5 m");
    assert_eq!(client.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), MavResult::MAV_RESULT_ACCEPTED);
    let landed = client.wait(Duration::from_secs(20), |m| match m {
        MavMessage::HEARTBEAT(h) if !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) => Some(()),
        _ => None,
    });
    assert!(landed.is_some(), "lands and disarms itself (COM_DISARM_LAND)");
    let p = client
        .wait(Duration::from_secs(5), |m| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.clone()),
            _ => None,
        })
        .unwrap();
    assert!(p.z > -0.2 && p.x.hypot(p.y) < 0.5, "on the ground where it took off: {p:?}");
}

#[test]
fn in_process_parameters_are_typed_on_the_wire() {
    let vehicle = InProcess::start(1.0);
    let client = vehicle.client();
    let read = |name: &str| {
        client.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: SYSID,
            target_component: 1,
            param_id: name.into(),
        }));
        client
            .wait(Duration::from_secs(5), |m| match m {
                MavMessage::PARAM_VALUE(v) if v.param_id.to_str().unwrap_or("") == name => Some(v.clone()),
                _ => None,
            })
            .expect("PARAM_VALUE")
    };
    let sys_id = read("MAV_SYS_ID");
    assert_eq!(sys_id.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(sys_id.param_value.to_bits(), u32::from(SYSID), "INT32 travels bytewise");
    let set = |name: &str, value: f32| {
        client.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: SYSID,
            target_component: 1,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
        client
            .wait(Duration::from_secs(5), |m| match m {
                MavMessage::PARAM_VALUE(v) if v.param_id.to_str().unwrap_or("") == name => Some(v.param_value),
                _ => None,
            })
            .expect("PARAM_VALUE after PARAM_SET")
    };
    assert_eq!(set("SIM_ROLL_KP", 80.0), 80.0, "a gain reaches the cascade");
    assert_eq!(set("SIM_MX_TILT", 95.0), 45.0, "a refused limit echoes the old value");
    assert_eq!(set("MIS_TAKEOFF_ALT", f32::NAN), 2.5, "NaN is refused");
}

#[test]
fn in_process_mission_upload_and_download_round_trip() {
    let vehicle = InProcess::start(1.0);
    let client = vehicle.client();
    let item = |seq: u16| MISSION_ITEM_INT_DATA {
        param1: 0.0,
        param2: 1.0,
        param3: 0.0,
        param4: f32::NAN,
        x: 473_977_420 + i32::from(seq) * 1000,
        y: 85_455_940,
        z: 10.0,
        seq,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        target_system: SYSID,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        current: 0,
        autocontinue: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    };
    client.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 3,
        target_system: SYSID,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    let accepted = client.wait(Duration::from_secs(10), |m| match m {
        MavMessage::MISSION_REQUEST_INT(r) => {
            client.send(&MavMessage::MISSION_ITEM_INT(item(r.seq)));
            None
        }
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    });
    assert_eq!(accepted, Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    client.send(&MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: SYSID,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }));
    let count = client.wait(Duration::from_secs(5), |m| match m {
        MavMessage::MISSION_COUNT(c) => Some(c.count),
        _ => None,
    });
    assert_eq!(count, Some(3));
    for seq in 0..3 {
        client.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: SYSID,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }));
        let back = client.wait(Duration::from_secs(5), |m| match m {
            MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
            _ => None,
        });
        let back = back.expect("the item");
        let sent = item(seq);
        assert_eq!(
            (back.x, back.y, back.z, back.command, back.frame),
            (sent.x, sent.y, sent.z, sent.command, sent.frame)
        );
    }
}

#[test]
fn in_process_garbage_is_counted_and_changes_nothing() {
    let vehicle = InProcess::start(1.0);
    let client = vehicle.client();
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    for k in 0..50u8 {
        socket.send_to(&[0xFD, k, 0, 0, 7, 1, 1, 76, 0, 0], ("127.0.0.1", vehicle.port)).unwrap();
    }
    assert!(!client.armed(), "still disarmed, still streaming");
    let stopped = vehicle.stop();
    assert_eq!(stopped.counters[0].garbage, 50, "{:?}", stopped.counters);
}

#[test]
fn in_process_inject_failure_is_denied_until_sys_failure_en_then_accepted_or_unsupported() {
    let vehicle = InProcess::start(1.0);
    let client = vehicle.client();
    let motor_off = [101.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        client.command(MavCmd::MAV_CMD_INJECT_FAILURE, motor_off),
        MavResult::MAV_RESULT_DENIED,
        "SYS_FAILURE_EN is 0 by default (PX4)"
    );
    client.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: f32::from_bits(1),
        target_system: SYSID,
        target_component: 1,
        param_id: mavlink::types::CharArray::from(*b"SYS_FAILURE_EN\0\0"),
        param_type: MavParamType::MAV_PARAM_TYPE_INT32,
    }));
    let echoed = client.wait(Duration::from_secs(5), |m| match m {
        MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some("SYS_FAILURE_EN") => {
            Some(p.param_value.to_bits())
        }
        _ => None,
    });
    assert_eq!(echoed, Some(1));
    assert_eq!(client.command(MavCmd::MAV_CMD_INJECT_FAILURE, motor_off), MavResult::MAV_RESULT_ACCEPTED);
    let heal = [101.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(client.command(MavCmd::MAV_CMD_INJECT_FAILURE, heal), MavResult::MAV_RESULT_ACCEPTED);
    for (what, params) in [
        ("an optical-flow failure (not simulated)", [5.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ("a motor's garbage", [101.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        ("a GPS that is slow", [4.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ("an intermittent gyro", [0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ] {
        assert_eq!(client.command(MavCmd::MAV_CMD_INJECT_FAILURE, params), MavResult::MAV_RESULT_UNSUPPORTED, "{what}");
    }
    // A GPS switched off: GPS_RAW_INT loses its fix, SYS_STATUS its GPS health.
    assert_eq!(
        client.command(MavCmd::MAV_CMD_INJECT_FAILURE, [4.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let no_fix = client.wait(Duration::from_secs(10), |m| match m {
        MavMessage::GPS_RAW_INT(g) if g.fix_type == GpsFixType::GPS_FIX_TYPE_NO_FIX => Some(g.satellites_visible),
        _ => None,
    });
    assert_eq!(no_fix, Some(0), "no fix within 1 s of simulated time");
    let gps_unhealthy = client.wait(Duration::from_secs(5), |m| match m {
        MavMessage::SYS_STATUS(s) => {
            Some(!s.onboard_control_sensors_health.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS))
        }
        _ => None,
    });
    assert_eq!(gps_unhealthy, Some(true));
}
