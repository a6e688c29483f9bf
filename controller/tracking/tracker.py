"""Identity tracking of N fish and the robot replica from camera frames.

One :meth:`Tracker.update` per frame:

1. **Predict** each target with a constant-velocity filter (position from the last measurement,
   velocity v <- v + gain * (z - prediction) / dt).
2. **Detect** (controller.tracking.detection): ROI mode searches only rectangles around the predictions
   (half size = half a body length + ``roi_margin_cm`` + the predicted step); when a target is missed or
   lost, or a blob touches its ROI's edge, the frame is searched in full (on the subsampled difference,
   refined at full resolution).
3. **Assign** (controller.tracking.assignment) blobs to targets by the Hungarian method
   (scipy.optimize.linear_sum_assignment) on the distance between blob centroid and prediction, gated at
   ``gate_cm`` (lost targets: a gate growing with the time lost). For the robot the prediction is replaced
   by the caller's prior (its commanded / dead reckoned pose) when given: that decides which blob is the
   replica. A blob as large as k bodies (``round(area / median fish area)``) has k seats, so touching fish
   share their merged blob.
4. **Contacts** (controller.tracking.contacts): a target left without a blob whose prediction lies on a
   blob assigned to another target (one merged blob) gets that blob split among them (k-lines seeded with
   the predicted body axes), or, when the bodies overlap, each is placed from its free end; identities
   are checked by mass afterwards.
5. **Misses** are predicted for up to ``max_missed_frames`` frames (flagged by a low quality), then the
   target is lost (pose None) until re-detected.
6. **Head and tail**: the body axis is known mod pi. Its sense is kept continuous with the last heading;
   it flips only when the motion (faster than ``heading_min_speed_cm_s``) has pointed against it for
   ``heading_flip_frames`` frames in a row (hysteresis). A new target starts with the sense the body's
   shape suggests (the heavier head end, third moment).

Per-target quality (controller.tracking.targets): 1.0 measured alone, 0.8 measured from a split blob, 0.5
placed by its free end in an overlap, 0.3 predicted (missed), 0.0 lost. The frame's quality is the minimum
over the targets.
"""

from __future__ import annotations

import math

import numpy as np

from controller.tracking.config import TrackingConfig
from controller.tracking.assignment import best_assignment, blob_capacities, gated_costs, seat_costs, seat_new_targets
from controller.tracking.background import BackgroundModel
from controller.tracking.calibration import Calibration
from controller.tracking.contacts import ContactResolver, Occlusion
from controller.tracking.detection import Blob, Detector, merge_rects
from controller.tracking.targets import (
    FISH,
    Q_ANCHORED,
    Q_LOST,
    Q_MEASURED,
    Q_PREDICTED,
    Q_SPLIT,
    ROBOT,
    Target,
    TrackResult,
    resolve_heading,
    wrap,
)
from controller.world import Pose

__all__ = ["FrameError", "Q_ANCHORED", "Q_LOST", "Q_MEASURED", "Q_PREDICTED", "Q_SPLIT", "TrackResult", "Tracker"]


class FrameError(ValueError):
    """A frame the tracker cannot use (wrong size or type); the message says what was expected."""


class Tracker:
    """N fish and (optionally) the robot replica through a sequence of frames; one :meth:`update` each."""

    def __init__(
        self,
        cfg: TrackingConfig,
        calibration: Calibration,
        background: BackgroundModel,
        *,
        fish_lengths_cm: list[float],
        robot_length_cm: float | None,
        dt_s: float = 0.04,
    ) -> None:
        self.cfg = cfg
        self.cal = calibration
        self.bg = background
        s = calibration.px_per_cm
        self.px_per_cm = s
        factor = max(1, int(s / cfg.detect_px_per_cm))
        background.set_factor(factor)
        self.detector = Detector(cfg.threshold, cfg.min_area_cm2 * s * s, cfg.max_area_cm2 * s * s, factor)
        self.contacts = ContactResolver(cfg, calibration, dt_s)
        self.targets = [Target(FISH, i, float(L)) for i, L in enumerate(fish_lengths_cm)]
        if robot_length_cm is not None:
            self.targets.append(Target(ROBOT, 0, float(robot_length_cm)))
        self.n_fish = len(fish_lengths_cm)
        self.has_robot = robot_length_cm is not None
        self.dt_s = dt_s
        self.t_prev: float | None = None
        self.frames = 0
        self.full_frames = 0
        # per-frame constants copied out of the configuration (hot loop)
        self._gate = cfg.gate_cm
        self._gain = cfg.velocity_gain
        self._vmin = cfg.heading_min_speed_cm_s
        self._flip_n = cfg.heading_flip_frames
        self._max_missed = cfg.max_missed_frames
        self._roi_margin = cfg.roi_margin_cm
        self._roi_mode = cfg.roi_mode
        self._bg_every = cfg.background_every_frames
        self._dt_last = dt_s
        self._seat_cost = 0.5  # cm: the extra cost of sharing a blob another target holds
        self.identity_swaps = 0  # identities corrected by the mass check after a contact
        self._trust_prior = False  # set by callers whose robot prior is a motion model (see TrackedWorld)
        self._max_occluded = int(round(2.0 / dt_s))
        self._occluded: dict[int, Occlusion] = {}
        self.shape = background.shape

    # -- helpers -----------------------------------------------------------------------------------
    def _predict(self, t: Target, dt: float) -> tuple[float, float]:
        return (t.x + t.vx * dt, t.y + t.vy * dt)

    def _axis_world(self, b: Blob) -> float:
        return self.cal.direction_to_world(b.u, b.v, math.cos(b.theta), math.sin(b.theta))

    def _roi_rects(self, preds: list[tuple[float, float]], dt: float) -> list[list[int]]:
        s = self.px_per_cm
        H, W = self.shape
        rects = []
        for t, (px, py) in zip(self.targets, preds):
            u, v = self.cal.cm_to_px(px, py)
            half = (0.5 * t.length_cm + self._roi_margin + math.hypot(t.vx, t.vy) * dt * 0.5) * s
            rects.append([max(0, int(u - half)), max(0, int(v - half)), min(W, int(u + half) + 1),
                          min(H, int(v + half) + 1)])
        return merge_rects([r for r in rects if r[0] < r[2] and r[1] < r[3]])

    def check_frame(self, image: np.ndarray) -> None:
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
            kind = getattr(image, "dtype", type(image).__name__)
            nd = getattr(image, "ndim", "?")
            raise FrameError(f"frame must be a 2-D uint8 grey image, got {nd}-D {kind}")
        if image.shape != self.shape:
            raise FrameError(
                f"frame is {image.shape[1]}x{image.shape[0]} px, the calibration/background is "
                f"{self.shape[1]}x{self.shape[0]} px"
            )


    # -- the frame ---------------------------------------------------------------------------------
    def update(
        self,
        image: np.ndarray,
        t_s: float,
        *,
        robot_prior_cm: tuple[float, float] | None = None,
        labels_cm: list[tuple[float, float] | None] | None = None,
    ) -> TrackResult:
        """Track one frame. ``robot_prior_cm``: where the robot should be (its commanded / dead-reckoned
        position), used to pick the replica's blob. ``labels_cm``: positions per target (fish order, then the
        robot) for targets not yet active, as an operator labels them in a first frame."""
        self.check_frame(image)
        dt = self.dt_s if self.t_prev is None else max(1e-6, t_s - self.t_prev)
        self.t_prev = t_s
        self._dt_last = dt
        self.frames += 1
        targets = self.targets
        preds = [self._predict(t, dt) for t in targets]
        if robot_prior_cm is not None and self.has_robot and targets[-1].active:
            preds[-1] = robot_prior_cm
        blobs, full = self._detect(image, preds, dt)
        self._occluded = {}
        assigned = self._assign(blobs, preds, t_s, robot_prior_cm, labels_cm)

        fish_out: list[Pose | None] = [None] * self.n_fish
        fish_q = [Q_LOST] * self.n_fish
        robot_out: Pose | None = None
        robot_q = Q_LOST
        events: list[str] = []
        for j, t in enumerate(targets):
            self._update_target(j, t, assigned.get(j), preds[j], dt, t_s, robot_prior_cm, events)
            pose = Pose(t.x, t.y, t.heading) if t.active else None
            if t.kind == FISH:
                fish_out[t.index] = pose
                fish_q[t.index] = t.quality
            else:
                robot_out = pose
                robot_q = t.quality

        if self.frames % self._bg_every == 0:
            self._update_background(image)
        q = min(t.quality for t in targets) if targets else 1.0
        return TrackResult(t_s, fish_out, robot_out, q, fish_q, robot_q, full, len(blobs), events)

    def _detect(self, image: np.ndarray, preds: list[tuple[float, float]], dt: float) -> tuple[list[Blob], bool]:
        """(blobs, searched in full): ROI mode around the predictions while every target is measured; the
        whole frame when one is missed or lost, a blob touches its ROI's edge or the ROIs hold none."""
        all_active = all(t.active and t.missed == 0 for t in self.targets)
        full = not (self._roi_mode and all_active)
        blobs: list[Blob] = []
        if not full:
            blobs = self.detector.blobs_in(image, self.bg.image, self._roi_rects(preds, dt))
            if any(b.touches_edge for b in blobs) or len(blobs) == 0:
                full = True
        if full:
            blobs = self.detector.detect_full(image, self.bg)
            self.full_frames += 1
        return blobs, full

    def _assign(self, blobs: list[Blob], preds, t_s: float, robot_prior_cm, labels_cm) -> dict[int, Blob]:
        """Target index -> its blob (or its part of a shared blob) in this frame; targets in an overlap are
        left out and noted in ``_occluded``."""
        targets = self.targets
        nt, nb = len(targets), len(blobs)
        if nb == 0 or nt == 0:
            return {}
        bxy = [self.cal.px_to_cm(b.u, b.v) for b in blobs]
        cost, any_new = gated_costs(targets, preds, bxy, t_s, self._gate, robot_prior_cm, labels_cm)
        # capacity: a blob as large as k bodies (k fish touching) can take k targets
        capacities = blob_capacities(targets, blobs) if nt > 1 else [1] * nb
        cost, seats = seat_costs(cost, capacities, self._seat_cost)
        out, used, owners = best_assignment(cost, seats, blobs)
        contacts = self.contacts
        contacts.join_shared_blobs(targets, preds, bxy, out, used, owners)
        contacts.share_blobs(targets, blobs, preds, out, owners, self._dt_last, self._occluded)
        self.identity_swaps += contacts.check_identities(targets, out, preds, self.frames)
        if any_new:
            seat_new_targets(targets, blobs, used, out)
        return out

    # -- one target --------------------------------------------------------------------------------
    def _update_target(self, j: int, t: Target, b: Blob | None, pred: tuple[float, float], dt: float,
                       t_s: float, robot_prior_cm: tuple[float, float] | None, events: list[str]) -> None:
        """Measured from its blob, carried through an overlap, predicted over a miss, or lost."""
        if b is not None:
            self._measure(t, b, dt, t_s)
            t.quality = Q_SPLIT if b.split_from >= 0 else Q_MEASURED
            if b.split_from >= 0:
                t.contact_frame = self.frames
        elif t.active and j in self._occluded and t.occluded < self._max_occluded:
            self._carry_through_overlap(t, self._occluded[j], dt, robot_prior_cm)
        elif t.active:
            self._miss(t, pred, dt, robot_prior_cm, events)
        else:
            t.quality = Q_LOST

    def _carry_through_overlap(self, t: Target, occlusion: Occlusion, dt: float,
                               robot_prior_cm: tuple[float, float] | None) -> None:
        """A target hidden in an overlap: at the robot's trusted prior, placed by its free end, or predicted
        and held inside the blob's box."""
        t.occluded += 1
        t.contact_frame = self.frames
        (x1, y1, x2, y2), anchored = occlusion
        px, py = self._predict(t, dt)
        if t.kind == ROBOT and robot_prior_cm is not None and self._trust_prior:
            # in an overlap the robot's own motion model knows better than any end of the blob
            t.x, t.y = robot_prior_cm
            t.quality = Q_ANCHORED
        elif anchored is not None:
            ax, ay = self.cal.px_to_cm(*anchored)
            g = 0.25 * self._gain
            t.vx += g * (ax - px) / dt
            t.vy += g * (ay - py) / dt
            t.x, t.y = ax, ay
            t.quality = Q_ANCHORED
        else:
            u, v = self.cal.cm_to_px(px, py)
            t.x, t.y = self.cal.px_to_cm(min(max(u, x1), x2), min(max(v, y1), y2))
            t.quality = Q_PREDICTED

    def _miss(self, t: Target, pred: tuple[float, float], dt: float, robot_prior_cm: tuple[float, float] | None,
              events: list[str]) -> None:
        """No blob: predicted for up to ``max_missed_frames`` frames, then lost (velocity reset)."""
        t.missed += 1
        if t.missed > self._max_missed:
            t.active = False
            t.quality = Q_LOST
            t.vx = t.vy = 0.0
            events.append(f"{t.kind} {t.index + 1} lost")
        else:
            t.x, t.y = pred if not (t.kind == ROBOT and robot_prior_cm is not None) else self._predict(t, dt)
            t.quality = Q_PREDICTED

    def _measure(self, t: Target, b: Blob, dt: float, t_s: float) -> None:
        """A measurement: the filter update, the heading with head and tail resolved (a new target: the
        heavier end is the head), and, measured alone, the learnt mass, area and extents."""
        x, y = self.cal.px_to_cm(b.u, b.v)
        axis = self._axis_world(b)
        if t.active:
            px, py = t.x + t.vx * dt, t.y + t.vy * dt
            # a part of a split blob is a weaker measurement: the velocity learns from it only slowly
            g = self._gain if b.split_from < 0 else 0.25 * self._gain
            t.vx += g * (x - px) / dt
            t.vy += g * (y - py) / dt
            h, t.flip_count = resolve_heading(axis, t.heading + t.omega * dt, t.vx, t.vy, t.flip_count,
                                              self._vmin, self._flip_n)
            turn = wrap(h - t.heading)
            # turn rate (for the predicted body axis at contacts); a flip is not a turn
            t.omega = 0.5 * t.omega + 0.5 * (turn / dt) if abs(turn) < 0.5 * math.pi else 0.0
            t.heading = h
        else:
            t.vx = t.vy = t.omega = 0.0
            # a new (or re-found) target: the heavier end is the head; the third moment along the axis is
            # negative towards it (the tail tapers, so mass lies nearer the head than the centroid's far side)
            h = axis
            if b.skew > 0:
                h = wrap(axis + math.pi)
            if t.seen and t_s - t.t_last_s < 1.0:
                h = axis if math.cos(axis - t.heading) >= 0 else wrap(axis + math.pi)
            t.heading = h
            t.flip_count = 0
            t.active = True
        t.x, t.y = x, y
        t.seen = True
        t.missed = 0
        t.occluded = 0
        t.t_last_s = t_s
        if b.split_from < 0 and b.mass > 0:
            t.mass = b.mass if t.mass == 0 else 0.95 * t.mass + 0.05 * b.mass
            t.area_px = b.area_px if t.area_px == 0 else 0.95 * t.area_px + 0.05 * b.area_px
            if t.n_measured % 8 == 0:
                self._learn_extents(t, b)
            t.n_measured += 1

    def _learn_extents(self, t: Target, b: Blob) -> None:
        """Running means of the body's extents from its centroid (for placing it by a free end)."""
        ys, xs = np.nonzero(b.weights)
        if len(xs) < 3:
            return
        du, dv = self.cal.direction_to_image(t.x, t.y, t.heading)
        rx = xs + (b.x0 - b.u)
        ry = ys + (b.y0 - b.v)
        s = rx * du + ry * dv
        q = -rx * dv + ry * du
        f, r, w = float(s.max()), float(-s.min()), float(np.abs(q).max())
        if t.front_px == 0:
            t.front_px, t.rear_px, t.half_width_px = f, r, w
        else:
            t.front_px += 0.2 * (f - t.front_px)
            t.rear_px += 0.2 * (r - t.rear_px)
            t.half_width_px += 0.2 * (w - t.half_width_px)

    def _update_background(self, image: np.ndarray) -> None:
        s = self.px_per_cm
        rects = []
        for t in self.targets:
            if not t.seen:
                continue
            u, v = self.cal.cm_to_px(t.x, t.y)
            half = (t.length_cm + self._roi_margin) * s
            rects.append((int(u - half), int(v - half), int(u + half) + 1, int(v + half) + 1))
        # with a target lost the animals' whereabouts are unknown: keep the background as it is
        if any(not t.active for t in self.targets):
            return
        self.bg.update(image, rects)
