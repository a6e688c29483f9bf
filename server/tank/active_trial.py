"""The running trial as a tank's service sees it (server/tank/service.py): its worker process and what the worker
reported; shared by the start (server/tank/start.py), the reader thread, the end (server/tank/end.py) and
the live state (server/tank/live_state.py)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

from controller.config import TanksideConfig
from controller.messages import Finish, NextPrompt, Prompt
from server.tank.trial_process import TrialProcess


@dataclass
class ActiveTrial:
    """The running trial as the service sees it: its worker process and what the worker reported."""

    trial_id: int
    mode: str
    track_path: Path
    cfg: TanksideConfig
    process: TrialProcess | None = None
    pending_prompts: list[Prompt] = field(default_factory=list)
    next_prompt: NextPrompt | None = None  # the worker's last word on the next timed prompt
    t_s: float = 0.0
    step_durations_s: list[float] = field(default_factory=list)
    step_late_s: list[float] = field(default_factory=list)  # how late each step started (s)
    # the worker's Finish once it has ended; the end is then stored by the durable writer (retried)
    ended: Finish | None = None
    worker_done: threading.Event = field(default_factory=threading.Event)
    abort_requested: bool = False  # an abort that came after the worker had ended: stored as aborted
    stop_requested: bool = False  # a stop was sent (a second stop changes nothing: 409)
    store_refused: str | None = None  # why the database refused the end so far (None: not refused)
    finished: threading.Event = field(default_factory=threading.Event)  # the end is stored

    def command(self, cmd) -> None:
        self.process.command(cmd)

    @property
    def camera(self) -> bool:
        """The trial gives camera pictures (GET /api/tanks/NAME/camera.jpg) while it runs."""
        return self.ended is None and self.process is not None and self.process.camera

    @property
    def end_pending(self) -> bool:
        """The worker has ended but its end is not stored yet (the database refused it so far)."""
        return self.ended is not None and not self.finished.is_set()
