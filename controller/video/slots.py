"""Which slot of the recorder's shared-memory ring a frame goes to (the bookkeeping only, no memory).

The ring has ``n`` slots of one frame each. A slot is in one of three states:

- **free**: the encoder has converted the frame it held (it answered "free <slot>");
- **handed out**: the camera (the simulated renderer, a file source) writes the step's frame into it
  (:meth:`FrameSlots.hand_out`), so that recording needs no copy of the frame in the control step;
- **encoding**: offered to the encoder, which reads it until it says "free <slot>"; never handed out
  and never written meanwhile.

Slots are handed out oldest-freed first, so the slot a frame was just encoded from is reused as late as
the ring allows (the live view's JPEG of ``world.last_frame`` reads the previous step's slot). A step whose
camera asked for a slot while none was free has its frame **dropped and counted**: never waited for,
never copied in later. docs/video.md.
"""

from __future__ import annotations

from collections import deque


class FrameSlots:
    """The state of ``n`` slots; the control step's thread is the only user (no lock)."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"the video's ring needs at least one slot, got {n}")
        self.n = int(n)
        self._free: deque[int] = deque(range(self.n))
        self.handed_out: int | None = None  # the slot the camera writes this step's frame into
        self.encoding: set[int] = set()  # offered, not yet freed by the encoder
        self._short = False  # the camera asked this step and found no free slot: the frame is dropped

    @property
    def free(self) -> int:
        return len(self._free)

    def hand_out(self) -> int | None:
        """The slot for the next frame (the same one until it is offered), or None when every slot is
        being encoded: the camera then writes the frame elsewhere and :meth:`take` drops it."""
        if self.handed_out is not None:
            return self.handed_out
        if not self._free:
            self._short = True
            return None
        self._short = False
        self.handed_out = self._free.popleft()
        return self.handed_out

    def take(self, in_place: bool) -> int | None:
        """The slot the offered frame is encoded from (the encoder holds it from now on), or None: the frame
        is dropped. ``in_place``: the frame was written into the handed-out slot; else it lies elsewhere and
        is to be copied into the returned slot (a camera that cannot write into the ring)."""
        if in_place:
            if self.handed_out is None:
                raise ValueError("a frame offered as written in place, but no slot was handed out")
            slot, self.handed_out = self.handed_out, None
        elif self._short:  # asked for a slot and found none: dropped, not copied in late
            self._short = False
            return None
        elif self.handed_out is not None:
            slot, self.handed_out = self.handed_out, None
        elif self._free:
            slot = self._free.popleft()
        else:
            return None
        self.encoding.add(slot)
        return slot

    def freed(self, slot: int) -> bool:
        """The encoder has converted the frame of ``slot``: it may be handed out again. False (and nothing
        changes) for a slot that is not being encoded, so that a repeated answer cannot free a slot twice."""
        if slot not in self.encoding:
            return False
        self.encoding.discard(slot)
        self._free.append(slot)
        return True
