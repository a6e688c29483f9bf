"""Contacts between tracked bodies (docs/tracking.md "Contacts"): targets sharing one merged blob.

Bodies that touch without covering each other get the blob split by k-lines (detection.split_blob); bodies
that overlap are each placed from their free end (detection.anchor_ends) or carried on their prediction.
When targets that touched have blobs of their own again, their identities are checked by mass. Positions in
cm (world) or px (image), as named.
"""

from __future__ import annotations

import math

from controller.tracking.config import TrackingConfig
from controller.tracking.assignment import BIG
from controller.tracking.calibration import Calibration
from controller.tracking.detection import Blob, anchor_ends, split_blob
from controller.tracking.targets import Target

# where a target in an overlap is held: (the blob's box x1, y1, x2, y2 in px, its free-end anchor in px or None)
Occlusion = tuple[tuple[int, int, int, int], tuple[float, float] | None]


class ContactResolver:
    """Shares merged blobs among the targets on them, and checks identities after a contact."""

    def __init__(self, cfg: TrackingConfig, calibration: Calibration, dt_s: float) -> None:
        self.cal = calibration
        self.px_per_cm = calibration.px_per_cm
        self.split_iterations = cfg.split_iterations
        self.overlap_ratio = cfg.overlap_area_ratio
        self.min_part = 0.6  # of the body's area: a smaller part of a split is mostly hidden
        self.anchor_max = 0.3  # body lengths: an end anchor farther from the prediction is not trusted
        self.recent_frames = int(round(1.0 / dt_s))  # "touched in the last second"
        self.mass_margin = math.log(1.2)
        self.mass_min_ratio = 1.25
        self.swap_ambiguity = 0.3  # body lengths (see check_identities)

    def join_shared_blobs(self, targets: list[Target], preds: list[tuple[float, float]],
                          bxy: list[tuple[float, float]], out: dict[int, Blob], used: set[int],
                          owners: dict[int, list[int]]) -> None:
        """An active target without a blob whose prediction lies within about a body length of a blob
        assigned to another target joins that blob's ``owners``."""
        seated = {j for js in owners.values() for j in js}
        for j, t in enumerate(targets):
            if j in out or j in seated or not t.active:
                continue
            px, py = preds[j]
            best, best_i = BIG, -1
            for i in used:
                bx, by = bxy[i]
                d = math.hypot(bx - px, by - py)
                if d < best:
                    best, best_i = d, i
            if best_i >= 0 and best < 0.5 * t.length_cm + 0.5 * max(x.length_cm for x in targets) + 0.5:
                owners.setdefault(best_i, []).append(j)

    def share_blobs(self, targets: list[Target], blobs: list[Blob], preds: list[tuple[float, float]],
                    out: dict[int, Blob], owners: dict[int, list[int]], dt_last: float,
                    occluded: dict[int, Occlusion]) -> None:
        """Each shared blob goes to its holder and the targets seated on it: split among them, or, when
        its area says the bodies overlap, each placed by its free end (``occluded``)."""
        cal = self.cal
        s = self.px_per_cm
        for i, extra in owners.items():
            blob = blobs[i]
            holder = next(j for j, b in out.items() if b is blob)
            group = [holder] + extra
            seeds = []
            for j in group:
                t = targets[j]
                u, v = cal.cm_to_px(*preds[j])
                du, dv = cal.direction_to_image(preds[j][0], preds[j][1], t.heading + t.omega * dt_last)
                seeds.append((u, v, du, dv, 0.5 * t.length_cm * s * 0.8))
            areas = [targets[j].area_px for j in group]
            if all(a > 0 for a in areas) and blob.area_px < self.overlap_ratio * sum(areas):
                self._place_by_free_ends(targets, blob, group, seeds, out, occluded)
            else:
                self._split(targets, blob, group, seeds, out)

    def _place_by_free_ends(self, targets: list[Target], blob: Blob, group: list[int], seeds: list[tuple],
                            out: dict[int, Blob], occluded: dict[int, Occlusion]) -> None:
        """The bodies overlap (one hides part of the other): a split would be biased. Each body is placed
        from its free end instead (anchor_ends); without one it is carried on its prediction (velocity
        kept), held inside the blob's box."""
        s = self.px_per_cm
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
            if a is not None and math.hypot(a[0] - sd[0], a[1] - sd[1]) > self.anchor_max * targets[j].length_cm * s:
                a = None  # implausibly far from the prediction
            occluded[j] = (box, a)

    def _split(self, targets: list[Target], blob: Blob, group: list[int], seeds: list[tuple],
               out: dict[int, Blob]) -> None:
        """The bodies touch: k-lines split the blob, one part per target."""
        parts = split_blob(blob, seeds, self.split_iterations)
        for j, part in zip(group, parts):
            t = targets[j]
            part.split_from = j
            # a part much smaller than the body is mostly hidden under the other: its centroid would be
            # biased, so the target is predicted through the overlap instead (flagged)
            if t.area_px > 0 and part.area_px < self.min_part * t.area_px:
                out.pop(j, None)
            else:
                out[j] = part

    def masses_say_swap(self, ti: Target, tj: Target, bi: Blob, bj: Blob) -> bool:
        """Do blobs bi, bj (now given to ti, tj) fit the targets' learnt masses better the other way round?
        Only for targets whose masses differ by more than 25 %; by a factor 1.2 at least."""
        if ti.mass <= 0 or tj.mass <= 0 or bi.mass <= 0 or bj.mass <= 0:
            return False
        if max(ti.mass, tj.mass) < self.mass_min_ratio * min(ti.mass, tj.mass):
            return False
        keep = abs(math.log(bi.mass / ti.mass)) + abs(math.log(bj.mass / tj.mass))
        swap = abs(math.log(bj.mass / ti.mass)) + abs(math.log(bi.mass / tj.mass))
        return swap + self.mass_margin < keep

    def check_identities(self, targets: list[Target], out: dict[int, Blob], preds: list[tuple[float, float]],
                         frame: int) -> int:
        """Targets that touched in the last second and now have blobs of their own again: if their blobs'
        masses (darkness x area: the replica is bigger and darker than a guppy) fit better the other way
        round, swap them. Only between targets whose learnt masses differ by more than 25 %, and only where
        the positions leave the identities open: the crossed assignment is at most ``swap_ambiguity``
        body lengths farther from the predictions than the kept one (a guppy's learnt mass varies with
        the lighting across the tank by more than two guppies differ; motion is the better witness).
        Returns the number of swaps."""
        swaps = 0
        recent = [j for j, t in enumerate(targets)
                  if j in out and out[j].split_from < 0 and t.mass > 0
                  and frame - t.contact_frame <= self.recent_frames]
        for a in range(len(recent)):
            for b in range(a + 1, len(recent)):
                i, j = recent[a], recent[b]
                ti, tj = targets[i], targets[j]
                bi, bj = out[i], out[j]
                (pix, piy), (pjx, pjy) = preds[i], preds[j]
                (bix, biy), (bjx, bjy) = self.cal.px_to_cm(bi.u, bi.v), self.cal.px_to_cm(bj.u, bj.v)
                keep = math.hypot(bix - pix, biy - piy) + math.hypot(bjx - pjx, bjy - pjy)
                cross = math.hypot(bjx - pix, bjy - piy) + math.hypot(bix - pjx, biy - pjy)
                if cross - keep > self.swap_ambiguity * min(ti.length_cm, tj.length_cm):
                    continue
                if self.masses_say_swap(ti, tj, bi, bj):
                    out[i], out[j] = bj, bi
                    for t in (ti, tj):  # start afresh: velocity and heading belonged to the other
                        t.active = False
                        t.t_last_s = -1e9
                    swaps += 1
        return swaps
