"""MAVLink 2 signing with pymavlink: the signed client gets signed telemetry and ACKs; an unsigned
client, a client with the wrong key and a replayed signed frame get nothing and cannot steer the
vehicle or steal its replies."""
import os
import socket
import time

# Signing needs the MAVLink 2 parser from the start (pymavlink swaps its parser object when it
# upgrades from 1 to 2, and the new one has no key).
os.environ["MAVLINK20"] = "1"

from common import args, check, fail, recv, wait_for
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

a = args({"--key": dict(required=True), "--udpin-port": dict(type=int, required=True)})
key = bytes.fromhex(a.key)
S, C = a.sysid, 1

# The signed client on the API link.
good = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % a.port, source_system=255, source_component=190)
good.setup_signing(key, sign_outgoing=True, link_id=1)
hb = good.wait_heartbeat(timeout=5)
check(hb is not None and hb.get_signed(), "signed HEARTBEAT accepted by pymavlink with the key")

good.mav.command_long_send(S, C, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
ack = recv(good, "COMMAND_ACK", 3, lambda m: m.command == 31999)
check(ack is not None and ack.result == 3 and ack.get_signed(), "signed command answered with a signed ACK")

def armed():
    hb = recv(good, "HEARTBEAT", 3, lambda m: m.get_srcSystem() == S)
    return bool(hb.base_mode & 128)

# A raw socket on the vehicle's udpin link: everything it receives is counted.
def raw_client():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.05)
    return s

def drain(s, seconds):
    got = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            got.append(s.recv(65536))
        except socket.timeout:
            pass
    return got

target = ("127.0.0.1", a.udpin_port)
def packed(sign_key, link_id, msg, ts=None):
    mav = mavlink2.MAVLink(None, srcSystem=250, srcComponent=190)
    if sign_key is not None:
        mav.signing.secret_key = sign_key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = ts if ts is not None else int((time.time() - 1420070400) * 1e5)
    return msg.pack(mav)

arm = lambda: mavlink2.MAVLink_command_long_message(S, C, 400, 0, 1, 0, 0, 0, 0, 0, 0)

unsigned = raw_client()
for _ in range(5):
    unsigned.sendto(packed(None, 0, arm()), target)
got = drain(unsigned, 1.0 / a.speedup + 1.0)
check(got == [], "unsigned client: no reply, no telemetry (%d datagrams)" % len(got))
check(not armed(), "unsigned ARM ignored")

wrong = raw_client()
for _ in range(5):
    wrong.sendto(packed(bytes(32), 2, arm()), target)
got = drain(wrong, 1.0 / a.speedup + 1.0)
check(got == [], "wrong key: no reply, no telemetry (%d datagrams)" % len(got))
check(not armed(), "badly signed ARM ignored")

# Replay: one signed frame (an unknown command, so it is harmless) sent twice.
replayer = raw_client()
frame = packed(key, 3, mavlink2.MAVLink_command_long_message(S, C, 31997, 0, 0, 0, 0, 0, 0, 0, 0))
parser = mavlink2.MAVLink(None)
parser.signing.secret_key = key
parser.signing.allow_unsigned_callback = None
def acks_in(datagrams):
    n = 0
    for d in datagrams:
        for m in parser.parse_buffer(d) or []:
            if m.get_type() == "COMMAND_ACK" and m.command == 31997:
                n += 1
    return n
replayer.sendto(frame, target)
first = acks_in(drain(replayer, 1.0))
replayer.sendto(frame, target)
second = acks_in(drain(replayer, 1.0))
check(first == 1 and second == 0, "signed frame answered once (%d), its replay ignored (%d)" % (first, second))

# A new stream a minute older than the vehicle's clock is a replay too.
old = packed(key, 4, mavlink2.MAVLink_command_long_message(S, C, 31996, 0, 0, 0, 0, 0, 0, 0, 0),
             ts=int((time.time() - 1420070400 - 120) * 1e5))
replayer.sendto(old, target)
check(acks_in(drain(replayer, 1.0)) == 0, "signed frame two minutes old ignored")

# The signed client still works and still gets its replies. (It did not read for a while: its
# socket buffer is full of telemetry, so read that first.)
while good.recv_msg() is not None:
    pass
good.mav.command_long_send(S, C, 400, 0, 1, 0, 0, 0, 0, 0, 0)
ack = recv(good, "COMMAND_ACK", 3, lambda m: m.command == 400)
check(ack is not None and ack.result == 0, "signed ARM accepted (%s)" % ack)
check(armed(), "armed by the signed client")
good.mav.command_long_send(S, C, 400, 0, 0, 0, 0, 0, 0, 0, 0)
recv(good, "COMMAND_ACK", 3, lambda m: m.command == 400)
print("PASS pymavlink_signing")
