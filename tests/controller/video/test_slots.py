"""The hand-out rule of the recorder's ring (controller/video/slots.py): a slot being encoded is never
handed out (so never overwritten), and a frame that finds no free slot is dropped, never copied in late."""

from __future__ import annotations

import pytest

from controller.video.slots import FrameSlots


def test_a_slot_being_encoded_is_never_handed_out_until_the_encoder_frees_it():
    ring = FrameSlots(3)
    encoding = []
    for _ in range(3):
        slot = ring.hand_out()
        assert slot is not None and slot not in encoding
        assert ring.hand_out() == slot  # the same slot until its frame is offered
        assert ring.take(in_place=True) == slot
        encoding.append(slot)
    assert ring.encoding == set(encoding) and ring.free == 0
    assert ring.hand_out() is None  # all three being encoded: none is handed out again
    assert ring.take(in_place=False) is None  # the frame drawn elsewhere meanwhile is dropped
    assert ring.freed(encoding[1])
    assert ring.hand_out() == encoding[1]  # only the freed one comes back
    assert ring.encoding == {encoding[0], encoding[2]}


def test_a_frame_that_found_no_free_slot_is_dropped_even_when_a_slot_frees_before_the_offer():
    ring = FrameSlots(1)
    assert ring.hand_out() == 0 and ring.take(in_place=True) == 0
    assert ring.hand_out() is None  # the camera asks: every slot is being encoded
    ring.freed(0)  # the encoder frees it while the step goes on
    assert ring.take(in_place=False) is None  # dropped: not copied in late
    assert ring.hand_out() == 0  # the next step's frame gets it
    assert ring.take(in_place=True) == 0


def test_slots_come_back_oldest_freed_first_and_a_repeated_free_changes_nothing():
    ring = FrameSlots(4)
    for _ in range(4):
        ring.hand_out()
        ring.take(in_place=True)
    for slot in (2, 0, 3):
        assert ring.freed(slot)
    assert not ring.freed(0)  # already free: not listed twice
    assert not ring.freed(7)
    got = []
    for _ in range(3):
        got.append(ring.hand_out())
        ring.take(in_place=True)
    assert got == [2, 0, 3] and ring.hand_out() is None


def test_a_frame_from_elsewhere_is_copied_into_a_free_slot_and_in_place_needs_a_handed_out_slot():
    ring = FrameSlots(2)
    with pytest.raises(ValueError, match="no slot was handed out"):
        ring.take(in_place=True)
    assert ring.take(in_place=False) == 0  # a live camera's own array: into the first free slot
    handed = ring.hand_out()
    assert handed == 1
    assert ring.take(in_place=False) == 1  # offered from elsewhere after all: copied into the handed-out slot
    assert ring.take(in_place=False) is None  # none free and none handed out: dropped
    with pytest.raises(ValueError, match="at least one slot"):
        FrameSlots(0)
