"""Hostile input while hovering: random bytes, truncated frames, bad CRCs, a flood, NaN/inf/absurd
setpoints, commands and parameters. The vehicle keeps hovering within 0.3 m, keeps its heartbeat
and still answers."""
import math
import os
import random
import socket
import struct
import time

import common
from common import args, check, fail, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

a = args({"--vehicle-port": dict(type=int, required=True, help="the vehicle's API link local port")})
S, C = a.sysid, 1
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
m.wait_heartbeat(timeout=5)
mav = m.mav

def recv(type_, timeout, cond=None):
    return common.recv(m, type_, timeout, cond)

def command(cmd, *p):
    return common.command(m, (S, C), cmd, *p)

check(command(400, 1) == 0, "armed")
nan = float("nan")
check(command(22, 0, 0, 0, nan, nan, nan, nan) == 0, "takeoff accepted")
def local():
    return recv("LOCAL_POSITION_NED", 2)
wait_for(lambda: abs(local().z + 2.5) < 0.1 and abs(local().vz) < 0.05, 20.0 / a.speedup + 5, "hover at 2.5 m")
hover = local()
check(True, "hovering at z = %.2f m" % hover.z)

rng = random.Random(7)
raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
vehicle = ("127.0.0.1", a.vehicle_port)
good_frame = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mavlink2.MAVLink(None, 254, 1))
sent = 0
for i in range(3000):
    kind = i % 5
    if kind == 0:
        d = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300)))
    elif kind == 1:
        d = good_frame[: rng.randint(1, len(good_frame) - 1)]
    elif kind == 2:
        b = bytearray(good_frame)
        b[-1] ^= 0xFF
        d = bytes(b)
    elif kind == 3:
        d = b"\xfd" + bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 280)))
    else:
        b = bytearray(good_frame)
        b[rng.randrange(len(b))] = rng.getrandbits(8)
        d = bytes(b)
    raw.sendto(d, vehicle)
    sent += 1
check(True, "%d garbage datagrams sent" % sent)
while m.recv_msg() is not None:  # what queued up meanwhile
    pass

# Hostile values through well-formed messages.
def hostile_setpoints():
    for x, y, z in ((nan, 0, -3), (math.inf, 0, -3), (1e30, 0, -3), (0, 0, 1e6)):
        mav.set_position_target_local_ned_send(0, S, C, 1, 0b110111111000, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)
    for v in (nan, -math.inf, 1e9):
        mav.set_position_target_local_ned_send(0, S, C, 1, 0b110111000111, 0, 0, 0, v, 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, S, C, 1, 0b110111111110, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)  # partial position
    mav.set_position_target_local_ned_send(0, S, C, 1, 0b000000111111, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0, 0)  # accel only
text = None
for _ in range(5):  # UDP may drop some under load; the vehicle says so at most once a second
    hostile_setpoints()
    text = recv("STATUSTEXT", 1.0 / a.speedup + 0.5, lambda t: "rejected" in t.text)
    if text is not None:
        break
check(text is not None, "hostile setpoint rejected with STATUSTEXT: %s" % (text.text if text else None))
check(command(176, 1, 6, 0) in (1, 2), "OFFBOARD still refused: no valid setpoint arrived")
for cmd, params in ((22, (0, 0, 0, nan, nan, nan, 1e30)), (192, (nan, 1, 0, nan, 91.0, 500.0, nan)),
                    (192, (nan, 1, 0, nan, nan, nan, -1e12)), (179, (0, 0, 0, 0, nan, nan, nan)), (178, (0, 1e9))):
    r = command(cmd, *params)
    check(r in (1, 2, 4), "absurd command %d refused (result %d)" % (cmd, r))
for name, value in ((b"MPC_XY_VEL_MAX", nan), (b"MPC_XY_VEL_MAX", 1e30), (b"SIM_ROLL_KP", -5.0), (b"SIM_Z_KP", math.inf)):
    mav.param_set_send(S, C, name, value, 9)
    p = recv("PARAM_VALUE", 2, lambda x: x.param_id == name.decode())
    check(p is not None and math.isfinite(p.param_value) and p.param_value >= 0, "hostile %s=%r refused, echoed %r" % (name.decode(), value, p.param_value if p else None))

# Still hovering, still alive.
t_hb = []
deadline = time.monotonic() + 3.0 / a.speedup + 2
while time.monotonic() < deadline and len(t_hb) < 3:
    hb = recv("HEARTBEAT", 2, lambda x: x.get_srcSystem() == S)
    if hb is not None:
        t_hb.append(hb)
check(len(t_hb) == 3 and all(h.base_mode & 128 for h in t_hb), "heartbeats continue, still armed")
for _ in range(int(2 * a.speedup) + 5):
    p = local()
    if math.dist((p.x, p.y, p.z), (hover.x, hover.y, hover.z)) > 0.3:
        fail("drifted to (%.2f, %.2f, %.2f) from the hover point" % (p.x, p.y, p.z))
check(True, "still within 0.3 m of the hover point")
check(command(31999) == 3, "still answering commands")
check(command(21) == 0, "land accepted")
wait_for(lambda: not recv("HEARTBEAT", 2, lambda x: x.get_srcSystem() == S).base_mode & 128, 30.0 / a.speedup + 10, "landed and disarmed")
print("PASS pymavlink_garbage")
