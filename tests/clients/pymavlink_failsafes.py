"""The battery and GPS-loss failsafes through pymavlink, as PX4 does them.

--case battery: COM_LOW_BAT_ACT = 1 (Return at critical and at emergency: the test's small pack
    goes from critical to emergency within the return); a flight 20 m out hovers until the battery
    is low (warning, BATTERY_STATUS charge_state LOW), then critical: Return, home, land, disarm.
--case gps: SYS_FAILURE_EN = 1; hovering in Hold, MAV_CMD_INJECT_FAILURE GPS OFF: the estimator
    loses its horizontal solution and the vehicle descends (mode AUTO.LAND) level to the ground and
    disarms; Hold is refused meanwhile."""
import math
import struct
import time

from common import args, check, fail
from pymavlink import mavutil

a = args({"--case": dict(choices=["battery", "gps"], required=True)})
S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav
HOLD, RTL, LAND = (4 << 16) | (3 << 24), (4 << 16) | (5 << 24), (4 << 16) | (6 << 24)
state = {"hb": None, "pos": None, "gpi": None, "bat": None, "texts": [], "last_hb": 0.0}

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
    elif t == "BATTERY_STATUS":
        state["bat"] = msg
    elif t == "STATUSTEXT":
        at_s = state["pos"].time_boot_ms * 1e-3 if state["pos"] else 0.0
        state["texts"].append((msg.text, state["bat"] and state["bat"].battery_remaining, at_s))
    return msg

def until(pred, sim_s, what):
    deadline = time.monotonic() + sim_s / a.speedup + 5.0
    while time.monotonic() < deadline:
        pump()
        if pred():
            return
    fail("timeout waiting for %s (pos %s, mode %s, texts %s)"
         % (what, state["pos"], state["hb"] and state["hb"].custom_mode, [t[0] for t in state["texts"]][-5:]))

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
    v = struct.unpack("<f", struct.pack("<i", value))[0] if int32 else float(value)
    mav.param_set_send(S, C, name.encode(), v, 6 if int32 else 9)
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        msg = pump()
        if msg is not None and msg.get_type() == "PARAM_VALUE" and msg.param_id == name:
            return
    fail("no PARAM_VALUE for %s" % name)

def mode():
    return state["hb"].custom_mode if state["hb"] else None

def armed():
    return bool(state["hb"] and state["hb"].base_mode & 128)

def said(s):
    return next(((t, r, at_s) for t, r, at_s in state["texts"] if s in t), None)

def armed_at():
    return said("Armed by external command")[2]

until(lambda: state["gpi"] is not None and state["hb"] is not None and state["pos"] is not None, 5, "telemetry")
set_param("MIS_TAKEOFF_ALT", 5.0)
if a.case == "battery":
    # BATTERY_STATUS at 10 Hz: the charge reported beside each STATUSTEXT is 0.1 s old at most.
    check(command(511, 147, 100000) == 0, "SET_MESSAGE_INTERVAL BATTERY_STATUS 10 Hz")
    set_param("COM_LOW_BAT_ACT", 1, int32=True)
    set_param("RTL_RETURN_ALT", 10.0)
else:
    set_param("SYS_FAILURE_EN", 1, int32=True)
until(lambda: command(400, 1) == 0, 20, "armed (the estimator settled)")
check(command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == 0, "takeoff")
until(lambda: mode() == HOLD and state["pos"].z < -4.7, 20, "takeoff to 5 m")

if a.case == "battery":
    lat = state["gpi"].lat * 1e-7 + 20.0 / 111_194.9
    check(command(192, -1, 1, 0, math.nan, lat, state["gpi"].lon * 1e-7, math.nan) == 0, "go-to 20 m north")
    until(lambda: said("Low battery level, return advised"), 600, "STATUSTEXT Low battery level, return advised")
    check(mode() == HOLD, "low battery: a warning only, still in Hold (at %s %% left)" % said("Low battery")[1])
    until(lambda: state["bat"].charge_state == mavutil.mavlink.MAV_BATTERY_CHARGE_STATE_LOW, 5,
          "BATTERY_STATUS charge_state LOW")
    check(True, "BATTERY_STATUS charge_state LOW")
    until(lambda: said("Critical battery level: switching to Return"), 300, "STATUSTEXT Critical battery level")
    left = said("Critical battery level")[1]
    check(left is not None and left <= 8, "critical at %s %% left (BAT_CRIT_THR 0.07)" % left)
    check(True, "low %.1f s and critical %.1f s after arming (simulated)"
          % (said("Low battery")[2] - armed_at(), said("Critical battery")[2] - armed_at()))
    until(lambda: mode() == RTL, 3, "Return")
    check(state["pos"].x > 15.0, "Return from %.1f m north" % state["pos"].x)
    until(lambda: state["bat"].charge_state >= mavutil.mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL, 5,
          "BATTERY_STATUS charge_state CRITICAL")
    until(lambda: not armed(), 120, "returned, landed, disarmed")
    p = state["pos"]
    check(math.hypot(p.x, p.y) < 1.5, "landed at home (%.2f m away)" % math.hypot(p.x, p.y))
else:
    check(command(420, 4, 1, 0) == 0, "INJECT_FAILURE GPS OFF accepted")
    t0 = state["pos"].time_boot_ms
    until(lambda: said("Failsafe: no position, switching to Descend"), 60,
          "STATUSTEXT Failsafe: no position, switching to Descend")
    check(True, "Descend %.1f s (simulated) after the GPS went off" % ((state["pos"].time_boot_ms - t0) * 1e-3))
    check(said("Horizontal position estimate lost") is not None, "STATUSTEXT Horizontal position estimate lost")
    until(lambda: mode() == LAND, 3, "AUTO.LAND (PX4's Descend)")
    check(command(17) == mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "Hold refused without a position")
    until(lambda: not armed(), 60, "descended, landed, disarmed")
    check(said("Landing detected") is not None, "landing detected")
print("PASS", flush=True)
