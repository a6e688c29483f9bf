"""The `tankside` command (server/cli.py): every sub-command is listed and has working help; errors the
user can fix are one line with exit status 2."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from server.cli import build_parser, main

COMMANDS = ("simulate", "analyze", "evaluate", "stats", "track", "insilico", "config", "serve", "db", "client")


def sub_commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    listed = {line.split()[0] for line in out.splitlines() if line.startswith("    ") and line.split()}
    assert set(COMMANDS) <= listed


def test_every_command_has_working_help():
    for name, parser in sub_commands(build_parser()).items():
        text = parser.format_help()
        assert text.startswith(f"usage: tankside {name}"), name
        for nested in (sub_commands(parser) if any(isinstance(a, argparse._SubParsersAction)
                                                   for a in parser._actions) else {}).values():
            assert nested.format_help().startswith(f"usage: tankside {name} ")


def test_a_bad_configuration_is_one_line_with_status_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "server.cli", "config", "--config", str(tmp_path / "none.toml")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("tankside config: ")


@pytest.mark.parametrize("command", ["simulate", "insilico", "study", "power"])
@pytest.mark.parametrize("duration", ["0", "-5", "86401", "1e9"])
def test_every_trial_command_refuses_a_duration_out_of_range(command, duration, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([command, "--duration", duration]) == 2
    err = capsys.readouterr().err
    assert err == f"tankside {command}: --duration must be more than 0 and at most 86400 s, got {float(duration):g}\n"
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


@pytest.mark.parametrize("command", ["simulate", "insilico", "study", "power"])
def test_every_trial_command_takes_the_longest_duration(command):
    from controller.commands.options import check_duration, load_trial_config

    parser = sub_commands(build_parser())[command]
    args = parser.parse_args(["--duration", "86400"])
    check_duration(args)
    assert load_trial_config(args).protocol.trial_duration_s == 86400.0
    assert load_trial_config(parser.parse_args([])).protocol.trial_duration_s == 600.0
