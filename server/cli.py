"""The ``tankside`` command: the controller's sub-commands (controller/cli.py) and the service's
(server/commands.py) under one parser.

Errors the user can fix (bad options, files, configuration) end with a one-line message on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

from controller import cli as controller_cli
from controller.config import ConfigError
from controller.errors import UsageError
from server import commands as service_commands
from server import report_cli, retrack_cli
from server.access import token_cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tankside",
        description="Closed-loop leadership experiments with a robot fish, and a simulated tank.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    controller_cli.register(sub)
    service_commands.register(sub)
    report_cli.register(sub)  # `tankside report`: files (controller) or a stored experiment (service)
    retrack_cli.register(sub)  # `tankside retrack`: a stored trial's video tracked again (docs/video.md)
    token_cli.register(sub)  # `tankside token`: per-person access tokens (server/access/tokens.py)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (UsageError, ConfigError) as err:
        print(f"tankside {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `tankside ... | head`: the reader went away; that is not an error
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0


if __name__ == "__main__":
    sys.exit(main())
