"""A second ground station on another link while someone else flies: it must get the telemetry
(and see the flight happen), its own ACKs, and none of the other client's ACKs."""
import time

from common import args, check, fail
from pymavlink import mavutil

a = args({"--link-port": dict(type=int, required=True, help="the vehicle's udpin link")})
S = a.sysid
m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % a.link_port, source_system=254, source_component=190)
last_hb = 0.0
def heartbeat():
    global last_hb
    if time.monotonic() - last_hb > 0.5:
        m.mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS
        last_hb = time.monotonic()

heartbeat()
mine, foreign, max_alt, armed_seen, disarmed_after, n_pos = 0, [], 0.0, False, False, 0
m.mav.command_long_send(S, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
deadline = time.monotonic() + 120
while time.monotonic() < deadline:
    heartbeat()
    msg = m.recv_match(blocking=True, timeout=0.1)
    if msg is None or msg.get_srcSystem() != S:
        continue
    t = msg.get_type()
    if t == "COMMAND_ACK":
        if msg.command == 31999 and msg.target_system == 254:
            mine += 1
        else:
            foreign.append((msg.command, msg.target_system))
    elif t == "GLOBAL_POSITION_INT":
        n_pos += 1
        max_alt = max(max_alt, msg.relative_alt / 1000.0)
    elif t == "HEARTBEAT":
        if msg.base_mode & 128:
            armed_seen = True
        elif armed_seen:
            disarmed_after = True
            break
check(mine == 1, "own COMMAND_ACK received once")
check(foreign == [], "no ACKs of the other client's commands: %s" % foreign)
check(armed_seen and disarmed_after, "saw the other client's flight: armed, then disarmed")
check(max_alt > 4.7, "telemetry followed the flight up to %.2f m" % max_alt)
check(n_pos > 50, "%d GLOBAL_POSITION_INT received" % n_pos)
print("PASS pymavlink_observer")
