"""Detection stages on synthetic images: background, threshold, area filter, moments, axis, split."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from controller.tracking.background import BackgroundError, BackgroundModel, median_background
from controller.tracking.detection import Detector, merge_rects, split_blob

FLOOR = 200


def floor(h=400, w=400, seed=0, sigma=2.0):
    rng = np.random.default_rng(seed)
    return np.clip(FLOOR + rng.normal(0, sigma, (h, w)), 0, 255).astype(np.uint8)


def ellipse(img, c, axes, angle_deg, level=60):
    # sub-pixel centre with shift=4 (1/16 px)
    cv2.ellipse(img, (round(c[0] * 16), round(c[1] * 16)), (round(axes[0] * 16), round(axes[1] * 16)),
                angle_deg, 0, 360, level, -1, cv2.LINE_AA, 4)
    return img


def detector(factor=1):
    return Detector(threshold=35, min_area_px=40, max_area_px=5000, factor=factor)


def test_median_background_removes_a_moving_animal():
    frames = [ellipse(floor(seed=k), (50 + 30 * k, 200), (15, 4), 0) for k in range(9)]
    bg = median_background(frames)
    # every pixel shows the floor in most frames: the median has no dark spot left
    assert bg.min() > FLOOR - 15
    with pytest.raises(BackgroundError):
        median_background([floor(), floor(100, 100)])


def test_centroid_and_axis_from_moments():
    bg = BackgroundModel(floor(seed=1))
    img = ellipse(floor(seed=2), (150.3, 220.7), (15, 3.5), 30)
    blobs = detector().detect_full(img, bg)
    assert len(blobs) == 1
    b = blobs[0]
    assert (b.u, b.v) == pytest.approx((150.3, 220.7), abs=0.15)
    # cv2.ellipse's angle is clockwise on screen = +30 deg in image coordinates (y down)
    assert math.degrees(b.theta) == pytest.approx(30, abs=1.5)
    assert b.major_px > 3 * b.minor_px


def test_subsampled_detection_finds_the_same_blob_at_full_precision():
    bgimg = floor(800, 800, seed=3)
    bg = BackgroundModel(bgimg, factor=4)
    img = ellipse(floor(800, 800, seed=4), (401.6, 377.2), (28, 6), -50)
    d4 = Detector(35, 40, 5000, factor=4).detect_full(img, bg)
    d1 = Detector(35, 40, 5000, factor=1).detect_full(img, BackgroundModel(bgimg))
    assert len(d4) == len(d1) == 1
    assert (d4[0].u, d4[0].v) == pytest.approx((d1[0].u, d1[0].v), abs=1e-9)
    assert (d4[0].u, d4[0].v) == pytest.approx((401.6, 377.2), abs=0.15)


def test_area_filter_threshold_and_brightening():
    bg = BackgroundModel(floor(seed=5))
    img = floor(seed=6)
    ellipse(img, (100, 100), (2, 2), 0)  # a speck: below min area
    ellipse(img, (300, 100), (15, 4), 0, level=FLOOR - 20)  # too faint for the threshold
    ellipse(img, (200, 300), (15, 4), 0, level=255)  # brighter than the floor: not an animal
    cv2.rectangle(img, (10, 250), (120, 390), 40, -1)  # far too large
    ellipse(img, (300, 300), (15, 4), 90)  # the one animal
    blobs = detector().detect_full(img, bg)
    assert [(round(b.u), round(b.v)) for b in blobs] == [(300, 300)]


def test_morphology_joins_a_body_broken_by_noise():
    bg = BackgroundModel(floor(seed=7), factor=2)
    img = ellipse(floor(seed=8), (200, 200), (20, 4), 0)
    img[196:205, 199:201] = FLOOR  # a thin light seam across the body
    blobs = Detector(35, 40, 5000, factor=2).candidate_rects(img, bg)
    assert len(blobs) == 1


def test_split_of_two_touching_bodies_along_the_predicted_axes():
    bg = BackgroundModel(floor(seed=9))
    img = floor(seed=10)
    ellipse(img, (190, 200), (15, 3.5), 0)  # heading +x (image)
    ellipse(img, (208, 196), (15, 3.5), 90)  # perpendicular, touching the first one's head
    blobs = detector().detect_full(img, bg)
    assert len(blobs) == 1
    seeds = [(189.0, 201.0, 1.0, 0.0, 12.0), (209.0, 195.0, 0.0, 1.0, 12.0)]  # predictions, slightly off
    a, b = split_blob(blobs[0], seeds, 4)
    assert (a.u, a.v) == pytest.approx((190, 200), abs=1.0)
    assert (b.u, b.v) == pytest.approx((208, 196), abs=1.0)
    assert abs(math.cos(a.theta)) > 0.95 and abs(math.sin(b.theta)) > 0.95


def test_merge_rects():
    assert merge_rects([[0, 0, 10, 10], [5, 5, 20, 20], [30, 30, 40, 40]]) == [[0, 0, 20, 20], [30, 30, 40, 40]]
    assert merge_rects([[0, 0, 10, 10], [10, 0, 20, 10]]) == [[0, 0, 10, 10], [10, 0, 20, 10]]  # touching only


def test_background_update_skips_the_animals_and_follows_slow_changes():
    bg = BackgroundModel(np.full((100, 100), 200, np.uint8), rate=0.5, stripes=4)
    frame = np.full((100, 100), 180, np.uint8)  # the light got dimmer
    frame[40:60, 40:60] = 50  # an animal
    for _ in range(4 * 10):  # ten visits of every stripe
        bg.update(frame, exclude_px=[(35, 35, 65, 65)])
    assert int(bg.image[10, 10]) == 180 and int(bg.image[90, 90]) == 180
    assert int(bg.image[50, 50]) == 200  # never learnt the animal
    with pytest.raises(BackgroundError):
        BackgroundModel(np.zeros((10, 10, 3), np.uint8))
