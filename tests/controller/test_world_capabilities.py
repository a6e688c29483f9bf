"""Every world declares what it can tell besides the step (controller/world.py WORLD_CAPABILITIES), so
nothing probes for them: the simulated tank, the simulated tank seen through its camera, the real tank
(here on the simulated camera, no link) and the tests' scripted world."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import load_config
from controller.hardware.world import RealTankWorld
from controller.memory_track import MemoryTrack
from controller.robot.link import LinkCapabilities
from controller.sim.camera import CameraRenderer
from controller.sim.world import SimulatedWorld
from controller.tracking.calibration import Calibration
from controller.tracking.sources import SimulatedCamera
from controller.tracking.world import TrackedWorld
from controller.tracks.writing import TrackWriter
from controller.world import WORLD_CAPABILITIES
from tests.support.scripted_world import ScriptedWorld


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def _worlds(cfg):
    sim = SimulatedWorld(cfg, np.random.default_rng(1), n_fish=1)
    tracked = TrackedWorld(SimulatedWorld(cfg, np.random.default_rng(2), n_fish=1), cfg, resolution=256, seed=2)
    renderer = CameraRenderer(cfg.camera, cfg.tank, resolution_px=256, seed=3)
    inner = SimulatedWorld(cfg, np.random.default_rng(3), n_fish=1, with_robot=False)
    cal = Calibration(renderer.tank_corners_px(), cfg.tank.width_cm, cfg.tank.height_cm)
    real = RealTankWorld(cfg, SimulatedCamera(renderer, inner), cal, None, n_fish=1,
                         background=renderer.render([]))
    return {"simulated": sim, "tracked": tracked, "real": real, "scripted": ScriptedWorld(lambda t, w: (0.0, 0.0))}


def test_every_world_declares_every_capability_and_answers_what_it_is(cfg):
    worlds = _worlds(cfg)
    for name, w in worlds.items():
        for cap in WORLD_CAPABILITIES:
            assert cap in dir(type(w)) or cap in vars(w), f"{name} does not declare {cap}"
        w.observe()
    sim, tracked, real, scripted = (worlds[k] for k in ("simulated", "tracked", "real", "scripted"))
    assert (sim.provides_truth, sim.has_camera, sim.last_frame) == (True, False, None)
    assert (sim.link_state(), sim.latency(), sim.tracking_state()) == (None, None, None)
    assert (scripted.provides_truth, scripted.has_camera, scripted.tracking_state()) == (True, False, None)
    assert tracked.has_camera and tracked.provides_truth and tracked.last_frame is not None
    assert tracked.link_state() is None and tracked.tracking_state().frames == 1
    assert real.has_camera and not real.provides_truth and real.last_frame is not None
    assert real.link_state() is None and real.tracking_state().frames == 1
    assert real.latency().n >= 0
    assert "camera_reconnects" not in real.stats()  # the simulated camera reopens nothing (reconnects None)


def test_links_and_writers_declare_theirs(tmp_path):
    bare = LinkCapabilities()
    assert (bare.tells_camera_pose, bare.poll(), bare.fresh_odometry(1.0), bare.stats()) == (False, None, None, {})
    mem = MemoryTrack(fish_names=["fish_0"], robot_name=None, dt_s=0.04, attrs={})
    assert mem.memory_track() is not None
    w = TrackWriter(tmp_path / "t.hdf5", fish_names=["fish_0"], robot_name=None, dt_s=0.04, attrs={})
    try:
        assert w.memory_track() is None
    finally:
        w.close()
