"""`tankside serve` refuses bad options with one line and exit status 2, before anything starts."""

from __future__ import annotations

import pytest

from server.cli import main


@pytest.mark.parametrize("args, message", [
    (["--tank", "moon"], "tank 'moon' is not available"),
    (["--host", "10.0.0.7"], "refusing to listen on 10.0.0.7"),
    (["--host", "0.0.0.0", "--token", "short"], "at least 8 characters"),
    (["--sim-speed", "0"], "bad setting sim_speed"),
    (["--port", "70000"], "bad setting port"),
    (["--config", "no-such-file.toml"], "configuration file not found"),
])
def test_bad_serve_options(tmp_path, capsys, args, message):
    assert main(["serve", "--data", str(tmp_path / "data"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and err.startswith("tankside serve: ")
    assert not (tmp_path / "data").exists()  # nothing was created


def test_a_bad_configuration_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[protocol]\nacclimatisation_s = -1\n")
    assert main(["serve", "--data", str(tmp_path / "data"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "protocol.acclimatisation_s" in err and len(err.splitlines()) == 1


def test_a_port_in_use_is_one_line(tmp_path, capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert main(["serve", "--data", str(tmp_path / "data"), "--port", str(port), "--no-viewer"]) == 2
    err = capsys.readouterr().err
    assert f"cannot listen on 127.0.0.1:{port}" in err
