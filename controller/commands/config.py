"""`tankside config`: print the effective configuration as TOML."""

from __future__ import annotations

import argparse

from controller.commands.options import add_config_option
from controller.config import dump_config, load_config


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="print the effective configuration (documented defaults + --config) as TOML")
    add_config_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(dump_config(load_config(args.config)), end="")
    return 0
