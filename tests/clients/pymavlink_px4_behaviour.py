"""PX4 behaviour through pymavlink: offboard entry rule and loss failsafe (COM_OF_LOSS_T),
type_mask (position, velocity + yaw rate), DO_REPOSITION, the GCS-lost failsafe (NAV_DLL_ACT =
Return) and return to launch with landing and auto-disarm."""
import math
import time

from common import args, check, fail, wait_for
from pymavlink import mavutil

a = args()
S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav
HOLD, OFFBOARD, RTL = (4 << 16) | (3 << 24), 6 << 16, (4 << 16) | (5 << 24)
state = {"hb": None, "pos": None, "att": None, "texts": [], "gpi": None}
send_gcs_heartbeat = True
last_hb = [0.0]

def pump(timeout=0.05):
    if send_gcs_heartbeat and time.monotonic() - last_hb[0] > 0.2:
        mav.heartbeat_send(6, 8, 0, 0, 4)
        last_hb[0] = time.monotonic()
    msg = m.recv_match(blocking=True, timeout=timeout)
    if msg is None or msg.get_srcSystem() != S:
        return msg
    t = msg.get_type()
    if t == "HEARTBEAT":
        state["hb"] = msg
    elif t == "LOCAL_POSITION_NED":
        state["pos"] = msg
    elif t == "ATTITUDE":
        state["att"] = msg
    elif t == "GLOBAL_POSITION_INT":
        state["gpi"] = msg
    elif t == "STATUSTEXT":
        state["texts"].append(msg.text)
    return msg

def until(pred, sim_s, what, each=None):
    deadline = time.monotonic() + sim_s / a.speedup + 5.0
    while time.monotonic() < deadline:
        if each:
            each()
        pump()
        if pred():
            return
    fail("timeout waiting for %s (pos %s, mode %s)" % (what, state["pos"], state["hb"] and state["hb"].custom_mode))

def command(cmd, *p, use_int=None):
    p = list(p) + [0.0] * (7 - len(p))
    for confirmation in range(3):
        if use_int is None:
            mav.command_long_send(S, C, cmd, confirmation, *p)
        else:
            mav.command_int_send(S, C, use_int, cmd, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6])
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            msg = pump()
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                return msg.result
    fail("no ACK for %d" % cmd)

def set_param(name, value, int32=False):
    import struct
    v = struct.unpack("<f", struct.pack("<i", value))[0] if int32 else float(value)
    mav.param_set_send(S, C, name.encode(), v, 6 if int32 else 9)
    until(lambda: True, 0, "")

def dist(x, y, z):
    p = state["pos"]
    return math.dist((p.x, p.y, p.z), (x, y, z))

def mode():
    return state["hb"].custom_mode if state["hb"] else None

def armed():
    return bool(state["hb"] and state["hb"].base_mode & 128)

until(lambda: state["pos"] is not None and state["hb"] is not None, 2, "telemetry")
set_param("NAV_DLL_ACT", 2, int32=True)
set_param("COM_DL_LOSS_T", 5, int32=True)
set_param("RTL_RETURN_ALT", 8.0)
set_param("COM_OF_LOSS_T", max(1.0, 0.5 * a.speedup))

# Offboard: refused without setpoints.
check(command(400, 1) == 0, "armed")
check(command(176, 1, 6, 0) in (1, 2), "OFFBOARD refused without setpoints")
POS_YAW = 0b100111111000  # position + yaw
VEL_YAWRATE = 0b010111000111  # velocity + yaw rate
def sp_position(x, y, z, yaw=0.0):
    mav.set_position_target_local_ned_send(0, S, C, 1, POS_YAW, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0)
def sp_velocity(vx, vy, vz, yaw_rate):
    mav.set_position_target_local_ned_send(0, S, C, 1, VEL_YAWRATE, 0, 0, 0, vx, vy, vz, 0, 0, 0, 0, yaw_rate)
streaming = {"f": lambda: sp_position(0, 0, -3)}
last_sp = [0.0]
def stream():
    if streaming["f"] and time.monotonic() - last_sp[0] > 0.02:
        streaming["f"]()
        last_sp[0] = time.monotonic()
until(lambda: True, 0.5, "", each=stream)
for _ in range(10):
    stream(); pump(0.02)
check(command(176, 1, 6, 0) == 0, "OFFBOARD accepted while setpoints stream")
until(lambda: dist(0, 0, -3) < 0.3, 15, "offboard takeoff to (0, 0, -3)", each=stream)
check(mode() == OFFBOARD, "armed on the ground in offboard: took off to the setpoint")
yaw0 = state["att"].yaw
streaming["f"] = lambda: sp_velocity(1.0, 0.0, 0.0, 0.5)
until(lambda: abs(state["pos"].vx - 1.0) < 0.1 and abs(state["att"].yawspeed - 0.5) < 0.05, 10,
      "velocity 1 m/s north with yaw rate 0.5 rad/s", each=stream)
check(True, "velocity + yaw-rate setpoint tracked (type_mask %d)" % VEL_YAWRATE)
streaming["f"] = None
until(lambda: mode() == HOLD, 1.0 + max(1.0, 0.5 * a.speedup) + 2.0, "Hold after setpoints stop")
check(any("Offboard signal lost" in t for t in state["texts"]), "STATUSTEXT: offboard signal lost")
until(lambda: abs(state["pos"].vx) < 0.1, 10, "braked in Hold")

# DO_REPOSITION to 10 m east of home at 5 m (COMMAND_INT, frame 6 = relative to home).
lat0, lon0 = 47.397742, 8.545594
dlon = 10.0 / (6_371_000.0 * math.cos(math.radians(lat0))) * 180.0 / math.pi
check(command(192, -1, 1, 0, float("nan"), lat0 * 1e7, (lon0 + dlon) * 1e7, 5.0, use_int=6) == 0, "DO_REPOSITION accepted")
until(lambda: dist(0, 10, -5) < 0.3, 30, "repositioned to (0, 10, -5)")
check(True, "DO_REPOSITION: (0, 10, -5) reached within 0.3 m")

# Position mode with MANUAL_CONTROL sticks (QGC's virtual joystick): 10 % forward = 1.2 m/s.
check(command(176, 1, 3, 0) == 0, "POSCTL")
sticks = {"x": 100}
last_stick = [0.0]
def stick():
    if time.monotonic() - last_stick[0] > 0.02:
        mav.manual_control_send(S, sticks["x"], 0, 500, 0, 0)
        last_stick[0] = time.monotonic()
def ground_speed():
    return math.hypot(state["pos"].vx, state["pos"].vy)
def along_heading():
    course = math.atan2(state["pos"].vy, state["pos"].vx)
    return abs(math.remainder(course - state["att"].yaw, 2 * math.pi)) < math.radians(5)
until(lambda: abs(ground_speed() - 1.2) < 0.1 and along_heading(), 10, "1.2 m/s forward on 10 % stick", each=stick)
check(True, "POSCTL: 10 % stick forward flies 1.2 m/s along the heading")
sticks["x"] = 0
until(lambda: ground_speed() < 0.05, 10, "stopped when the stick is centred", each=stick)
stop = (state["pos"].x, state["pos"].y)
until(lambda: True, 2, "", each=stick)
drift = math.dist(stop, (state["pos"].x, state["pos"].y))
check(drift < 0.3, "holds where it stopped (%.2f m)" % drift)
check(command(176, 1, 4, 3) == 0, "back to Hold")

# GCS lost: stop the heartbeats; after COM_DL_LOSS_T (5 s simulated) NAV_DLL_ACT = Return.
send_gcs_heartbeat = False
until(lambda: mode() == RTL, 5 + 3, "Return after the data link was lost")
check(any("Data link lost" in t for t in state["texts"]), "STATUSTEXT: data link lost")
top = [0.0]
def track():
    top[0] = max(top[0], -state["pos"].z)
until(lambda: (track() or True) and not armed(), 60, "returned, landed, disarmed")
check(abs(top[0] - 8.0) < 0.5, "climbed to RTL_RETURN_ALT (%.2f m)" % top[0])
check(dist(0, 0, -0.1) < 0.3, "landed at home: (%.2f, %.2f, %.2f)" % (state["pos"].x, state["pos"].y, state["pos"].z))
print("PASS pymavlink_px4_behaviour")
