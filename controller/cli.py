"""The ``tankside`` command. Each sub-command lives in its own module under controller/commands/
(server commands under server/commands.py) and registers itself with ``register(subparsers)``.

Errors the user can fix (bad options, files, configuration) end with a one-line message on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from controller.config import ConfigError
from controller.errors import UsageError

# (module, attribute) of every command's register function, in the order `--help` lists them.
COMMAND_MODULES = [
    "controller.commands.simulate",
    "controller.commands.analyze",
    "controller.commands.evaluate",
    "controller.commands.stats",
    "controller.commands.track",
    "controller.commands.insilico",
    "controller.commands.config",
    "server.commands",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tankside",
        description="Closed-loop leadership experiments with a robot fish, and a simulated tank.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as err:  # a command whose module is not there yet
            if err.name and name.startswith(err.name):
                continue
            raise
        mod.register(sub)
    return parser


def add_config_option(p: argparse.ArgumentParser) -> None:
    """Every command takes ``--config FILE`` (TOML, see `tankside config`)."""
    p.add_argument("--config", metavar="FILE", help="TOML file overriding the documented defaults")


def fail(message: str) -> "NoReturn":  # type: ignore[name-defined]  # noqa: F821
    raise UsageError(message)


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
