"""``python -m controller.hardware``: run one trial on the real tank (or the emulator) from a terminal.

    python -m controller.hardware --camera 0 --tank-corners "x,y;x,y;x,y;x,y" --robot-udp robot-bridge.local:9000 \
        --mode competent --seed 1 --out trial.hdf5 [--background empty.png] [--config FILE] [--leader MODULE:CLASS]

The trial is paced in real time (controller.pacing.PacedRunner). Prompts and camera events are printed;
press Enter when you have done what a prompt asks (or type ``door``, ``lid``, ``box``), ``stop`` ends the
trial early (the data are kept), ``abort`` ends it without counting it. The summary is printed as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading

from controller.experimenter import PROMPTS

WORDS = {"door": "door_opened", "lid": "lid_removed", "box": "box_removed"}


def main(argv: list[str] | None = None) -> int:
    from controller.commands.options import add_mode_option, check_mode
    from controller.config import ConfigError, load_config
    from controller.errors import UsageError
    from controller.hardware.trial import real_trial
    from controller.hardware.world import HardwareError
    from controller.pacing import PacedRunner

    p = argparse.ArgumentParser(prog="python -m controller.hardware", description=__doc__.split("\n\n")[0])
    p.add_argument("--camera", required=True, help="device index (0), video file or stream URL")
    p.add_argument("--tank-corners", required=True, metavar="X,Y;X,Y;X,Y;X,Y",
                   help="the tank's corners in pixels, clockwise from the top-left")
    p.add_argument("--robot-udp", metavar="HOST:PORT", help="the robot's UDP address")
    add_mode_option(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fish", type=int, default=1)
    p.add_argument("--out", required=True, metavar="FILE", help="track file to write (.hdf5)")
    p.add_argument("--background", metavar="IMAGE", help="an image of the empty tank")
    p.add_argument("--config", metavar="FILE", help="TOML configuration")
    args = p.parse_args(argv)
    try:
        check_mode(args)
        cfg = load_config(args.config)
        run = real_trial(cfg, args.mode, args.seed, args.out, camera=args.camera, tank_corners=args.tank_corners,
                         robot_udp=args.robot_udp, n_fish=args.fish, background=args.background)
    except (UsageError, HardwareError, ConfigError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    def on_event(ev) -> None:
        if ev.type == "prompt":
            print(f"[{ev.t_s:7.2f} s] >>> {PROMPTS[ev.prompt_kind]}, then press Enter", file=sys.stderr, flush=True)
        elif ev.type in ("camera", "stage", "ack"):
            print(f"[{ev.t_s:7.2f} s] {ev.type}: {ev.text}", file=sys.stderr, flush=True)

    done = threading.Event()
    result: dict = {}

    def on_finish(summary, status) -> None:
        result.update(summary=summary, status=status)
        done.set()

    runner = PacedRunner(run, on_event=on_event, on_finish=on_finish)
    runner.start()

    def read_keys() -> None:
        for line in sys.stdin:
            word = line.strip().lower()
            try:
                if word == "stop":
                    runner.request_stop()
                elif word == "abort":
                    runner.abort()
                elif word in WORDS:
                    runner.acknowledge(WORDS[word])
                elif word == "":
                    if run.pending_prompts:
                        runner.acknowledge(run.pending_prompts[0])
                    else:
                        print("no prompt is pending", file=sys.stderr, flush=True)
                elif word:
                    print("type Enter (acknowledge the prompt), door, lid, box, stop or abort", file=sys.stderr)
            except ValueError as err:
                print(f"error: {err}", file=sys.stderr)

    threading.Thread(target=read_keys, name="keys", daemon=True).start()
    try:
        while not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        runner.abort("interrupted (Ctrl-C)")
        done.wait(5.0)
    runner.join(5.0)
    if runner.error:
        print(runner.error, file=sys.stderr)
        return 1
    print(json.dumps({"status": result.get("status"), "summary": result.get("summary"),
                      "hardware": run.world.stats()}, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
