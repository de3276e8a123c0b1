#!/usr/bin/env python3
"""Measures how many octosim vehicles run in real time on this machine, and the command-to-ACK
latency on loopback. A measurement, not a test: it prints figures.

Each instance gets an extra `--link udpout:127.0.0.1:P` to a port of its own, where this script
listens with pymavlink, reads `time_boot_ms` (simulated time) from the telemetry and compares its
advance with the wall clock over the measurement window. An instance keeps real time when its
simulated time advances at >= 0.97 of wall time. Instance numbers skip 40..79: with PX4 SITL's
port scheme (API link local 14580+i, remote 14540+i) instance i+40 would stream into instance i.

    python scripts/measure_scale.py --binary target/release/octosim --instances 10 20 50 --seconds 20
"""
import argparse
import statistics
import subprocess
import time

from pymavlink import mavutil


def instance_numbers(count):
    """Instance numbers without two 40 apart (see the module doc)."""
    numbers = [i for i in range(400) if (i // 40) % 2 == 0]
    return numbers[:count]


def start(binary, instance, port, sysid=1):
    return subprocess.Popen(
        [binary, "run", "--instance", str(instance), "--sysid", str(sysid), "--link", f"udpout:127.0.0.1:{port}"],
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
        if t is not None and msg.get_srcSystem() == conn.expected_sysid:
            newest = t if newest is None else max(newest, t)


def measure(binary, count, seconds, base_port):
    conns = []
    numbers = instance_numbers(count)
    for k, instance in enumerate(numbers):
        c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base_port + k}", source_system=245)
        c.expected_sysid = k + 1
        conns.append(c)
    procs = [start(binary, instance, base_port + k, k + 1) for k, instance in enumerate(numbers)]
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
        ends = list(starts)
        # Keep draining: a full socket buffer would drop the newest datagrams.
        while time.monotonic() - wall0 < seconds:
            for k, c in enumerate(conns):
                ends[k] = boot_ms(c) or ends[k]
            time.sleep(0.02)
        wall = time.monotonic() - wall0
        ends = [boot_ms(c) or e for c, e in zip(conns, ends)]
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


def latency(binary, base_port, samples=200):
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base_port}", source_system=245)
    proc = start(binary, 0, base_port)
    try:
        conn.wait_heartbeat(timeout=15)
        times = []
        for k in range(samples):
            t0 = time.perf_counter()
            # MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION): ACK and the message.
            conn.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
            while True:
                msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
                if msg is None or msg.command == 512:
                    break
            # The AUTOPILOT_VERSION that follows, so that nothing of this command is left queued.
            conn.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=2)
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
    parser.add_argument("--port", type=int, default=25000, help="first listening port")
    args = parser.parse_args()
    lat = latency(args.binary, args.port)
    if lat:
        print(f"command-to-ACK latency over {len(lat)} commands: median {statistics.median(lat):.2f} ms, "
              f"p95 {sorted(lat)[int(0.95 * len(lat)) - 1]:.2f} ms, max {max(lat):.2f} ms")
    for n in args.instances:
        ratios = measure(args.binary, n, args.seconds, args.port)
        real_time = sum(r >= 0.97 for r in ratios)
        print(f"{n:4d} instances: {real_time} keep real time; sim/wall min {min(ratios):.3f} "
              f"median {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
