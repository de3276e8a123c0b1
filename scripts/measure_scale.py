#!/usr/bin/env python3
"""Measures how many octosim vehicles run in real time on this machine, and the command-to-ACK
latency on loopback. A measurement, not a test: it prints figures.

For each instance i the vehicle streams its API link to 127.0.0.1:14540+i (SPEC §9); this script
listens there with pymavlink, reads `time_boot_ms` (simulated time) from the telemetry and compares
its advance with the wall clock over the measurement window. An instance keeps real time when its
simulated time advances at >= 0.97 of wall time.

    python scripts/measure_scale.py --binary target/release/octosim --instances 10 20 50 --seconds 20
"""
import argparse
import statistics
import subprocess
import time

from pymavlink import mavutil


def start(binary, instance, base):
    return subprocess.Popen(
        [binary, "run", "--instance", str(base + instance)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def boot_ms(conn):
    """Newest time_boot_ms seen on conn (drains the socket), or None."""
    newest = None
    while True:
        msg = conn.recv_match(blocking=False)
        if msg is None:
            return newest
        t = getattr(msg, "time_boot_ms", None)
        if t is not None and msg.get_srcSystem() == conn.target_system_expected:
            newest = t if newest is None else max(newest, t)


def measure(binary, count, seconds, base):
    conns = []
    for i in range(count):
        c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + base + i}", source_system=245)
        c.target_system_expected = base + i + 1
        conns.append(c)
    procs = [start(binary, i, base) for i in range(count)]
    try:
        deadline = time.monotonic() + 15
        first = [None] * count
        while time.monotonic() < deadline and any(f is None for f in first):
            for k, c in enumerate(conns):
                if first[k] is None:
                    first[k] = boot_ms(c)
            time.sleep(0.05)
        wall0 = time.monotonic()
        starts = [boot_ms(c) or f for c, f in zip(conns, first)]
        time.sleep(seconds)
        wall = time.monotonic() - wall0
        ends = [boot_ms(c) for c in conns]
        ratios = []
        for s, e in zip(starts, ends):
            ratios.append(0.0 if s is None or e is None else (e - s) / 1000.0 / wall)
        return ratios
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=10)
        for c in conns:
            c.close()


def latency(binary, base, samples=200):
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + base}", source_system=245)
    proc = start(binary, 0, base)
    try:
        conn.wait_heartbeat(timeout=15)
        times = []
        for k in range(samples):
            t0 = time.perf_counter()
            # MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION): ACK and the message.
            conn.mav.command_long_send(base + 1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
            while True:
                msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
                if msg is None or msg.command == 512:
                    break
            if msg is not None:
                times.append((time.perf_counter() - t0) * 1000.0)
        return times
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        conn.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--binary", default="target/release/octosim")
    parser.add_argument("--instances", type=int, nargs="+", default=[10, 25, 50])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--base", type=int, default=100, help="first instance number (keeps clear of 14540)")
    args = parser.parse_args()
    lat = latency(args.binary, args.base)
    if lat:
        print(f"command-to-ACK latency over {len(lat)} commands: median {statistics.median(lat):.2f} ms, "
              f"p95 {sorted(lat)[int(0.95 * len(lat)) - 1]:.2f} ms, max {max(lat):.2f} ms")
    for n in args.instances:
        ratios = measure(args.binary, n, args.seconds, args.base)
        real_time = sum(r >= 0.97 for r in ratios)
        print(f"{n:4d} instances: {real_time} keep real time; sim/wall min {min(ratios):.3f} "
              f"median {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
