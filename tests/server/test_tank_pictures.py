"""A simulated tank's calibration pictures (server/tank/setup.py): the empty camera is rendered once per camera
and tank configuration and kept, read-only; another configuration renders its own."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import load_config
from controller.sim.camera import CameraRenderer
from server.tank.setup import TankSetup, snapshot, take_background


def _setup() -> TankSetup:
    return TankSetup(name="sim-a", kind="sim")


def test_the_simulated_pictures_are_the_rendered_empty_tank_made_once():
    cfg = load_config(None)
    one = snapshot(_setup(), cfg)
    assert one is snapshot(_setup(), cfg)  # kept
    assert np.array_equal(one, CameraRenderer(cfg.camera, cfg.tank, seed=1).render([]))
    with pytest.raises(ValueError):
        one[0, 0] = 0  # read-only: no request can change what the next one gets
    background = take_background(_setup(), cfg)
    frames = CameraRenderer(cfg.camera, cfg.tank, seed=1)
    median = np.median(np.stack([frames.render([]) for _ in range(3)]), axis=0).astype(np.uint8)
    assert np.array_equal(background, median) and background is take_background(_setup(), cfg)


def test_another_camera_or_tank_renders_its_own():
    cfg = load_config(None)
    small = cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"resolution_px": 256})})
    wide = cfg.model_copy(update={"tank": cfg.tank.model_copy(update={"width_cm": cfg.tank.width_cm + 20})})
    base = snapshot(_setup(), cfg)
    assert snapshot(_setup(), small).shape == (256, 256) != base.shape
    assert not np.array_equal(snapshot(_setup(), wide), base)
