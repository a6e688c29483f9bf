"""A stand-in for BioTracker: replays a track file's poses over TCP in BioTracker's position format.

    python -m tests.support.fake_biotracker TRACK.hdf5 --listen 127.0.0.1:0 --rate 25 [--robot-flag] [--garbage]

Listens like BioTracker (controller.hardware.biotracker documents the format), prints
``listening HOST:PORT`` on stdout once it accepts connections, then, for each client that connects,
writes one message per step of the track (fish first with ids 1.., the replica last, flagged ``T`` with
``--robot-flag``), in BioTracker's arena frame (origin at the tank's top-left, y down), at ``--rate``
messages per second, and closes the connection after the last step. ``--garbage`` writes a line that is
not a position message first (the reader must skip it).
"""

from __future__ import annotations

import argparse
import math
import socket
import sys
import threading
import time

from controller.hardware.biotracker import BioTrackerEntity, format_positions
from controller.tracks import read_track


def messages(path: str, width_cm: float, height_cm: float, robot_flag: bool) -> list[str]:
    tr = read_track(path)
    ents = tr.fish + ([tr.robot] if tr.robot is not None else [])
    out = []
    for k in range(tr.n_steps):
        row = []
        for i, e in enumerate(ents):
            x, y = e.positions[k]
            c, s = e.orientations[k]
            if not (math.isfinite(x) and math.isfinite(y)):
                x = y = h = math.nan
            else:
                h = math.atan2(s, c)
            is_robot = e.category == "robot"
            # world (centre, y up) -> BioTracker's arena (top-left, y down); angles change sign with y
            row.append(BioTrackerEntity(i + 1, x + 0.5 * width_cm, 0.5 * height_cm - y, -h, 3.0, 1.0,
                                        int(time.time() * 1000), is_robot and robot_flag))
        out.append(format_positions(k, row))
    return out


def serve(conn: socket.socket, lines: list[str], rate: float, garbage: bool) -> None:
    period = 1.0 / rate
    t0 = time.perf_counter()
    try:
        if garbage:
            conn.sendall(b"this is not a position message\n")
        for k, line in enumerate(lines):
            conn.sendall(line.encode("ascii"))
            delay = t0 + (k + 1) * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    except OSError:
        pass
    finally:
        conn.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.support.fake_biotracker")
    p.add_argument("track")
    p.add_argument("--listen", default="127.0.0.1:0")
    p.add_argument("--rate", type=float, default=25.0)
    p.add_argument("--tank-cm", default="100x100")
    p.add_argument("--robot-flag", action="store_true")
    p.add_argument("--garbage", action="store_true")
    a = p.parse_args(argv)
    w, h = (float(v) for v in a.tank_cm.split("x"))
    lines = messages(a.track, w, h, a.robot_flag)
    host, _, port = a.listen.rpartition(":")
    srv = socket.create_server((host, int(port)))
    print(f"listening {srv.getsockname()[0]}:{srv.getsockname()[1]}", flush=True)
    try:
        while True:
            conn, _ = srv.accept()
            threading.Thread(target=serve, args=(conn, lines, a.rate, a.garbage), daemon=True).start()
    except KeyboardInterrupt:
        return 0
    finally:
        srv.close()


if __name__ == "__main__":
    sys.exit(main())
