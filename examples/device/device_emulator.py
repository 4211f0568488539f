#!/usr/bin/env python3
"""A reference device for coteleop's UDP device link (docs/device-protocol.md).

It plays the part of a haptic device's driver: it sends the end effector's
position and velocity (or, with --mode force, the operator's force) at a
chosen rate, from sinusoids or from a CSV trace, and prints the force
coteleop sends back and the round-trip latency (its send to the reply that
answers it). Python's standard library only.

    coteleop run scenes/device_master.toml &
    python3 examples/device/device_emulator.py --duration 20

Options make it misbehave the ways a real network does (--drop-every,
--reorder-every, --corrupt-every, --pause-at), to watch the link cope.
"""

import argparse
import csv
import math
import socket
import struct
import sys
import time

MAGIC = b"CTLP"
VERSION = 1
KIND_STATE, KIND_FORCE, KIND_REPLY = 1, 2, 3
FLAG_SAFE, FLAG_CLAMPED = 1, 2
HEADER = struct.Struct("<4sHHQdII")  # 32 bytes: magic, version, kind, seq, t, axes, flags
REPLY_BLOCK = struct.Struct("<QddII")  # 32 bytes: echo seq, echo t, sim time, slaves, 0


def encode(kind, seq, t, values, axes):
    return HEADER.pack(MAGIC, VERSION, kind, seq, t, axes, 0) + struct.pack(
        "<%dd" % len(values), *values
    )


def decode_reply(data):
    """The reply's fields, or None for anything that is not one."""
    if len(data) < HEADER.size + REPLY_BLOCK.size:
        return None
    magic, version, kind, seq, t, axes, flags = HEADER.unpack_from(data, 0)
    if magic != MAGIC or version != VERSION or kind != KIND_REPLY:
        return None
    echo_seq, echo_t, sim_t, slaves, _ = REPLY_BLOCK.unpack_from(data, HEADER.size)
    n = axes * (3 + slaves)
    if len(data) != HEADER.size + REPLY_BLOCK.size + 8 * n:
        return None
    v = struct.unpack_from("<%dd" % n, data, HEADER.size + REPLY_BLOCK.size)
    return {
        "seq": seq,
        "flags": flags,
        "echo_seq": echo_seq,
        "echo_t": echo_t,
        "sim_t": sim_t,
        "force": v[0:axes],
        "x_l": v[axes : 2 * axes],
        "xd_l": v[2 * axes : 3 * axes],
        "slaves": [v[(3 + i) * axes : (4 + i) * axes] for i in range(slaves)],
    }


def read_trace(path, axes):
    """Rows of time_s, then `axes` values (and optionally `axes` velocities)."""
    rows = []
    with open(path, newline="") as f:
        for line_no, row in enumerate(csv.reader(f), 1):
            if not row or row[0].lstrip().startswith("#"):
                continue
            try:
                vals = [float(x) for x in row]
            except ValueError:
                if not rows:
                    continue  # a header
                sys.exit("%s:%d: not numbers: %s" % (path, line_no, row))
            if len(vals) not in (1 + axes, 1 + 2 * axes):
                sys.exit("%s:%d: expected time and %d or %d values" % (path, line_no, axes, 2 * axes))
            rows.append(vals)
    if not rows:
        sys.exit("%s: no samples" % path)
    return rows


def trace_at(rows, t, axes):
    """Linear interpolation of the trace, held at its ends; the velocity is
    the trace's own when it has one, else the slope."""
    if t <= rows[0][0]:
        a = b = rows[0]
    elif t >= rows[-1][0]:
        a = b = rows[-1]
    else:
        lo, hi = 0, len(rows) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if rows[mid][0] <= t:
                lo = mid
            else:
                hi = mid
        a, b = rows[lo], rows[hi]
    span = b[0] - a[0]
    u = (t - a[0]) / span if span > 0 else 0.0
    x = [a[1 + i] + u * (b[1 + i] - a[1 + i]) for i in range(axes)]
    if len(a) == 1 + 2 * axes:
        xd = [a[1 + axes + i] + u * (b[1 + axes + i] - a[1 + axes + i]) for i in range(axes)]
    else:
        xd = [(b[1 + i] - a[1 + i]) / span if span > 0 else 0.0 for i in range(axes)]
    return x, xd


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sim", default="127.0.0.1:47001", help="coteleop's device.bind (host:port)")
    p.add_argument("--bind", default="127.0.0.1:0", help="this side's address (port 0: any)")
    p.add_argument("--mode", choices=["state", "force"], default="state",
                   help="state: X_m and Xdot_m (a device master); force: F_h")
    p.add_argument("--axes", type=int, default=3)
    p.add_argument("--rate", type=float, default=1000.0, help="datagrams per second")
    p.add_argument("--duration", type=float, default=10.0, help="seconds to send")
    # The default lifts the grasp from where the device engages it (0) to
    # 4 cm and back, at rest at the start: 0.02 + 0.02 sin(2 pi 0.2 t - 90 deg).
    p.add_argument("--amplitude", type=float, nargs="+", default=[0.0, 0.0, 0.02],
                   help="sinusoid amplitude per axis, m (or N); one value for every axis")
    p.add_argument("--offset", type=float, nargs="+", default=[0.0, 0.0, 0.02],
                   help="sinusoid offset per axis, m (or N)")
    p.add_argument("--phase-deg", type=float, nargs="+", default=[0.0, 0.0, -90.0],
                   help="sinusoid phase per axis, degrees")
    p.add_argument("--frequency", type=float, nargs="+", default=[0.2],
                   help="sinusoid frequency per axis, Hz")
    p.add_argument("--trace", help="CSV: time_s, values per axis [, velocities per axis]")
    p.add_argument("--drop-every", type=int, default=0, help="do not send every N-th datagram")
    p.add_argument("--reorder-every", type=int, default=0, help="send every N-th datagram after the next")
    p.add_argument("--corrupt-every", type=int, default=0, help="break the magic of every N-th datagram")
    p.add_argument("--pause-at", type=float, nargs=2, metavar=("START_S", "LENGTH_S"),
                   help="stop sending for a while (the link goes safe after its timeout)")
    p.add_argument("--print-every", type=float, default=1.0, help="seconds between printed lines")
    p.add_argument("--out", help="write every reply here as CSV")
    a = p.parse_args()

    host, port = a.sim.rsplit(":", 1)
    sim = (host, int(port))
    bhost, bport = a.bind.rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((bhost, int(bport)))
    sock.setblocking(False)

    per_axis = lambda v: v * a.axes if len(v) == 1 else v
    amp, freq = per_axis(a.amplitude), per_axis(a.frequency)
    offset, phase = per_axis(a.offset), [math.radians(d) for d in per_axis(a.phase_deg)]
    if not all(len(v) == a.axes for v in (amp, freq, offset, phase)):
        sys.exit("--amplitude, --offset, --phase-deg and --frequency take one value or one per axis (%d)"
                 % a.axes)
    trace = read_trace(a.trace, a.axes) if a.trace else None
    kind = KIND_STATE if a.mode == "state" else KIND_FORCE

    out = open(a.out, "w", newline="") if a.out else None
    if out:
        w = csv.writer(out)
        w.writerow(["recv_s", "rtt_us", "sim_t", "flags"] + ["f%d" % i for i in range(a.axes)]
                   + ["x_l%d" % i for i in range(a.axes)])

    period = 1.0 / a.rate
    sent_at = {}  # seq -> send time, for the round trip
    rtts_us, replies, safe, clamped = [], 0, 0, 0
    held_back = None
    seq = 0
    start = time.monotonic()
    next_send = start
    next_print = start + a.print_every
    last = None
    while True:
        now = time.monotonic()
        t = now - start
        if t >= a.duration:
            break
        if now >= next_send:
            next_send += period
            seq += 1
            if trace:
                x, xd = trace_at(trace, t, a.axes)
            else:
                w_ = [2 * math.pi * f for f in freq]
                x = [offset[i] + amp[i] * math.sin(w_[i] * t + phase[i]) for i in range(a.axes)]
                xd = [amp[i] * w_[i] * math.cos(w_[i] * t + phase[i]) for i in range(a.axes)]
            values = x + xd if kind == KIND_STATE else x
            msg = encode(kind, seq, now, values, a.axes)
            paused = a.pause_at and a.pause_at[0] <= t < a.pause_at[0] + a.pause_at[1]
            if a.corrupt_every and seq % a.corrupt_every == 0:
                msg = b"XXXX" + msg[4:]
            if paused or (a.drop_every and seq % a.drop_every == 0):
                pass
            elif a.reorder_every and seq % a.reorder_every == 0:
                held_back = msg
            else:
                sock.sendto(msg, sim)
                sent_at[seq] = now
                if held_back is not None:
                    sock.sendto(held_back, sim)  # older than the one just sent
                    held_back = None
        while True:
            try:
                data, _ = sock.recvfrom(4096)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                break  # coteleop not listening yet
            r = decode_reply(data)
            if r is None:
                continue
            recv = time.monotonic()
            replies += 1
            safe += bool(r["flags"] & FLAG_SAFE)
            clamped += bool(r["flags"] & FLAG_CLAMPED)
            rtt = None
            s0 = sent_at.pop(r["echo_seq"], None)
            if s0 is not None:
                rtt = (recv - s0) * 1e6
                rtts_us.append(rtt)
            last = r
            if out:
                w.writerow([recv - start, rtt if rtt is not None else "", r["sim_t"], r["flags"]]
                           + list(r["force"]) + list(r["x_l"]))
        if len(sent_at) > 10000:  # replies that never came
            for k in sorted(sent_at)[:5000]:
                del sent_at[k]
        if now >= next_print and last is not None:
            next_print += a.print_every
            f = " ".join("%+.3f" % v for v in last["force"])
            print("t %6.2f s  sim %6.2f s  F_m [%s] N%s%s" % (
                t, last["sim_t"], f,
                "  SAFE" if last["flags"] & FLAG_SAFE else "",
                "  clamped" if last["flags"] & FLAG_CLAMPED else ""), flush=True)
        sleep = next_send - time.monotonic()
        if sleep > 0:
            time.sleep(min(sleep, 0.0005))

    if out:
        out.close()
    print("sent %d datagrams, got %d replies (%d safe, %d clamped)" % (seq, replies, safe, clamped))
    if rtts_us:
        rtts_us.sort()
        q = lambda f: rtts_us[min(len(rtts_us) - 1, int(f * len(rtts_us)))]
        print("round trip (send to the reply that answers it): p50 %.0f us, p99 %.0f us, max %.0f us over %d"
              % (q(0.5), q(0.99), rtts_us[-1], len(rtts_us)))
    return 0 if replies else 1


if __name__ == "__main__":
    sys.exit(main())
