"""``python -m controller.hardware.background``: photograph the empty tank for the tracker's background.

    python -m controller.hardware.background --camera 0 --out empty.png [--frames 25] [--interval 0.2]

The image is the per-pixel median of ``--frames`` frames taken ``--interval`` s apart, so anything that
moves through the view meanwhile (a hand, the replica driven around) disappears from it. Take it before the
fish goes in, with the replica off the floor or moving, and the start box in place; give it to the trial as
``background=`` / ``--background``. Without it the trial takes the median of its own first frames, in which
a replica that stands still would hide itself.
"""

from __future__ import annotations

import argparse
import sys

import cv2

from controller.hardware.settings import DEFAULT


def main(argv: list[str] | None = None) -> int:
    from controller.hardware.trial import open_camera
    from controller.hardware.world import HardwareError, sample_background

    p = argparse.ArgumentParser(prog="python -m controller.hardware.background", description=__doc__.split("\n\n")[0])
    p.add_argument("--camera", required=True, help="device index (0), video file or stream URL")
    p.add_argument("--out", required=True, help="image file to write (.png)")
    p.add_argument("--frames", type=int, default=25, help="frames in the median (default 25)")
    p.add_argument("--interval", type=float, default=DEFAULT.background_interval_s, help="s between frames")
    args = p.parse_args(argv)
    if args.frames < 3 or args.interval < 0:
        print("error: --frames must be at least 3 and --interval not negative", file=sys.stderr)
        return 2
    try:
        src = open_camera(args.camera, DEFAULT)
        try:
            img = sample_background(src, args.frames, args.interval, DEFAULT.frame_timeout_s)
        finally:
            src.close()
    except HardwareError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if not cv2.imwrite(args.out, img):
        print(f"error: cannot write {args.out} (unknown image extension or folder missing)", file=sys.stderr)
        return 2
    print(f"wrote {args.out} ({img.shape[1]}x{img.shape[0]} px, median of {args.frames} frames)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
