"""The options the `tankside` sub-commands share (``--config FILE``, ``--duration S``) and the configuration
they give. The command modules and server/commands.py import them from here; controller/cli.py only
registers the commands, so no module imports one that imports it back (tests/package/test_layering.py)."""

from __future__ import annotations

import argparse

from controller.config import MAX_TRIAL_DURATION_S, TanksideConfig, load_config
from controller.errors import UsageError

__all__ = ["add_config_option", "add_duration_option", "check_duration", "load_trial_config"]


def add_config_option(p: argparse.ArgumentParser) -> None:
    """Every command takes ``--config FILE`` (TOML, see `tankside config`)."""
    p.add_argument("--config", metavar="FILE", help="TOML file overriding the documented defaults")


def add_duration_option(p: argparse.ArgumentParser) -> None:
    """Commands that run trials take ``--duration S`` (checked by check_duration, used by load_trial_config)."""
    p.add_argument("--duration", type=float, metavar="S",
                   help="trial duration in s (default: protocol.trial_duration_s)")


def check_duration(args: argparse.Namespace) -> None:
    """``--duration``, if given, is more than 0 and at most the longest trial a configuration takes."""
    if args.duration is not None and not 0 < args.duration <= MAX_TRIAL_DURATION_S:
        raise UsageError(f"--duration must be more than 0 and at most {MAX_TRIAL_DURATION_S} s, got {args.duration:g}")


def load_trial_config(args: argparse.Namespace) -> TanksideConfig:
    """The configuration of ``--config FILE`` (or the defaults) with ``--duration S`` as the trial duration."""
    overrides = {"protocol": {"trial_duration_s": args.duration}} if args.duration is not None else None
    return load_config(args.config, overrides)
