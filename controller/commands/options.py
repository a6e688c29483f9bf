"""The options the `tankside` sub-commands share (``--config FILE``, ``--duration S``, ``--leader``) and the configuration
they give. The command modules and server/commands.py import them from here; controller/cli.py only
registers the commands, so no module imports one that imports it back (tests/package/test_layering.py)."""

from __future__ import annotations

import argparse

from controller.config import MAX_TRIAL_DURATION_S, TanksideConfig, load_config
from controller.errors import UsageError
from controller.modes import Mode

__all__ = ["add_config_option", "add_duration_option", "add_leader_option", "add_mode_option", "check_control",
           "check_duration", "check_mode", "load_leaders", "load_trial_config"]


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


def add_leader_option(p: argparse.ArgumentParser) -> None:
    """Commands that run trials take ``--leader package.module:Class`` (repeatable): a leader not installed,
    importable from PYTHONPATH (docs/leaders.md)."""
    p.add_argument("--leader", action="append", default=[], metavar="MODULE:CLASS",
                   help="a plug-in leader not installed (package.module:Class on PYTHONPATH); repeatable")


def add_mode_option(p: argparse.ArgumentParser) -> None:
    """Commands that run one trial take ``--mode LEADER`` (checked by check_mode) and ``--leader``."""
    p.add_argument("--mode", default=Mode.COMPETENT, metavar="LEADER",
                   help="the leader: competent (default), fixed, random, inverse or a plug-in (docs/leaders.md)")
    add_leader_option(p)


def check_mode(args: argparse.Namespace) -> str:
    """``--mode`` names a leader (the paper's modes, the installed plug-ins and those of ``--leader``)."""
    names = list(load_leaders(args))
    if args.mode not in names:
        raise UsageError(f"--mode must name a leader ({', '.join(names)}), got {args.mode!r}")
    return args.mode


def load_leaders(args: argparse.Namespace) -> dict:
    """The leaders of ``--leader`` made known (also to worker processes); every leader by name. A path that
    does not import or two leaders with one name: UsageError naming them."""
    from controller.leaders import LeaderError, add_leader_paths, available_leaders

    try:
        add_leader_paths(list(getattr(args, "leader", None) or []))
        return available_leaders()
    except LeaderError as err:
        raise UsageError(str(err)) from None


def check_control(args: argparse.Namespace, option: str = "--control") -> str:
    """The control treatment of ``--control NAME``: a leader other than the competent one (the paper's control
    modes or a plug-in; controller.leaders.control_leader_names). Without --control: the leader of the last
    ``--leader``, else fixed. Sets args.control."""
    from controller.leaders import control_leader_names

    specs = load_leaders(args)
    value = args.control
    if value is None:
        paths = list(getattr(args, "leader", None) or [])
        value = next((n for n, s in specs.items() if paths and s.source == f"--leader {paths[-1]}"), Mode.FIXED)
    names = control_leader_names()
    if value not in names:
        raise UsageError(f"{option} must be one of {', '.join(names)} (a leader other than competent), got {value!r}")
    args.control = value
    return value
