"""Helpers shared by the client scripts: argument parsing, deadlines, checks.

Every script takes --port (the UDP port the vehicle's link sends to, where the client listens)
and exits 0 only when every check passed; a failed check prints one line starting with FAIL.
"""
import argparse
import sys
import time


def args(extra=None):
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, required=True, help="UDP port to listen on (the vehicle sends there)")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--speedup", type=float, default=1.0, help="the vehicle's --speedup (scales sim-time waits)")
    for name, kw in (extra or {}).items():
        p.add_argument(name, **kw)
    return p.parse_args()


def fail(msg):
    print("FAIL " + msg, flush=True)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)
    print("ok   " + msg, flush=True)


def wait_for(pred, timeout_s, what, poll_s=0.01):
    """Polls pred() until it returns a truthy value or the wall-clock deadline passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(poll_s)
    fail("timeout after %.1f s waiting for %s" % (timeout_s, what))
