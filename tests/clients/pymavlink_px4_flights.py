"""PX4 behaviours PX4's own MAVSDK tests fly, through pymavlink, one flight after another:
- take-off to 100 m (MIS_TAKEOFF_ALT above 80 m), then Return: PX4's profile (climbs no higher,
  RTL_DESCEND_ALT, lands and disarms at home);
- Offboard: a velocity setpoint downwards lands the vehicle; the land detector disarms it;
- Offboard attitude setpoints (SET_ATTITUDE_TARGET): thrust climbs, a -15 deg pitch is flown,
  less thrust descends, none on the ground lands and disarms;
- Altitude mode (MANUAL_CONTROL): full throttle climbs, centred sticks hold the altitude, zero
  throttle lands and disarms;
- a rally point closer than home is where Return lands (RTL_TYPE 0);
- COMPONENT_ARM_DISARM as a mission item in a global frame: uploaded, downloaded with its params,
  and flown (the disarm item disarms after the landing, with auto-disarm switched off).

Usage: pymavlink_px4_flights.py --port P --sysid S --speedup X
"""
import math
import struct
import time

from common import args, check, fail
from pymavlink import mavutil

a = args()
S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav
HOLD, OFFBOARD, ALTCTL, RTL = (4 << 16) | (3 << 24), 6 << 16, 2 << 16, (4 << 16) | (5 << 24)
INT32_MAX = 2**31 - 1
state = {"hb": None, "pos": None, "att": None, "gpi": None, "ext": None, "texts": [], "home": None}
last_hb = [0.0]


def pump(timeout=0.05):
    if time.monotonic() - last_hb[0] > 0.2:
        mav.heartbeat_send(6, 8, 0, 0, 4)
        last_hb[0] = time.monotonic()
    msg = m.recv_match(blocking=True, timeout=timeout)
    if msg is None or msg.get_srcSystem() != S:
        return msg
    key = {"HEARTBEAT": "hb", "LOCAL_POSITION_NED": "pos", "ATTITUDE": "att", "GLOBAL_POSITION_INT": "gpi",
           "EXTENDED_SYS_STATE": "ext", "HOME_POSITION": "home"}.get(msg.get_type())
    if key:
        state[key] = msg
    elif msg.get_type() == "STATUSTEXT":
        state["texts"].append(msg.text)
    return msg


def until(pred, sim_s, what, each=None):
    deadline = time.monotonic() + sim_s / a.speedup + 5.0
    while time.monotonic() < deadline:
        if each:
            each()
        pump(0.01)
        if pred():
            return
    fail("timeout waiting for %s (pos %s, mode %s)" % (what, state["pos"], state["hb"] and state["hb"].custom_mode))


def sim_s():
    return state["att"].time_boot_ms / 1000.0 if state["att"] else 0.0


def hold_for(sim_seconds, each=None, check_each=None):
    start = sim_s()
    until(lambda: sim_s() - start >= sim_seconds, sim_seconds, "%.1f s of simulated time" % sim_seconds,
          each=lambda: (each and each(), check_each and check_each()))


def command(cmd, *p, frame=None):
    p = list(p) + [0.0] * (7 - len(p))
    for confirmation in range(3):
        if frame is None:
            mav.command_long_send(S, C, cmd, confirmation, *p)
        else:
            mav.command_int_send(S, C, frame, cmd, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6])
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            msg = pump()
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                return msg.result
    fail("no ACK for command %d" % cmd)


def set_param(name, value, int32=False):
    v = struct.unpack("<f", struct.pack("<i", value))[0] if int32 else value
    for _ in range(3):
        mav.param_set_send(S, C, name.encode(), v, 6 if int32 else 9)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            msg = pump()
            if msg is not None and msg.get_type() == "PARAM_VALUE" and msg.param_id.rstrip("\0") == name:
                return msg.param_value
    fail("no PARAM_VALUE for %s" % name)


def armed():
    return bool(state["hb"] and state["hb"].base_mode & 128)


def mode():
    return state["hb"].custom_mode if state["hb"] else None


def rel_alt():
    return state["gpi"].relative_alt / 1000.0 if state["gpi"] else 0.0


def landed_and_disarmed():
    return not armed() and state["ext"] is not None and state["ext"].landed_state == 1


def upload(items, mission_type=0):
    """Items are (frame, command, current, p1..p4, x, y, z); returns the MISSION_ACK type."""
    mav.mission_count_send(S, C, len(items), mission_type)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        msg = pump()
        if msg is None:
            continue
        if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.mission_type == mission_type:
            f, cmd, cur, p1, p2, p3, p4, x, y, z = items[msg.seq]
            mav.mission_item_int_send(S, C, msg.seq, f, cmd, cur, 1, p1, p2, p3, p4, x, y, z, mission_type)
        elif msg.get_type() == "MISSION_ACK" and msg.mission_type == mission_type:
            return msg.type
    fail("mission upload timed out")


def download(mission_type=0):
    mav.mission_request_list_send(S, C, mission_type)
    items, count = {}, None
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        msg = pump()
        if msg is None:
            continue
        if msg.get_type() == "MISSION_COUNT" and msg.mission_type == mission_type:
            count = msg.count
            if count == 0:
                break
            mav.mission_request_int_send(S, C, 0, mission_type)
        elif msg.get_type() == "MISSION_ITEM_INT" and msg.mission_type == mission_type:
            items[msg.seq] = msg
            if len(items) == count:
                mav.mission_ack_send(S, C, 0, mission_type)
                break
            mav.mission_request_int_send(S, C, msg.seq + 1, mission_type)
    return [items[i] for i in sorted(items)]


command(511, 245, 2e5)  # EXTENDED_SYS_STATE at 5 Hz
until(lambda: state["gpi"] and state["ext"] and state["att"], 5, "telemetry")
lat0, lon0, amsl0 = state["gpi"].lat, state["gpi"].lon, state["gpi"].alt / 1000.0
dlat_per_m = 1e7 / 111_195.0

# --- 1. take-off to 100 m, then Return ---
check(abs(set_param("MIS_TAKEOFF_ALT", 100.0) - 100.0) < 1e-3, "MIS_TAKEOFF_ALT 100 m accepted (PX4: up to 1000)")
check(command(400, 1) == 0, "armed")
check(command(22, float("nan"), 0, 0, float("nan"), float("nan"), float("nan"), float("nan")) == 0,
      "NAV_TAKEOFF to MIS_TAKEOFF_ALT accepted")
until(lambda: rel_alt() > 99.0, 120, "100 m")
top = [rel_alt()]
hold_for(3, check_each=lambda: top.__setitem__(0, max(top[0], rel_alt())))
check(top[0] < 101.5, "holds 100 m (highest %.1f m)" % top[0])
set_param("RTL_RETURN_ALT", 30.0)
set_param("RTL_DESCEND_ALT", 10.0)
check(command(20) == 0, "Return")
highest = [rel_alt()]
until(landed_and_disarmed, 200, "landed and disarmed at home",
      each=lambda: highest.__setitem__(0, max(highest[0], rel_alt())))
check(highest[0] < 101.5, "Return above RTL_RETURN_ALT does not climb (highest %.1f m)" % highest[0])
check(math.hypot(state["pos"].x, state["pos"].y) < 1.0, "landed at home")
set_param("MIS_TAKEOFF_ALT", 2.5)

# --- 2. Offboard landing and disarm ---
def sp_position(x, y, z):
    mav.set_position_target_local_ned_send(0, S, C, 1, 0b0000101111111000, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)


def sp_velocity_down(vz):
    mav.set_position_target_local_ned_send(0, S, C, 1, 0b0000111111000111, 0, 0, 0, 0, 0, vz, 0, 0, 0, 0, 0)


def streamer(send, rate_hz=20.0):
    last = [0.0]

    def each():
        if time.monotonic() - last[0] > 1.0 / (rate_hz * a.speedup):
            send()
            last[0] = time.monotonic()
    return each


go_up = streamer(lambda: sp_position(0, 0, -3))
for _ in range(10):
    go_up()
    pump()
    time.sleep(0.01)
check(command(400, 1) == 0, "armed for offboard")
check(command(176, 1, 6, 0) == 0, "OFFBOARD")
until(lambda: state["pos"] and abs(state["pos"].z + 3) < 0.3, 30, "3 m in Offboard", each=go_up)
until(landed_and_disarmed, 60, "Offboard velocity landing: landed and disarmed", each=streamer(lambda: sp_velocity_down(1.0)))
check(mode() == OFFBOARD, "still in Offboard when the land detector disarmed it")

# --- 3. Offboard attitude setpoints ---
def q_of(roll_deg, pitch_deg, yaw_deg):
    r, p, y = (math.radians(v) / 2 for v in (roll_deg, pitch_deg, yaw_deg))
    return [math.cos(r) * math.cos(p) * math.cos(y) + math.sin(r) * math.sin(p) * math.sin(y),
            math.sin(r) * math.cos(p) * math.cos(y) - math.cos(r) * math.sin(p) * math.sin(y),
            math.cos(r) * math.sin(p) * math.cos(y) + math.sin(r) * math.cos(p) * math.sin(y),
            math.cos(r) * math.cos(p) * math.sin(y) - math.sin(r) * math.sin(p) * math.cos(y)]


def attitude(pitch_deg, thrust):
    yaw = math.degrees(state["att"].yaw) if state["att"] else 0.0
    return streamer(lambda: mav.set_attitude_target_send(0, S, C, 0b00000111, q_of(0, pitch_deg, yaw), 0, 0, 0, thrust))


level = attitude(0, 0.0)
for _ in range(10):
    level()
    pump()
    time.sleep(0.01)
check(command(176, 1, 6, 0) == 0, "OFFBOARD with attitude setpoints")
check(command(400, 1) == 0, "armed")
until(lambda: rel_alt() > 5.0, 30, "thrust 0.8 climbs", each=attitude(0, 0.8))
hold_for(2, each=attitude(-15, 0.7))
pitch = math.degrees(state["att"].pitch)
check(abs(pitch + 15.0) < 3.0, "pitch setpoint -15 deg flown (%.1f deg)" % pitch)
until(lambda: rel_alt() < 0.3, 60, "thrust 0.3 descends to the ground", each=attitude(0, 0.3))
until(landed_and_disarmed, 30, "thrust 0: landed, disarmed", each=attitude(0, 0.0))

# --- 4. Altitude mode ---
def sticks(x, z):
    return streamer(lambda: mav.manual_control_send(S, int(x * 1000), 0, int(z * 1000), 0, 0), rate_hz=50)


centre = sticks(0, 0.5)
hold_for(0.5, each=centre)
check(command(176, 1, 2, 0) == 0, "ALTCTL")
check(command(400, 1) == 0, "armed in Altitude mode")
hold_for(5, each=sticks(0, 1.0))
climbed = rel_alt()
check(climbed > 5.0, "full throttle climbs (%.1f m)" % climbed)
hold_for(1, each=centre)
z0 = rel_alt()
hold_for(4, each=centre)
check(abs(rel_alt() - z0) < 0.5, "centred sticks hold the altitude (%.2f -> %.2f m)" % (z0, rel_alt()))
hold_for(2, each=sticks(0.5, 0.5))
check(math.degrees(state["att"].pitch) < -3.0, "forward stick pitches down (%.1f deg)" % math.degrees(state["att"].pitch))
until(landed_and_disarmed, 90, "zero throttle: lands and disarms", each=sticks(0, 0.0))

# --- 5. Return to a rally point ---
rally = (30.0, 0.0)
check(upload([(3, 5100, 1, 0, 0, 0, 0, lat0 + int(rally[0] * dlat_per_m), lon0, 0.0)], mission_type=2) == 0,
      "rally point uploaded")
set_param("RTL_TYPE", 0, int32=True)
set_param("RTL_RETURN_ALT", 15.0)
set_param("RTL_DESCEND_ALT", 5.0)
check(command(400, 1) == 0, "armed")
check(command(22, float("nan"), 0, 0, float("nan"), float("nan"), float("nan"), amsl0 + 5.0) == 0, "take off to 5 m")
until(lambda: rel_alt() > 4.5, 30, "5 m")
check(command(192, -1, 1, 0, float("nan"), lat0 + int(40 * dlat_per_m), lon0, amsl0 + 5.0, frame=6) == 0,
      "DO_REPOSITION 40 m north")
until(lambda: abs(state["pos"].x - 40.0) < 1.0, 60, "40 m north")
check(command(20) == 0, "Return")
until(landed_and_disarmed, 120, "landed at the rally point")
check(math.hypot(state["pos"].x - rally[0], state["pos"].y - rally[1]) < 2.0,
      "landed at the rally point, not home (%.1f, %.1f)" % (state["pos"].x, state["pos"].y))
check(upload([], mission_type=2) == 0, "rally points cleared")

# --- 6. COMPONENT_ARM_DISARM as a mission item ---
set_param("COM_DISARM_LAND", -1.0)
here_lat, here_lon = state["gpi"].lat, state["gpi"].lon
items = [
    (3, 22, 1, 0, 0, 0, float("nan"), here_lat, here_lon, 3.0),
    (3, 21, 0, 0, 0, 0, float("nan"), here_lat, here_lon, 0.0),
    (3, 400, 0, 0.0, 0, 0, 0, INT32_MAX, INT32_MAX, float("nan")),
]
check(upload(items) == 0, "mission with COMPONENT_ARM_DISARM in a global frame accepted")
back = download()
check(len(back) == 3 and back[2].command == 400 and back[2].param1 == 0.0
      and (back[2].x, back[2].y) == (INT32_MAX, INT32_MAX), "downloaded with its params, x/y unset")
check(upload(items[:2] + [(3, 400, 0, 0.0, 0, 1.0, 0, INT32_MAX, INT32_MAX, float("nan"))]) == 8,
      "COMPONENT_ARM_DISARM with param3 set: MAV_MISSION_INVALID_PARAM3")
check(upload(items) == 0, "re-uploaded")
check(command(400, 1) == 0, "armed")
check(command(300, 0, 2) == 0, "MISSION_START")
until(lambda: rel_alt() > 2.5, 30, "the mission's takeoff")
until(landed_and_disarmed, 60, "the disarm item disarms after the landing")
check(any("Disarmed by the mission" in t for t in state["texts"]), "STATUSTEXT: disarmed by the mission %s" % state["texts"][-4:])
print("PASS")
