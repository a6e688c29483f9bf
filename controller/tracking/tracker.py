"""Identity tracking of N fish and the robot replica from camera frames.

One :meth:`Tracker.update` per frame:

1. **Predict** each target with a constant-velocity filter (position from the last measurement,
   velocity v <- v + gain * (z - prediction) / dt).
2. **Detect** (controller.tracking.detection): ROI mode searches only rectangles around the predictions
   (half size = half a body length + ``roi_margin_cm`` + the predicted step); when a target is missed or
   lost, or a blob touches its ROI's edge, the frame is searched in full (on the subsampled difference,
   refined at full resolution).
3. **Assign** blobs to targets by the Hungarian method (scipy.optimize.linear_sum_assignment) on the
   distance between blob centroid and prediction, gated at ``gate_cm`` (lost targets: a gate growing with
   the time lost). For the robot the prediction is replaced by the caller's prior (its commanded / dead
   reckoned pose) when given: that decides which blob is the replica. A blob as large as k bodies
   (``round(area / median fish area)``) has k seats, so touching fish share their merged blob.
4. **Contacts**: a target left without a blob whose prediction lies on a blob assigned to another target
   (one merged blob) gets that blob split among them (k-lines seeded with the predicted body axes).
5. **Misses** are predicted for up to ``max_missed_frames`` frames (flagged by a low quality), then the
   target is lost (pose None) until re-detected.
6. **Head and tail**: the body axis is known mod pi. Its sense is kept continuous with the last heading;
   it flips only when the motion (faster than ``heading_min_speed_cm_s``) has pointed against it for
   ``heading_flip_frames`` frames in a row (hysteresis). A new target starts with the sense the body's
   shape suggests (the heavier head end, third moment).

Per-target quality: 1.0 measured alone, 0.8 measured from a split blob, 0.3 predicted (missed), 0.0 lost.
The frame's quality is the minimum over the targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from controller.config import TrackingConfig
from controller.tracking.background import BackgroundModel
from controller.tracking.calibration import Calibration
from controller.tracking.detection import Blob, Detector, anchor_ends, split_blob
from controller.world import Pose

FISH = "fish"
ROBOT = "robot"
Q_MEASURED, Q_SPLIT, Q_ANCHORED, Q_PREDICTED, Q_LOST = 1.0, 0.8, 0.5, 0.3, 0.0
_BIG = 1e9
_TWO_PI = 2 * math.pi


class FrameError(ValueError):
    """A frame the tracker cannot use (wrong size or type); the message says what was expected."""


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def resolve_heading(axis_rad: float, prev_heading_rad: float, vx: float, vy: float, flip_count: int,
                    min_speed: float, flip_frames: int) -> tuple[float, int]:
    """Head and tail of a body whose axis is known mod pi: (heading, new flip count).

    The sense nearest the previous heading is kept (continuity); it flips only when the motion (v faster
    than ``min_speed``) has pointed against it, by more than ~107 degrees (v . h < -0.3 |v|), for
    ``flip_frames`` frames in a row (hysteresis).
    """
    h = axis_rad if math.cos(axis_rad - prev_heading_rad) >= 0 else _wrap(axis_rad + math.pi)
    sp = math.hypot(vx, vy)
    if sp > min_speed and (vx * math.cos(h) + vy * math.sin(h)) < -0.3 * sp:
        flip_count += 1
        if flip_count >= flip_frames:
            return _wrap(h + math.pi), 0
        return h, flip_count
    return h, 0


@dataclass(slots=True)
class Target:
    kind: str
    index: int
    length_cm: float
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    heading: float = 0.0
    omega: float = 0.0  # turn rate, rad/s
    active: bool = False  # measured and not lost
    seen: bool = False  # ever measured
    missed: int = 0
    flip_count: int = 0
    occluded: int = 0  # frames carried through an overlap with another body
    front_px: float = 0.0  # centroid to snout along the heading, px (measured when alone)
    rear_px: float = 0.0  # centroid to tail tip
    half_width_px: float = 0.0
    n_measured: int = 0
    contact_frame: int = -(10**9)  # the last frame it was measured from a shared blob
    mass: float = 0.0  # running mean of the blob mass (m00) when measured alone
    area_px: float = 0.0  # running mean of the blob area when measured alone
    quality: float = Q_LOST
    t_last_s: float = 0.0  # time of the last measurement


@dataclass(slots=True)
class TrackResult:
    t_s: float
    fish: list[Pose | None]
    robot: Pose | None
    quality: float
    fish_quality: list[float]
    robot_quality: float
    full_frame: bool  # this frame was searched in full
    n_blobs: int = 0
    events: list[str] = field(default_factory=list)


class Tracker:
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
        self._split_iter = cfg.split_iterations
        self._min_part = 0.6
        self._bg_every = cfg.background_every_frames
        self._dt_last = dt_s
        self._overlap_ratio = cfg.overlap_area_ratio
        self._recent = int(round(1.0 / dt_s))
        self._mass_margin = math.log(1.2)
        self._mass_min_ratio = 1.25
        self._seat_cost = 0.5  # cm: the extra cost of sharing a blob another target holds
        self._swap_ambiguity = 0.3  # body lengths (see _check_identities_after_contact)
        self._anchor_max = 0.3  # body lengths: an end anchor farther from the prediction is not trusted
        self.identity_swaps = 0  # identities corrected by the mass check after a contact
        self._trust_prior = False  # set by callers whose robot prior is a motion model (see TrackedWorld)
        self._max_occluded = int(round(2.0 / dt_s))
        self._occluded: dict[int, tuple[tuple[int, int, int, int], tuple[float, float] | None]] = {}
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
        from controller.tracking.detection import merge_rects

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

        all_active = all(t.active and t.missed == 0 for t in targets)
        full = not (self._roi_mode and all_active)
        blobs: list[Blob] = []
        if not full:
            blobs = self.detector.blobs_in(image, self.bg.image, self._roi_rects(preds, dt))
            if any(b.touches_edge for b in blobs) or len(blobs) == 0:
                full = True
        if full:
            blobs = self.detector.detect_full(image, self.bg)
            self.full_frames += 1

        self._occluded = {}
        assigned = self._assign(blobs, preds, t_s, robot_prior_cm, labels_cm)

        # -- update the targets --------------------------------------------------------------------
        fish_out: list[Pose | None] = [None] * self.n_fish
        fish_q = [Q_LOST] * self.n_fish
        robot_out: Pose | None = None
        robot_q = Q_LOST
        events: list[str] = []
        for j, t in enumerate(targets):
            b = assigned.get(j)
            if b is not None:
                self._measure(t, b, dt, t_s)
                t.quality = Q_SPLIT if b.split_from >= 0 else Q_MEASURED
                if b.split_from >= 0:
                    t.contact_frame = self.frames
            elif t.active and j in self._occluded and t.occluded < self._max_occluded:
                t.occluded += 1
                t.contact_frame = self.frames
                (x1, y1, x2, y2), anchored = self._occluded[j]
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
            elif t.active:
                t.missed += 1
                if t.missed > self._max_missed:
                    t.active = False
                    t.quality = Q_LOST
                    t.vx = t.vy = 0.0
                    events.append(f"{t.kind} {t.index + 1} lost")
                else:
                    t.x, t.y = preds[j] if not (t.kind == ROBOT and robot_prior_cm is not None) else self._predict(t, dt)
                    t.quality = Q_PREDICTED
            else:
                t.quality = Q_LOST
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

    def _assign(self, blobs: list[Blob], preds, t_s: float, robot_prior_cm, labels_cm) -> dict[int, Blob]:
        targets = self.targets
        nt, nb = len(targets), len(blobs)
        if nb == 0 or nt == 0:
            return {}
        cal = self.cal
        bxy = [cal.px_to_cm(b.u, b.v) for b in blobs]
        cost = np.full((nt, nb), _BIG)
        any_new = False
        for j, t in enumerate(targets):
            if t.active:
                px, py = preds[j]
                gate = self._gate * (1 + t.missed)
            else:
                lab = labels_cm[j] if labels_cm is not None and j < len(labels_cm) else None
                if lab is None and t.kind == ROBOT and robot_prior_cm is not None:
                    lab = robot_prior_cm
                if lab is not None:
                    px, py = lab
                    gate = self._gate
                elif t.seen:  # lost: search around the last position
                    px, py = t.x, t.y
                    gate = self._gate + 30.0 * (t_s - t.t_last_s)
                else:
                    any_new = True
                    continue
            for i, (bx, by) in enumerate(bxy):
                d = math.hypot(bx - px, by - py)
                if d <= gate:
                    cost[j, i] = d
        # capacity: a blob as large as k bodies (k fish touching) can take k targets. Its columns are
        # repeated k times (a second seat costs a little more, so a lone target keeps a blob of its own)
        cap = self._capacities(blobs) if nt > 1 else [1] * nb
        seats = [i for i in range(nb) for _ in range(cap[i])]
        if len(seats) > nb:
            extra = np.array([0.0 if k == 0 or seats[k - 1] != i else self._seat_cost for k, i in enumerate(seats)])
            cost = cost[:, seats] + extra[None, :]
        rows, cols = linear_sum_assignment(cost)
        out: dict[int, Blob] = {}
        used: set[int] = set()
        owners: dict[int, list[int]] = {}
        for j, c in zip(rows, cols):
            if cost[j, c] < _BIG:
                i = seats[int(c)]
                if i in used:
                    owners.setdefault(i, []).append(int(j))
                else:
                    out[int(j)] = blobs[i]
                    used.add(i)

        # contacts: an active target without a blob whose prediction lies on another target's blob
        seated = {j for js in owners.values() for j in js}
        for j, t in enumerate(targets):
            if j in out or j in seated or not t.active:
                continue
            px, py = preds[j]
            best, best_i = _BIG, -1
            for i in used:
                bx, by = bxy[i]
                d = math.hypot(bx - px, by - py)
                if d < best:
                    best, best_i = d, i
            if best_i >= 0 and best < 0.5 * t.length_cm + 0.5 * max(x.length_cm for x in targets) + 0.5:
                owners.setdefault(best_i, []).append(j)
        for i, extra in owners.items():
            blob = blobs[i]
            holder = next(j for j, b in out.items() if b is blob)
            group = [holder] + extra
            seeds = []
            s = self.px_per_cm
            for j in group:
                t = targets[j]
                u, v = cal.cm_to_px(*preds[j])
                du, dv = cal.direction_to_image(preds[j][0], preds[j][1], t.heading + t.omega * self._dt_last)
                seeds.append((u, v, du, dv, 0.5 * t.length_cm * s * 0.8))
            areas = [targets[j].area_px for j in group]
            if all(a > 0 for a in areas) and blob.area_px < self._overlap_ratio * sum(areas):
                # the bodies overlap (one hides part of the other): a split would be biased. Each body is
                # placed from its free end instead (anchor_ends); without one it is carried on its
                # prediction (velocity kept), held inside the blob's box
                h, w = blob.weights.shape
                box = (blob.x0, blob.y0, blob.x0 + w, blob.y0 + h)
                ext = []
                for j, sd in zip(group, seeds):
                    t = targets[j]
                    L = t.length_cm * s
                    ext.append((*sd[:4], t.front_px or 0.5 * L, t.rear_px or 0.5 * L, t.half_width_px or 0.12 * L))
                anchors = anchor_ends(blob, ext)
                for j, sd, a in zip(group, seeds, anchors):
                    out.pop(j, None)
                    if a is not None and math.hypot(a[0] - sd[0], a[1] - sd[1]) > self._anchor_max * targets[j].length_cm * s:
                        a = None  # implausibly far from the prediction
                    self._occluded[j] = (box, a)
                continue
            parts = split_blob(blob, seeds, self._split_iter)
            for j, part in zip(group, parts):
                t = targets[j]
                part.split_from = j
                # a part much smaller than the body is mostly hidden under the other: its centroid would be
                # biased, so the target is predicted through the overlap instead (flagged)
                if t.area_px > 0 and part.area_px < self._min_part * t.area_px:
                    out.pop(j, None)
                else:
                    out[j] = part

        self._check_identities_after_contact(out, preds)

        # new targets (never seen, no label): the heaviest free blobs; the robot takes the heaviest
        if any_new:
            free = sorted((i for i in range(nb) if i not in used), key=lambda i: -blobs[i].mass)
            order = [j for j, t in enumerate(targets) if not t.seen and j not in out]
            order.sort(key=lambda j: 0 if targets[j].kind == ROBOT else 1)
            for j in order:
                if not free:
                    break
                out[j] = blobs[free.pop(0)]
        return out

    def _capacities(self, blobs: list[Blob]) -> list[int]:
        """How many bodies each blob holds, from its area and the targets' learnt areas: round(area / the
        median fish area), at least 1 (a blob smaller than that is one body, partly hidden)."""
        areas = sorted(t.area_px for t in self.targets if t.kind == FISH and t.area_px > 0)
        if not areas:
            return [1] * len(blobs)
        a = areas[len(areas) // 2]
        n = len(self.targets)
        return [min(n, max(1, int(b.area_px / a + 0.5))) for b in blobs]

    def _masses_say_swap(self, ti: Target, tj: Target, bi: Blob, bj: Blob) -> bool:
        """Do blobs bi, bj (now given to ti, tj) fit the targets' learnt masses better the other way round?
        Only for targets whose masses differ by more than 25 %; by a factor 1.2 at least."""
        if ti.mass <= 0 or tj.mass <= 0 or bi.mass <= 0 or bj.mass <= 0:
            return False
        if max(ti.mass, tj.mass) < self._mass_min_ratio * min(ti.mass, tj.mass):
            return False
        keep = abs(math.log(bi.mass / ti.mass)) + abs(math.log(bj.mass / tj.mass))
        swap = abs(math.log(bj.mass / ti.mass)) + abs(math.log(bi.mass / tj.mass))
        return swap + self._mass_margin < keep

    def _check_identities_after_contact(self, out: dict[int, Blob], preds) -> None:
        """Targets that touched in the last second and now have blobs of their own again: if their blobs'
        masses (darkness x area: the replica is bigger and darker than a guppy) fit better the other way
        round, swap them. Only between targets whose learnt masses differ by more than 25 %, and only where
        the positions leave the identities open: the crossed assignment is at most ``_swap_ambiguity``
        body lengths farther from the predictions than the kept one (a guppy's learnt mass varies with
        the lighting across the tank by more than two guppies differ; motion is the better witness)."""
        recent = [j for j, t in enumerate(self.targets)
                  if j in out and out[j].split_from < 0 and t.mass > 0 and self.frames - t.contact_frame <= self._recent]
        for a in range(len(recent)):
            for b in range(a + 1, len(recent)):
                i, j = recent[a], recent[b]
                ti, tj = self.targets[i], self.targets[j]
                bi, bj = out[i], out[j]
                (pix, piy), (pjx, pjy) = preds[i], preds[j]
                (bix, biy), (bjx, bjy) = self.cal.px_to_cm(bi.u, bi.v), self.cal.px_to_cm(bj.u, bj.v)
                keep = math.hypot(bix - pix, biy - piy) + math.hypot(bjx - pjx, bjy - pjy)
                cross = math.hypot(bjx - pix, bjy - piy) + math.hypot(bix - pjx, biy - pjy)
                if cross - keep > self._swap_ambiguity * min(ti.length_cm, tj.length_cm):
                    continue
                if self._masses_say_swap(ti, tj, bi, bj):
                    out[i], out[j] = bj, bi
                    for t in (ti, tj):  # start afresh: velocity and heading belonged to the other
                        t.active = False
                        t.t_last_s = -1e9
                    self.identity_swaps += 1

    def _measure(self, t: Target, b: Blob, dt: float, t_s: float) -> None:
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
            turn = _wrap(h - t.heading)
            # turn rate (for the predicted body axis at contacts); a flip is not a turn
            t.omega = 0.5 * t.omega + 0.5 * (turn / dt) if abs(turn) < 0.5 * math.pi else 0.0
            t.heading = h
        else:
            t.vx = t.vy = t.omega = 0.0
            # a new (or re-found) target: the heavier end is the head; the third moment along the axis is
            # negative towards it (the tail tapers, so mass lies nearer the head than the centroid's far side)
            h = axis
            if b.skew > 0:
                h = _wrap(axis + math.pi)
            if t.seen and t_s - t.t_last_s < 1.0:
                h = axis if math.cos(axis - t.heading) >= 0 else _wrap(axis + math.pi)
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
