"""The typed configuration: documented defaults, TOML round trip, refusal of bad keys and values."""

import math
import subprocess
import sys

import pytest

from controller.config import ConfigError, TanksideConfig, dump_config, load_config


def test_spec_defaults():
    cfg = TanksideConfig()
    assert cfg.dt_s == pytest.approx(0.04)
    assert cfg.metrics.clip_low_cm_s == 2.5 and cfg.metrics.clip_high_cm_s == 10.0
    assert cfg.metrics.interaction_zone_cm == 56.0
    assert cfg.metrics.avoidance_beta == 0.0025 and cfg.metrics.follow_beta == 0.005
    assert cfg.carefulness.eta == 0.075 and cfg.carefulness.fixed_value == 0.528
    assert sum(cfg.carefulness.reference_distribution) == pytest.approx(1.0, abs=1e-5)
    assert cfg.approach.v_max_cm_s == 30.0 and cfg.approach.max_turn_rad == pytest.approx(math.pi / 2)
    assert cfg.lead.speed_factor == 0.8717 and cfg.lead.wait_within_cm == 28.0
    assert cfg.robot.wheel_distance_cm == 8.4 and cfg.robot.speed_cap_cm_s == 35.0
    assert cfg.analysis.bridge_gap_steps == 200 and cfg.analysis.follow_threshold == 0.4


def test_toml_round_trip(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[protocol]\nacclimatisation_s = 5\n[metrics]\ninteraction_zone_cm = 40\n')
    cfg = load_config(path)
    assert cfg.protocol.acclimatisation_s == 5 and cfg.metrics.interaction_zone_cm == 40
    again = tmp_path / "again.toml"
    again.write_text(dump_config(cfg))
    assert load_config(again) == cfg


@pytest.mark.parametrize(
    "text, names",
    [
        ("[metrics]\nbogus = 1\n", "metrics.bogus: unknown key"),
        ("[nosuchsection]\nx = 1\n", "nosuchsection: unknown key"),
        ("[protocol]\ncontrol_rate_hz = -3\n", "protocol.control_rate_hz"),
        ("[carefulness]\nreference_distribution = [1, 2]\n", "carefulness.reference_distribution"),
        ("[metrics]\nclip_low_cm_s = 12\n", "clip_high_cm_s must be greater"),
        ("[approach\n", "not valid TOML"),
    ],
)
def test_bad_configuration_names_the_key(tmp_path, text, names):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert names in str(err.value)


def test_missing_file():
    with pytest.raises(ConfigError, match="not found"):
        load_config("no/such/file.toml")


def test_cli_config_prints_toml_and_refuses_bad_keys(tmp_path):
    out = subprocess.run([sys.executable, "-m", "server.cli", "config"], capture_output=True, text=True)
    assert out.returncode == 0 and "[metrics]" in out.stdout and "interaction_zone_cm = 56.0" in out.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[lead]\nspeed = 3\n")
    out = subprocess.run(
        [sys.executable, "-m", "server.cli", "config", "--config", str(bad)], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert "lead.speed: unknown key" in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
