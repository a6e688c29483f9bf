"""The encoder's own process (``python -m controller.video.encoder_process``), started by VideoRecorder
so that encoding never shares the control loop's GIL.

Frames come through shared memory: ``slots`` frames of ``height`` x ``width`` bytes in the block named
on the command line. The parent writes ``"<slot> <t_s> <dropped>\\n"`` to stdin once the frame is in the
slot (drawn there by the camera, or copied); this process encodes it, then answers ``"free <slot>\\n"`` on stdout, so that the slot can be
used again, appends the frame's line to the times file, and after a refused write answers
``"stopped <why>\\n"`` once. ``"end\\n"`` (or the end of stdin: the parent died) finishes the file;
the last line is ``"done <frames>\\n"``. ``"ready\\n"`` first, once the file is open.
"""

from __future__ import annotations

import json
import os
import sys
from fractions import Fraction
from multiprocessing import shared_memory

import numpy as np

TIME_BASE = Fraction(1, 1000)


ENCODER_NICE = 10  # below the control loop: on a busy machine the encoder yields (and drops frames), not the step


def main(argv: list[str]) -> int:
    import av

    spec = json.loads(argv[0])
    try:  # the frames are best effort (a late one is dropped); the control step is not
        os.nice(ENCODER_NICE)
    except OSError:
        pass
    shm = shared_memory.SharedMemory(name=spec["shm"])
    try:  # the name goes at once: no crash of either process can leave the block behind
        shm.unlink()  # (also takes it off this process's resource tracker, which registered it at attach)
    except (FileNotFoundError, KeyError):
        pass
    h, w, n = spec["height"], spec["width"], spec["slots"]
    slots = np.ndarray((n, h, w), np.uint8, buffer=shm.buf)
    out = av.open(spec["path"], "w", options=spec["muxer_options"])
    stream = out.add_stream(spec["encoder"], rate=spec["rate"], options=spec["options"])
    stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
    stream.gop_size = spec["gop"]
    stream.codec_context.time_base = TIME_BASE
    stream.codec_context.thread_count = 1
    times = open(spec["times"], "w", buffering=1)  # noqa: SIM115
    reply = sys.stdout
    frames, last_pts, stopped = 0, None, False

    def say(text: str) -> None:
        reply.write(text + "\n")
        reply.flush()

    say("ready")
    for line in sys.stdin:
        parts = line.split()
        if not parts or parts[0] == "end":
            break
        slot, t_s, dropped = int(parts[0]), float(parts[1]), int(parts[2])
        freed = False  # "free <slot>" once per frame, also when the muxing fails after the conversion
        if not stopped:
            try:
                pts = round(t_s / TIME_BASE)
                if last_pts is None or pts > last_pts:
                    vf = av.VideoFrame.from_numpy_buffer(slots[slot], format="gray")
                    vf.pts, vf.time_base = pts, TIME_BASE
                    packets = stream.encode(vf)  # the frame is converted (copied) here: the slot is free
                    say(f"free {slot}")
                    freed = True
                    for p in packets:
                        out.mux(p)
                    last_pts = pts
                    frames += 1
                    times.write(f"{t_s:.4f} {dropped}\n")
                    continue
            except (OSError, av.FFmpegError, ValueError) as err:
                stopped = True
                say("stopped " + f"the video stopped at t = {t_s:.1f} s: {err}".replace("\n", " "))
        if not freed:
            say(f"free {slot}")
    try:
        if not stopped:
            for p in stream.encode():
                out.mux(p)
        out.close()
        times.close()
    except Exception as err:  # noqa: BLE001 - a full disk at the very end: the frames before stay
        say("stopped " + f"the video could not be closed: {err}".replace("\n", " "))
    del slots
    shm.close()
    say(f"done {frames}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
