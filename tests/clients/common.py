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


def recv(conn, type_, timeout_s, cond=None):
    """The next message of type_ (a name or a list) on conn that satisfies cond, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=type_, blocking=True, timeout=0.1)
        if msg is not None and (cond is None or cond(msg)):
            return msg
    return None


def command(conn, target, cmd, *params, expect=None, tries=3):
    """COMMAND_LONG with retries (confirmation 0, 1, ...) until its ACK; returns the result."""
    p = list(params) + [0.0] * (7 - len(params))
    for confirmation in range(tries):
        conn.mav.command_long_send(target[0], target[1], cmd, confirmation, *p)
        ack = recv(conn, "COMMAND_ACK", 1.5, lambda x: x.command == cmd)
        if ack is not None:
            if expect is not None and ack.result != expect:
                fail("command %d: result %d, expected %d" % (cmd, ack.result, expect))
            return ack.result
    fail("no COMMAND_ACK for command %d" % cmd)
