"""The options the sub-commands share (controller/commands/options.py): --control takes its names from the
leaders' registry (controller.leaders.control_leader_names), plug-ins included."""

from __future__ import annotations

import argparse

import pytest

from controller import leaders
from controller.commands.options import check_control
from controller.errors import UsageError

PLUGIN = '''
from controller.leaders import Command

class Steady:
    name = "steady"
    def reset(self, seed): pass
    def step(self, obs): return Command((0.0, 0.0), "lead")
'''


@pytest.fixture()
def steady(tmp_path, monkeypatch):
    """A plug-in leader named "steady", known through TANKSIDE_LEADERS (as --leader makes it known)."""
    (tmp_path / "options_test_leader.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(leaders.ENV_VAR, "options_test_leader:Steady")


def test_a_plugin_leader_is_accepted_as_the_control(steady):
    args = argparse.Namespace(control="steady", leader=[])
    assert check_control(args) == "steady" and args.control == "steady"
    assert check_control(argparse.Namespace(control="random", leader=[])) == "random"


def test_an_unknown_control_is_refused_listing_the_registrys_names(steady):
    names = leaders.control_leader_names()
    assert "steady" in names and "wall" in names and "competent" not in names
    with pytest.raises(UsageError) as err:
        check_control(argparse.Namespace(control="bold", leader=[]), option="--control")
    assert str(err.value) == (f"--control must be one of {', '.join(names)} (a leader other than competent), "
                              "got 'bold'")


def test_competent_is_no_control(steady):
    with pytest.raises(UsageError, match="a leader other than competent"):
        check_control(argparse.Namespace(control="competent", leader=[]))


def test_without_control_the_last_leader_path_is_the_control(steady, monkeypatch):
    monkeypatch.delenv(leaders.ENV_VAR)
    args = argparse.Namespace(control=None, leader=["options_test_leader:Steady"])
    assert check_control(args) == "steady"
    assert check_control(argparse.Namespace(control=None, leader=[])) == "fixed"
