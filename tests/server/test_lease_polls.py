"""The leases' poll for commands sent through other services (server/tank/leases.py), on a real SQLite file
migrated by Alembic: five times a second it only reads, so it commits nothing and leaves every cached GET
answer valid (server/db.py: data_version); a command it takes is a commit."""

from __future__ import annotations

import time

from sqlmodel import Session

from server.db import data_version, make_engine, upgrade
from server.tank.leases import LeaseKeeper, TankCommand
from tests.support.server_process import wait_for


def test_polling_with_no_command_commits_nothing_and_a_taken_command_is_carried_out(tmp_path):
    url = f"sqlite:///{tmp_path / 'tankside.sqlite'}"
    upgrade(url)
    engine = make_engine(url)
    keeper = LeaseKeeper(engine, "service-a", services={})
    before = data_version.value
    for _ in range(5):
        keeper._take_commands()
    assert data_version.value == before, "an empty poll committed (every cached GET answer would be dropped)"
    with Session(engine) as s:
        s.add(TankCommand(tank="t1", trial_id=None, kind="estop", sent_by="service-b", holder="service-a",
                          created_s=time.time()))
        s.commit()
    sent = data_version.value
    keeper._take_commands()
    assert data_version.value > sent  # taking the command is a write

    def answered():
        with Session(engine) as s:
            cmd = s.get(TankCommand, 1)
            return cmd if cmd.done_s is not None else None

    cmd = wait_for(answered, 10, "the command's answer")
    assert cmd.taken_by == "service-a" and cmd.status_code == 404 and "not served by service-a" in cmd.error
    engine.dispose()
