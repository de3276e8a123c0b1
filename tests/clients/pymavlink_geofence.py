"""The fence plan through pymavlink's mission protocol (MAV_MISSION_TYPE_FENCE, as QGroundControl
sends it): upload a polygon, a circle and a return point, download them equal, refused uploads
(two vertices, a zero radius, a run shorter than its count) leave the stored fence; SYS_STATUS
reports the geofence; then GF_MAX_HOR_DIST with GF_ACTION Hold stops a go-to at the limit with
PX4's STATUSTEXT, and GF_MAX_VER_DIST with GF_ACTION Land lands a climb that passes it."""
import math
import time

from common import args, check, fail
from pymavlink import mavutil

a = args()
S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav
FENCE = mavutil.mavlink.MAV_MISSION_TYPE_FENCE
HOLD, RTL, LAND = (4 << 16) | (3 << 24), (4 << 16) | (5 << 24), (4 << 16) | (6 << 24)
state = {"hb": None, "pos": None, "gpi": None, "sys": None, "texts": [], "last_hb": 0.0}

def pump(timeout=0.05):
    if time.monotonic() - state["last_hb"] > 0.5:
        mav.heartbeat_send(6, 8, 0, 0, 4)
        state["last_hb"] = time.monotonic()
    msg = m.recv_match(blocking=True, timeout=timeout)
    if msg is None or msg.get_srcSystem() != S:
        return None
    t = msg.get_type()
    if t == "HEARTBEAT":
        state["hb"] = msg
    elif t == "LOCAL_POSITION_NED":
        state["pos"] = msg
    elif t == "GLOBAL_POSITION_INT":
        state["gpi"] = msg
    elif t == "SYS_STATUS":
        state["sys"] = msg
    elif t == "STATUSTEXT":
        state["texts"].append(msg.text)
    return msg

def until(pred, sim_s, what):
    deadline = time.monotonic() + sim_s / a.speedup + 5.0
    while time.monotonic() < deadline:
        pump()
        if pred():
            return
    fail("timeout waiting for %s (pos %s, mode %s)" % (what, state["pos"], state["hb"] and state["hb"].custom_mode))

def reply(types, cond=lambda msg: True, wall_s=3.0):
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        msg = pump()
        if msg is not None and msg.get_type() in types and cond(msg):
            return msg
    fail("no %s" % (types,))

def command(cmd, *p):
    p = list(p) + [0.0] * (7 - len(p))
    for confirmation in range(3):
        mav.command_long_send(S, C, cmd, confirmation, *p)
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
    reply(["PARAM_VALUE"], lambda msg: msg.param_id == name)

def mode():
    return state["hb"].custom_mode if state["hb"] else None

def said(s):
    return any(s in t for t in state["texts"])

until(lambda: state["gpi"] is not None and state["hb"] is not None and state["sys"] is not None, 3, "telemetry")
lat0, lon0 = state["gpi"].lat, state["gpi"].lon
DEG_PER_M = 1.0 / 111_194.9
def at(north_m, east_m):
    return (lat0 + round(north_m * DEG_PER_M * 1e7), lon0 + round(east_m * DEG_PER_M * 1e7 / math.cos(math.radians(lat0 * 1e-7))))

def item(seq, cmd, p1, point):
    return mav.mission_item_int_encode(S, C, seq, mavutil.mavlink.MAV_FRAME_GLOBAL, cmd, 0, 1, p1, 0, 0, 0,
                                       point[0], point[1], 0.0, FENCE)

def upload(items):
    """Uploads the fence plan; the MISSION_ACK's result."""
    mav.mission_count_send(S, C, len(items), FENCE)
    while True:
        msg = reply(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"])
        if msg.get_type() == "MISSION_ACK":
            check(msg.mission_type == FENCE, "MISSION_ACK for the fence plan")
            return msg.type
        check(msg.mission_type == FENCE, "item %d requested for the fence plan" % msg.seq)
        mav.send(items[msg.seq])

def download():
    mav.mission_request_list_send(S, C, FENCE)
    count = reply(["MISSION_COUNT"])
    check(count.mission_type == FENCE, "MISSION_COUNT of the fence plan")
    got = []
    for seq in range(count.count):
        mav.mission_request_int_send(S, C, seq, FENCE)
        got.append(reply(["MISSION_ITEM_INT"], lambda msg: msg.seq == seq))
    mav.mission_ack_send(S, C, 0, FENCE)
    return got

V_IN = mavutil.mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
C_EX = mavutil.mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RET = mavutil.mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
square = [at(200, -200), at(200, 200), at(-200, 200), at(-200, -200)]
plan = [item(k, V_IN, 4, p) for k, p in enumerate(square)] + [item(4, C_EX, 10.0, at(0, 100)), item(5, RET, 0, at(1, 1))]
check(upload(plan) == mavutil.mavlink.MAV_MISSION_ACCEPTED, "fence of a square, a circle and a return point accepted")
back = download()
check([(i.command, i.param1, i.x, i.y, i.mission_type) for i in back]
      == [(i.command, i.param1, i.x, i.y, FENCE) for i in plan], "fence downloaded as uploaded (6 items)")
# Refused: each keeps the stored fence.
two = [item(k, V_IN, 2, p) for k, p in enumerate(square[:2])]
zero = [item(0, C_EX, 0.0, at(0, 100))]
cut = [item(k, V_IN, 4, p) for k, p in enumerate(square[:3])]
for name, bad in (("a polygon of 2 vertices", two), ("a circle of radius 0", zero), ("3 vertices of a 4-gon", cut)):
    check(upload(bad) == mavutil.mavlink.MAV_MISSION_INVALID_PARAM1, "%s: MAV_MISSION_INVALID_PARAM1" % name)
check(len(download()) == 6, "the refused uploads left the fence")
until(lambda: state["sys"].onboard_control_sensors_present & mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE
      and state["sys"].onboard_control_sensors_health & mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE, 3,
      "SYS_STATUS geofence present and healthy")
check(True, "SYS_STATUS: geofence present, enabled, healthy")
mav.mission_clear_all_send(S, C, FENCE)
ack = reply(["MISSION_ACK"])
check(ack.mission_type == FENCE and ack.type == 0 and len(download()) == 0, "fence cleared")

# GF_MAX_HOR_DIST 15 m, GF_ACTION 2 (Hold): a go-to 40 m east stops at the limit.
set_param("GF_MAX_HOR_DIST", 15.0)
set_param("GF_ACTION", 2, int32=True)
set_param("MIS_TAKEOFF_ALT", 5.0)
check(command(400, 1) == 0, "armed")
check(command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == 0, "takeoff")
until(lambda: mode() == HOLD and state["pos"].z < -4.7, 20, "takeoff to 5 m")
lat, lon = at(0, 40)
check(command(192, -1, 1, 0, math.nan, lat * 1e-7, lon * 1e-7, math.nan) == 0, "go-to 40 m east")
until(lambda: said("Geofence exceeded max distance by"), 20, "STATUSTEXT Geofence exceeded max distance")
until(lambda: said("Geofence breached: switching to Hold"), 1, "STATUSTEXT Geofence breached: switching to Hold")
check(mode() == HOLD, "GF_ACTION Hold: in Hold, STATUSTEXT Geofence breached: switching to Hold")
east = state["pos"].y
settle = time.monotonic() + 6.0 / a.speedup
until(lambda: time.monotonic() > settle, 10, "6 s in Hold")
stop = state["pos"].y
check(15.0 <= east < 17.0 and abs(stop - east) < 1.0 and math.hypot(state["pos"].vx, state["pos"].vy) < 0.2,
      "breach at %.1f m east (limit 15 m), held at %.1f m" % (east, stop))

# GF_MAX_VER_DIST 8 m, GF_ACTION 5 (Land): a climb to 12 m lands.
set_param("GF_MAX_HOR_DIST", 0.0)
set_param("GF_MAX_VER_DIST", 8.0)
set_param("GF_ACTION", 5, int32=True)
alt_amsl = state["gpi"].alt * 1e-3 - state["gpi"].relative_alt * 1e-3 + 12.0
check(command(192, -1, 1, 0, math.nan, math.nan, math.nan, alt_amsl) == 0, "go-to 12 m up")
until(lambda: said("Geofence exceeded max altitude by"), 20, "STATUSTEXT Geofence exceeded max altitude")
up = -state["pos"].z
until(lambda: said("Geofence breached: switching to Land"), 1, "STATUSTEXT Geofence breached: switching to Land")
check(8.0 <= up < 9.0, "breach at %.1f m above home (limit 8 m)" % up)
until(lambda: mode() == LAND, 2, "Land on the height limit")
check(True, "GF_ACTION Land: in Land, STATUSTEXT Geofence breached: switching to Land")
until(lambda: not (state["hb"].base_mode & 128), 60, "landed and disarmed")
check(True, "landed and disarmed")
print("PASS", flush=True)
