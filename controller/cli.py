"""The controller's `tankside` sub-commands: simulate, analyze, evaluate, stats, track, insilico and
config, one module each under controller/commands/. The `tankside` command itself (the root parser,
error handling and the service's commands) is server/cli.py: the controller does not know the server.

Errors the user can fix (bad options, files, configuration) raise ``UsageError`` or ``ConfigError``;
the root prints them as one line on stderr and exits with status 2, never a traceback. The options the
commands share are controller/commands/options.py.
"""

from __future__ import annotations

import argparse

from controller.commands import analyze, config, evaluate, insilico, power, simulate, stats, study, track

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the controller's sub-commands, in the order `tankside --help` lists them."""
    for command in (simulate, analyze, evaluate, stats, track, insilico, study, power, config):
        command.register(sub)
