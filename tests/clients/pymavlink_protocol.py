"""pymavlink: discovery (identity, MAVLink 2, sequence), the command protocol (ACK for every
command, UNSUPPORTED, resend, frames), REQUEST_MESSAGE / SET_MESSAGE_INTERVAL, parameters
(list, read, set INT32 bytewise and REAL32, refusal echoes the old value), mission round trip
(upload with MISSION_ITEM_INT, legacy MISSION_REQUEST, download equals upload, clear), modes via
SET_MODE and DO_SET_MODE."""
import math
import struct
import time

import common
from common import args, check, fail, wait_for
from pymavlink import mavutil

a = args()
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
mav = m.mav
t0 = time.monotonic()
hb = m.wait_heartbeat(timeout=5)
if hb is None:
    fail("no heartbeat in 5 s")
check(time.monotonic() - t0 < 1.5 + 1.0 / a.speedup, "heartbeat within 1.5 s")
check(hb.autopilot == 12 and hb.type == 14, "HEARTBEAT autopilot PX4 (12), type OCTOROTOR (14)")
check(hb.get_srcSystem() == a.sysid and hb.get_srcComponent() == 1, "sysid %d compid 1" % hb.get_srcSystem())
check(hb.mavlink_version == 3 and hb.get_srcComponent() == 1, "mavlink_version 3")
check(hb.custom_mode == (4 << 16) | (3 << 24) and not hb.base_mode & 128, "boot: Hold, disarmed")

# Sequence numbers increase by one per message on a link.
seqs = []
def collect():
    while len(seqs) < 50:
        msg = m.recv_msg()
        if msg is None:
            return False
        if msg.get_srcSystem() == a.sysid:
            seqs.append(msg.get_seq())
    return True
wait_for(collect, 10, "50 messages")
check(all((b - a_) % 256 == 1 for a_, b in zip(seqs, seqs[1:])), "sequence increments by 1")
check(m.WIRE_PROTOCOL_VERSION == "2.0", "MAVLink 2 framing")

S, C = a.sysid, 1
while m.recv_msg() is not None:  # the telemetry that queued up meanwhile
    pass

def recv(type_, timeout=3.0, cond=None):
    return common.recv(m, type_, timeout, cond)

def command(cmd, *params, confirmation=0, expect=None):
    p = list(params) + [0.0] * (7 - len(params))
    mav.command_long_send(S, C, cmd, confirmation, *p)
    ack = recv("COMMAND_ACK", cond=lambda x: x.command == cmd)
    if ack is None:
        fail("no COMMAND_ACK for command %d" % cmd)
    if expect is not None and ack.result != expect:
        fail("command %d: result %d, expected %d" % (cmd, ack.result, expect))
    return ack

# Command protocol.
ack = command(31999, expect=3)
check(ack.target_system == 255 and ack.target_component == 190, "UNSUPPORTED for an unknown command, ACK addressed to the requester")
acks = 0
mav.command_long_send(S, C, 31998, 0, 0, 0, 0, 0, 0, 0, 0)
deadline = time.monotonic() + 1.0
while time.monotonic() < deadline:
    if m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1, condition="COMMAND_ACK.command==31998"):
        acks += 1
check(acks == 1, "exactly one ACK per command (got %d)" % acks)
command(176, 1, 4, 3, confirmation=0, expect=0)
command(176, 1, 4, 3, confirmation=1, expect=0)
check(True, "resent DO_SET_MODE (confirmation 1) answered again")
mav.command_int_send(S, C, 7, 192, 0, 0, 0, 0, 0, 0, 0, 0, 10.0)  # frame 7 = LOCAL_OFFSET_NED
ack = recv("COMMAND_ACK", cond=lambda x: x.command == 192)
check(ack is not None and ack.result == 9, "COMMAND_INT with an unsupported frame -> UNSUPPORTED_MAV_FRAME")
command(400, 1, 0, 0, 0, float("nan"), float("nan"), float("nan"))  # NaN params must not crash
# MAVLink 1 (pymavlink's default before it hears MAVLink 2) is accepted.
from pymavlink.dialects.v10 import common as mavlink1
v1 = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
m.write(mavlink1.MAVLink_command_long_message(S, C, 31995, 0, 0, 0, 0, 0, 0, 0, 0).pack(v1))
ack = recv("COMMAND_ACK", cond=lambda x: x.command == 31995)
check(ack is not None and ack.result == 3, "a MAVLink 1 COMMAND_LONG is answered")

# REQUEST_MESSAGE and the legacy capability request.
command(400, 0, 21196, expect=0)  # force-disarm again
for cmd, params in ((512, (148,)), (520, (1,))):
    command(cmd, *params, expect=0)
    v = recv("AUTOPILOT_VERSION")
    check(v is not None and v.flight_sw_version != 0, "AUTOPILOT_VERSION after command %d" % cmd)
    caps = v.capabilities
    # MISSION_INT, COMMAND_INT, PARAM_ENCODE_BYTEWISE, FTP, SET_POSITION_TARGET_LOCAL_NED, MAVLINK2
    want = 4 | 8 | 16 | 32 | 128 | 8192
    check(caps & want == want, "capabilities 0x%x: MAVLINK2, MISSION_INT, COMMAND_INT, FTP" % caps)
command(512, 242, expect=0)
check(recv("HOME_POSITION") is not None, "HOME_POSITION on request")
command(512, 9999, expect=3)
check(True, "REQUEST_MESSAGE of an unknown id -> UNSUPPORTED")

# SET_MESSAGE_INTERVAL: ATTITUDE at 50 Hz of simulated time, then off.
command(511, 30, 20000, expect=0)
n = 0
t_first = None
deadline = time.monotonic() + 2.0 / a.speedup + 1.0
boot = []
while time.monotonic() < deadline and len(boot) < 40:
    msg = recv("ATTITUDE", timeout=1.0)
    if msg is not None:
        boot.append(msg.time_boot_ms)
spacing = (boot[-1] - boot[0]) / (len(boot) - 1)
check(15 <= spacing <= 25, "ATTITUDE at 50 Hz: %.1f ms apart in time_boot_ms" % spacing)
command(511, 30, -1, expect=0)
m.recv_match(type="ATTITUDE", blocking=True, timeout=0.2)
time.sleep(0.5 / a.speedup + 0.2)
while m.recv_msg() is not None:
    pass
check(recv("ATTITUDE", timeout=1.0 / a.speedup + 0.5) is None, "ATTITUDE disabled with interval -1")
command(511, 30, 0, expect=0)
command(511, 99999, 1000, expect=2)
check(True, "SET_MESSAGE_INTERVAL of a message the vehicle cannot send -> DENIED")

# Parameters.
mav.param_request_list_send(S, C)
params = {}
count = None
deadline = time.monotonic() + 5
while time.monotonic() < deadline and (count is None or len(params) < count):
    p = recv("PARAM_VALUE", timeout=1.0)
    if p is not None:
        count = p.param_count
        params[p.param_index] = p
check(count is not None and len(params) == count and sorted(params) == list(range(count)), "PARAM list: %s params, indices 0..count-1" % count)
names = {p.param_id: p for p in params.values()}
for name in ("MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "COM_DISARM_LAND", "MPC_XY_VEL_MAX", "RTL_RETURN_ALT", "NAV_DLL_ACT", "SIM_ROLL_KP"):
    check(name in names, "parameter %s published" % name)
mav.param_request_read_send(S, C, b"MIS_TAKEOFF_ALT", -1)
p = recv("PARAM_VALUE", cond=lambda x: x.param_id == "MIS_TAKEOFF_ALT")
check(p is not None and abs(p.param_value - 2.5) < 1e-6 and p.param_type == 9, "read by name: MIS_TAKEOFF_ALT = 2.5 REAL32")
idx = names["NAV_DLL_ACT"].param_index
mav.param_request_read_send(S, C, b"", idx)
p = recv("PARAM_VALUE", cond=lambda x: x.param_index == idx)
check(p is not None and p.param_id == "NAV_DLL_ACT" and p.param_type == 6, "read by index")
# INT32 bytewise.
as_float = struct.unpack("<f", struct.pack("<i", 2))[0]
mav.param_set_send(S, C, b"NAV_DLL_ACT", as_float, 6)
p = recv("PARAM_VALUE", cond=lambda x: x.param_id == "NAV_DLL_ACT")
check(p is not None and struct.unpack("<i", struct.pack("<f", p.param_value))[0] == 2, "INT32 set bytewise, echoed")
mav.param_set_send(S, C, b"MIS_TAKEOFF_ALT", 7.5, 9)
p = recv("PARAM_VALUE", cond=lambda x: x.param_id == "MIS_TAKEOFF_ALT")
check(p is not None and abs(p.param_value - 7.5) < 1e-6, "REAL32 set, echoed")
for bad in (float("nan"), float("inf"), 1e9):
    mav.param_set_send(S, C, b"MIS_TAKEOFF_ALT", bad, 9)
    p = recv("PARAM_VALUE", cond=lambda x: x.param_id == "MIS_TAKEOFF_ALT")
    check(p is not None and abs(p.param_value - 7.5) < 1e-6, "hostile value %r refused, old value echoed" % bad)
mav.param_set_send(S, C, b"SIM_MX_TILT", 95.0, 9)
p = recv("PARAM_VALUE", cond=lambda x: x.param_id == "SIM_MX_TILT")
check(p is not None and abs(p.param_value - 45.0) < 1e-6, "autopilot limit refused by its validation (tilt 95 deg)")
mav.param_set_send(S, C, b"MIS_TAKEOFF_ALT", 2.5, 9)
recv("PARAM_VALUE", cond=lambda x: x.param_id == "MIS_TAKEOFF_ALT")

# Mission round trip: 3 items in frame 6 and frame 3 mixed, then 50 items.
def upload(items, legacy_every=0):
    mav.mission_count_send(S, C, len(items), 0)
    sent = 0
    while True:
        req = recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=3.0)
        if req is None:
            fail("upload stalled after %d items" % sent)
        if req.get_type() == "MISSION_ACK":
            return req.type
        if req.get_type() == "MISSION_REQUEST":
            fail("vehicle sent legacy MISSION_REQUEST")
        it = items[req.seq]
        mav.mission_item_int_send(S, C, req.seq, it["frame"], it["cmd"], 0, 1, 0, it.get("p2", 0.0), 0, float("nan"),
                                  it["lat"], it["lon"], it["alt"], 0)
        sent += 1

def download():
    mav.mission_request_list_send(S, C, 0)
    cnt = recv("MISSION_COUNT")
    if cnt is None:
        fail("no MISSION_COUNT")
    out = []
    for seq in range(cnt.count):
        if seq % 2:
            mav.mission_request_send(S, C, seq, 0)  # legacy request: answered with MISSION_ITEM_INT
        else:
            mav.mission_request_int_send(S, C, seq, 0)
        it = recv("MISSION_ITEM_INT", cond=lambda x: x.seq == seq)
        if it is None:
            fail("no MISSION_ITEM_INT %d" % seq)
        out.append(it)
    mav.mission_ack_send(S, C, 0, 0)
    return out

lat0, lon0 = 473977420, 85455940
items = [dict(frame=6 if i % 2 else 3, cmd=16, lat=lat0 + 100 * i, lon=lon0 + 50 * i, alt=10.0 + i, p2=0.5) for i in range(3)]
check(upload(items) == 0, "3-item upload accepted (frames 3 and 6)")
back = download()
check([(b.x, b.y, b.z, b.command) for b in back] == [(i["lat"], i["lon"], i["alt"], 16) for i in items], "download equals upload")
many = [dict(frame=3, cmd=16, lat=lat0 + 10 * i, lon=lon0, alt=20.0) for i in range(50)]
check(upload(many) == 0, "50-item upload accepted")
check(len(download()) == 50, "50 items downloaded")
check(upload([dict(frame=3, cmd=31000, lat=lat0, lon=lon0, alt=5.0)]) == 3, "unknown mission command -> MAV_MISSION_UNSUPPORTED")
check(len(download()) == 50, "a refused upload keeps the old mission")
mav.mission_clear_all_send(S, C, 0)
ack = recv("MISSION_ACK")
check(ack is not None and ack.type == 0, "clear accepted")
check(len(download()) == 0, "cleared")

# Modes: SET_MODE (packed custom mode) and pymavlink's PX4 mode mapping.
mav.set_mode_send(S, 1, (3 << 16))
hb = recv("HEARTBEAT", timeout=2.0 / a.speedup + 2, cond=lambda x: x.get_srcSystem() == S and x.custom_mode == 3 << 16)
check(hb is not None, "SET_MODE POSCTL reflected in HEARTBEAT")
m.set_mode("LOITER")
hb = recv("HEARTBEAT", timeout=2.0 / a.speedup + 2, cond=lambda x: x.get_srcSystem() == S and x.custom_mode == (4 << 16) | (3 << 24))
check(hb is not None, "pymavlink set_mode('LOITER') -> Hold")
ack = command(176, 1, 6, 0)
check(ack.result in (1, 2), "OFFBOARD refused without setpoints (result %d)" % ack.result)
print("PASS pymavlink_protocol")
