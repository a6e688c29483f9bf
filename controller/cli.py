"""The controller's `tankside` sub-commands: simulate, analyze, evaluate, stats, track, insilico and
config, one module each under controller/commands/. The `tankside` command itself (the root parser,
error handling and the service's commands) is server/cli.py: the controller does not know the server.

Errors the user can fix (bad options, files, configuration) raise ``UsageError`` or ``ConfigError``;
the root prints them as one line on stderr and exits with status 2, never a traceback.
"""

from __future__ import annotations

import argparse

from controller.errors import UsageError

__all__ = ["UsageError", "add_config_option", "register"]


def add_config_option(p: argparse.ArgumentParser) -> None:
    """Every command takes ``--config FILE`` (TOML, see `tankside config`)."""
    p.add_argument("--config", metavar="FILE", help="TOML file overriding the documented defaults")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the controller's sub-commands, in the order `tankside --help` lists them."""
    # imported here: each command module uses add_config_option from this module
    from controller.commands import analyze, config, evaluate, insilico, power, simulate, stats, study, track

    for command in (simulate, analyze, evaluate, stats, track, insilico, study, power, config):
        command.register(sub)
