"""MAVProxy 1.8.75 scripted through its command line (stdin): parameters, arm, takeoff, mode
changes, land. MAVProxy's own `mode NAME` command does not work with PX4 vehicles in 1.8.75 (it
passes pymavlink's PX4 mode tuple where a number is expected), so modes are set with the standard
`long DO_SET_MODE 1 MAIN SUB` as a MAVProxy user of PX4 does."""
import os
import queue
import re
import subprocess
import sys
import tempfile
import threading
import time

from common import args, check, fail

a = args({"--mavproxy": dict(default=None)})
mavproxy = a.mavproxy or os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
workdir = tempfile.mkdtemp(prefix="octosim-mavproxy-")
proc = subprocess.Popen(
    [sys.executable, mavproxy, "--master=udpin:127.0.0.1:%d" % a.port, "--state-basedir", workdir,
     "--default-modules=cmdlong,param,mode,arm,misc,log"],
    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=workdir, bufsize=1)
lines = queue.Queue()
transcript = []

def reader():
    for line in proc.stdout:
        lines.put(line.rstrip("\n"))
threading.Thread(target=reader, daemon=True).start()

def expect(pattern, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    rx = re.compile(pattern)
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.1)
        except queue.Empty:
            continue
        transcript.append(line)
        mm = rx.search(line)
        if mm:
            print("ok   %s: %s" % (what, line.strip()), flush=True)
            return mm
    proc.kill()
    print("\n".join(transcript[-30:]))
    fail("MAVProxy never printed /%s/ (%s) within %.0f s" % (pattern, what, timeout_s))

def poll(cmd, pattern, timeout_s, what):
    """Sends cmd every half second until MAVProxy prints pattern."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        send(cmd)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            try:
                line = lines.get(timeout=0.05)
            except queue.Empty:
                continue
            transcript.append(line)
            if re.search(pattern, line):
                print("ok   %s: %s" % (what, line.strip()), flush=True)
                return
    print("\n".join(transcript[-30:]))
    fail("MAVProxy never printed /%s/ (%s) within %.0f s" % (pattern, what, timeout_s))

def send(cmd):
    proc.stdin.write(cmd + "\n")
    proc.stdin.flush()

def sim(s):
    return s / a.speedup + 5.0

expect(r"Detected vehicle %d:1" % a.sysid, 15, "vehicle detected")
expect(r"Received \d+ parameters", 20, "parameter download")
send("param set MIS_TAKEOFF_ALT 4")
poll("param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+4\.0", 10, "MIS_TAKEOFF_ALT set to 4")
send("param set SIM_MX_TILT 95")
expect(r"max_tilt_deg", 10, "refusal reported (STATUSTEXT)")
poll("param show SIM_MX_TILT", r"SIM_MX_TILT\s+45\.0", 10, "refused autopilot limit keeps its value")
send("arm throttle")
expect(r"^ARMED", 10, "armed")
send("takeoff 5")  # p7 = 5 m AMSL is below the vehicle: PX4 takes off to MIS_TAKEOFF_ALT
expect(r"COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", 10, "takeoff accepted")

def z_now():
    send("status LOCAL_POSITION_NED")
    m = expect(r"LOCAL_POSITION_NED \{.*?, z : (-?[\d.e-]+)", 5, "position")
    return float(m.group(1))

deadline = time.monotonic() + sim(15)
while True:
    z = z_now()
    if abs(z + 4.0) < 0.3:
        break
    if time.monotonic() > deadline:
        fail("did not reach 4 m (z = %.2f)" % z)
    time.sleep(0.5 / a.speedup)
check(True, "hovering at MIS_TAKEOFF_ALT: z = %.2f m" % z)
send("long DO_SET_MODE 1 3 0")
expect(r"^POSCTL>|Mode POSCTL", sim(3), "mode POSCTL")
send("long DO_SET_MODE 1 4 3")
expect(r"^LOITER>|Mode LOITER", sim(3), "mode LOITER (Hold)")
send("long DO_SET_MODE 1 4 6")
expect(r"LAND", sim(3), "mode LAND")
expect(r"^DISARMED", sim(20), "landed and auto-disarmed")
send("exit")
proc.stdin.close()
try:
    proc.wait(timeout=5)
except subprocess.TimeoutExpired:
    proc.kill()
print("PASS mavproxy_session")
