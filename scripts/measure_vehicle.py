#!/usr/bin/env python3
"""The vehicle's figures for docs/vehicle.md (a measurement, not a test):

1. instances in real time: N vehicles at --speedup 1, each streaming its default telemetry on both
   default links; after T wall seconds each is stopped with SIGINT and prints the simulated time it
   reached. An instance keeps real time when simulated/wall >= 0.97. Instance numbers step by 100
   so that the PX4 port scheme (14540+i, 14580+i) never collides between instances.
2. command-to-ACK latency on loopback (pymavlink, COMMAND_LONG -> COMMAND_ACK).
3. the highest --speedup at which tests/clients/mavsdk_flight.py still passes.

    python scripts/measure_vehicle.py --binary target/release/octosim --instances 25 50 75 100
"""
import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CLIENTS = os.path.join(HERE, "..", "tests", "clients")


def real_time(binary, count, seconds, speedup=1.0):
    procs, spawned = [], []
    for i in range(count):
        spawned.append(time.monotonic())
        procs.append(subprocess.Popen([binary, "run", "--instance", str(1000 + 100 * i), "--sysid", str(i % 250 + 1),
                                       "--speedup", str(speedup)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    time.sleep(seconds)
    stopped = []
    for p in procs:
        p.send_signal(signal.SIGINT)
        stopped.append(time.monotonic())
    ratios = []
    for p, t0, t1 in zip(procs, spawned, stopped):
        _, err = p.communicate(timeout=30)
        m = re.search(r"stopped at t = ([\d.]+) s simulated", err)
        # Wall time from spawn (process start-up included, so this errs low) to SIGINT.
        ratios.append(float(m.group(1)) / (t1 - t0) / speedup if m else 0.0)
    return ratios


def latency(binary, samples):
    from pymavlink import mavutil
    inst = 990
    proc = subprocess.Popen([binary, "run", "--instance", str(inst), "--sysid", "200"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        conn = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % (14540 + inst), source_system=245)
        conn.wait_heartbeat(timeout=10)
        times = []
        for k in range(samples):
            while conn.recv_msg() is not None:
                pass
            t0 = time.perf_counter()
            conn.mav.command_long_send(200, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
            msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
            if msg is not None:
                times.append((time.perf_counter() - t0) * 1000.0)
            time.sleep(0.005)
        return times
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)


def mavsdk_passes(binary, speedup, extra=()):
    inst = 980
    proc = subprocess.Popen([binary, "run", "--instance", str(inst), "--sysid", "201", "--speedup", str(speedup)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, "mavsdk_flight.py", "--port", str(14540 + inst), "--sysid", "201",
                              "--speedup", str(speedup), *extra], cwd=CLIENTS, capture_output=True, text=True, timeout=180)
        ok = out.returncode == 0 and "PASS" in out.stdout
        why = "" if ok else (out.stdout.strip().splitlines() or ["?"])[-1]
        return ok, why
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default="target/release/octosim")
    ap.add_argument("--instances", type=int, nargs="*", default=[25, 50, 75, 100])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--speedups", type=float, nargs="*", default=[10, 20, 30, 50, 75, 100])
    ap.add_argument("--default-of-loss-speedups", type=float, nargs="*", default=[5, 10, 20])
    ap.add_argument("--latency-samples", type=int, default=300)
    a = ap.parse_args()
    if a.latency_samples:
        lat = sorted(latency(a.binary, a.latency_samples))
        print("command-to-ACK latency over %d commands: median %.2f ms, p95 %.2f ms, max %.2f ms"
              % (len(lat), statistics.median(lat), lat[int(0.95 * len(lat)) - 1], lat[-1]), flush=True)
    for n in a.instances:
        r = real_time(a.binary, n, a.seconds)
        print("%4d instances: %d keep real time (sim/wall >= 0.97); min %.3f median %.3f"
              % (n, sum(x >= 0.97 for x in r), min(r), statistics.median(r)), flush=True)
    r = real_time(a.binary, 1, 5.0, speedup=10000.0)[0]
    print("one vehicle as fast as it goes (--speedup 10000): %.0fx real time" % (r * 10000.0), flush=True)
    for s in a.speedups:
        ok, why = mavsdk_passes(a.binary, s)
        print("speedup %5.0fx: mavsdk_flight %s %s" % (s, "PASS" if ok else "FAIL", why), flush=True)
    for s in a.default_of_loss_speedups:
        ok, why = mavsdk_passes(a.binary, s, ["--default-of-loss"])
        print("speedup %5.0fx, COM_OF_LOSS_T 1 s: mavsdk_flight %s %s" % (s, "PASS" if ok else "FAIL", why), flush=True)


if __name__ == "__main__":
    main()
