"""The person at the tank, as the timeline (docs/method.md §2) sees them: prompted, and acknowledging.

In simulation the :class:`SimulatedExperimenter` acknowledges each prompt after a short reaction time;
on a real tank the :class:`ManualExperimenter` waits for acknowledgements that arrive from the API
(another thread), which is why it is thread-safe.
"""

from __future__ import annotations

import threading
from typing import Protocol

# The prompts of the timeline, by the acknowledgement that answers them: what to do ...
PROMPTS = {
    "door_opened": "Open the door of the start box",
    "lid_removed": "Remove the lid of the start box",
    "box_removed": "Remove the start box",
}
# ... and what the experimenter confirms when it is done (the panel's button).
PROMPTS_DONE = {
    "door_opened": "Door opened",
    "lid_removed": "Lid removed",
    "box_removed": "Box removed",
}


class Experimenter(Protocol):
    def prompt(self, kind: str, t_s: float) -> None:
        """A prompt fell due at trial-record time t_s."""

    def poll(self, t_s: float) -> list[str]:
        """The acknowledgements (prompt kinds) that have arrived by t_s."""


class SimulatedExperimenter:
    """Acknowledges every prompt ``reaction_s`` seconds after it fell due (simulation time)."""

    def __init__(self, reaction_s: float = 2.0) -> None:
        self.reaction_s = reaction_s
        self._due: dict[str, float] = {}

    def prompt(self, kind: str, t_s: float) -> None:
        self._due[kind] = t_s + self.reaction_s

    def poll(self, t_s: float) -> list[str]:
        if not self._due:  # most steps: nothing prompted
            return []
        done = [k for k, t in self._due.items() if t <= t_s]
        for k in done:
            del self._due[k]
        return done


class ManualExperimenter:
    """Waits for acknowledgements given with :meth:`acknowledge` (from the API thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._prompted: set[str] = set()
        self._acks: list[str] = []

    def prompt(self, kind: str, t_s: float) -> None:
        with self._lock:
            self._prompted.add(kind)

    def acknowledge(self, kind: str) -> None:
        if kind not in PROMPTS:
            raise ValueError(f"unknown acknowledgement {kind!r}; expected one of {', '.join(PROMPTS)}")
        with self._lock:
            self._acks.append(kind)

    def poll(self, t_s: float) -> list[str]:
        with self._lock:
            acks, self._acks = self._acks, []
        return acks
