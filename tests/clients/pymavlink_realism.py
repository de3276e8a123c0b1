"""pymavlink against the realistic vehicle: the SIM_WIND_* parameters live, the vehicle's hold in wind
and turbulence measured on the truth (SIM_STATE), and the estimate (ATTITUDE, GLOBAL_POSITION_INT)
against the truth over a long flight.

--wind: SIM_WIND_SPD 8, SIM_WIND_DIR 45, SIM_WIND_TURB 2 set over MAVLink; takeoff to 10 m; the
true position's RMS distance from the hold point over 30 s of hover must be within 1 m; then land
and disarm (the README's square is flown next, by the example, in the same wind).
--estimate SECONDS: takeoff to 10 m, then a 40 m square flown again and again with DO_REPOSITION
at 5 m/s for SECONDS of simulated time; every SIM_STATE is compared with the estimate sent in the
same step: attitude within 1 deg, position within 0.5 m.
"""
import math
import struct
import time

from common import args, check, fail

a = args({
    "--wind": dict(action="store_true"),
    "--estimate": dict(type=float, default=0.0, help="simulated seconds of the estimate check"),
})
from pymavlink import mavutil  # noqa: E402

S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav
state = {"hb": None, "sim": None, "att": None, "gpi": None, "home": None, "params": {}, "texts": []}
pairs = []  # (time_boot_ms of the estimate, SIM_STATE, ATTITUDE, GLOBAL_POSITION_INT)
last_hb = [0.0]
R_EARTH_M = 6_371_000.0


def pump(timeout=0.05):
    if time.monotonic() - last_hb[0] > 0.2:
        mav.heartbeat_send(6, 8, 0, 0, 4)
        last_hb[0] = time.monotonic()
    msg = m.recv_match(blocking=True, timeout=timeout)
    if msg is None or msg.get_srcSystem() != S:
        return msg
    t = msg.get_type()
    if t == "HEARTBEAT":
        state["hb"] = msg
    elif t == "ATTITUDE":
        state["att"] = msg
    elif t == "GLOBAL_POSITION_INT":
        state["gpi"] = msg
    elif t == "HOME_POSITION":
        state["home"] = msg
    elif t == "PARAM_VALUE":
        state["params"][msg.param_id] = msg.param_value
    elif t == "STATUSTEXT":
        state["texts"].append(msg.text)
    elif t == "SIM_STATE":
        state["sim"] = msg
        # The streams due in one step leave together: the estimate sent just before this truth.
        att, gpi = state["att"], state["gpi"]
        if att is not None and gpi is not None and att.time_boot_ms == gpi.time_boot_ms:
            pairs.append((att.time_boot_ms, msg, att, gpi))
    return msg


def until(pred, sim_s, what):
    deadline = time.monotonic() + sim_s / a.speedup + 5.0
    while time.monotonic() < deadline:
        pump()
        if pred():
            return
    fail("timeout waiting for %s" % what)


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


def set_param(name, value):
    state["params"].pop(name, None)
    mav.param_set_send(S, C, name.encode(), float(value), 9)
    until(lambda: name in state["params"], 2, "PARAM_VALUE of %s" % name)
    return state["params"][name]


def interval(message_id, hz):
    check(command(511, message_id, 1e6 / hz) == 0, "SET_MESSAGE_INTERVAL %d at %g Hz" % (message_id, hz))


def armed():
    return bool(state["hb"] and state["hb"].base_mode & 128)


def true_ne_d(sim):
    """The truth (SIM_STATE) as north, east, down metres from home."""
    h = state["home"]
    lat0, lon0, alt0 = h.latitude * 1e-7, h.longitude * 1e-7, h.altitude * 1e-3
    lat, lon = sim.lat_int * 1e-7, sim.lon_int * 1e-7
    return (math.radians(lat - lat0) * R_EARTH_M,
            math.radians(lon - lon0) * R_EARTH_M * math.cos(math.radians(lat0)),
            -(sim.alt - alt0))


def wrap_deg(x):
    return (x + 180.0) % 360.0 - 180.0


until(lambda: state["hb"] is not None, 2, "heartbeat")
command(512, 242)  # REQUEST_MESSAGE HOME_POSITION
until(lambda: state["home"] is not None, 2, "HOME_POSITION")
interval(108, 20.0)  # SIM_STATE
interval(30, 20.0)   # ATTITUDE
interval(33, 20.0)   # GLOBAL_POSITION_INT
until(lambda: state["sim"] is not None, 2, "SIM_STATE")

if a.wind:
    check(abs(set_param("SIM_WIND_SPD", 8.0) - 8.0) < 1e-6, "SIM_WIND_SPD set to 8 m/s")
    check(abs(set_param("SIM_WIND_DIR", 45.0) - 45.0) < 1e-6, "SIM_WIND_DIR set to 45 deg (from the north-east)")
    check(abs(set_param("SIM_WIND_TURB", 2.0) - 2.0) < 1e-6, "SIM_WIND_TURB set to 2 m/s")

set_param("MIS_TAKEOFF_ALT", 10.0)
until(lambda: command(400, 1) == 0, 10, "arming accepted (estimator ready)")
check(command(22, 0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan")) == 0, "takeoff accepted")
until(lambda: true_ne_d(state["sim"])[2] < -9.5, 30, "true height 9.5 m")
HOLD = (4 << 16) | (3 << 24)
until(lambda: state["hb"].custom_mode == HOLD, 20, "Hold after the takeoff")
check(True, "took off to 10 m, holding")

if a.wind:
    # The wind drifts the vehicle until the integrators catch it: settle first.
    t_end = time.monotonic() + 10.0 / a.speedup
    while time.monotonic() < t_end:
        pump()
    # A moving vehicle shows it: the truth moved by the wind (sanity check that the wind is on).
    sq, n = 0.0, 0
    t_end = time.monotonic() + 30.0 / a.speedup
    last = None
    while time.monotonic() < t_end:
        pump()
        s = state["sim"]
        if s is not None and s is not last:
            last = s
            north, east, down = true_ne_d(s)
            sq += north ** 2 + east ** 2 + (down + 10.0) ** 2
            n += 1
    rms = math.sqrt(sq / max(n, 1))
    check(n > 100, "%d truth samples in 30 s of hover" % n)
    check(rms <= 1.0, "8 m/s wind, 2 m/s turbulence: true position within %.2f m RMS of the hold point (<= 1 m)" % rms)
    check(command(21) == 0, "land accepted")
    until(lambda: not armed(), 60, "landed and disarmed")
    check(True, "landed and disarmed in the wind")

if a.estimate > 0.0:
    h = state["home"]
    lat0, lon0 = h.latitude * 1e-7, h.longitude * 1e-7
    dlat = math.degrees(40.0 / R_EARTH_M)
    dlon = dlat / math.cos(math.radians(lat0))
    corners = [(dlat, 0.0), (dlat, dlon), (0.0, dlon), (0.0, 0.0)]
    alt = h.altitude * 1e-3 + 10.0
    del pairs[:]
    start_ms = state["att"].time_boot_ms
    k = 0
    while state["att"].time_boot_ms - start_ms < a.estimate * 1000.0:
        y, x = corners[k % 4]
        command(192, 5.0, 1, 0, float("nan"), lat0 + y, lon0 + x, alt)  # DO_REPOSITION at 5 m/s
        t_leg = time.monotonic() + 12.0 / a.speedup
        while time.monotonic() < t_leg:
            pump()
        k += 1
    worst_att, worst_pos, worst_h, worst_v = 0.0, 0.0, 0.0, 0.0
    for _, sim, att, gpi in pairs:
        e_att = max(abs(math.degrees(sim.roll - att.roll)), abs(math.degrees(sim.pitch - att.pitch)),
                    abs(wrap_deg(math.degrees(sim.yaw - att.yaw))))
        dn = math.radians(gpi.lat * 1e-7 - sim.lat_int * 1e-7) * R_EARTH_M
        de = math.radians(gpi.lon * 1e-7 - sim.lon_int * 1e-7) * R_EARTH_M * math.cos(math.radians(lat0))
        dd = gpi.alt * 1e-3 - sim.alt
        worst_att = max(worst_att, e_att)
        worst_h = max(worst_h, math.hypot(dn, de))
        worst_v = max(worst_v, abs(dd))
        worst_pos = max(worst_pos, math.sqrt(dn * dn + de * de + dd * dd))
    flown_s = (pairs[-1][0] - pairs[0][0]) / 1000.0 if pairs else 0.0
    check(flown_s >= a.estimate - 1.0 and len(pairs) > 10 * a.estimate,
          "%d estimate/truth pairs over %.0f s of flight (%d legs of 40 m)" % (len(pairs), flown_s, k))
    check(worst_att <= 1.0, "estimated attitude within %.2f deg of the truth (<= 1 deg)" % worst_att)
    check(worst_pos <= 0.5, "estimated position within %.2f m of the truth (<= 0.5 m; horizontal %.2f, vertical %.2f)"
          % (worst_pos, worst_h, worst_v))
    check(command(21) == 0, "land accepted")
    until(lambda: not armed(), 90, "landed and disarmed")
print("PASS pymavlink_realism")
