"""Blobs to targets (docs/tracking.md "Identities"): gated distances, seats per blob, the Hungarian method.

Distances in cm between blob centroids (world frame) and the targets' predictions. A blob as large as k
bodies has k seats (the second and later cost ``seat_cost_cm`` more, so a target alone keeps its own blob);
targets never seen before take the heaviest free blobs, the robot first.
"""

from __future__ import annotations

import math

import numpy as np

from controller.tracking.detection import Blob
from controller.tracking.targets import FISH, ROBOT, Target

BIG = 1e9  # the cost of a pair outside the gate


def gated_costs(targets: list[Target], preds: list[tuple[float, float]], bxy: list[tuple[float, float]],
                t_s: float, gate_cm: float, robot_prior_cm: tuple[float, float] | None,
                labels_cm: list[tuple[float, float] | None] | None) -> tuple[np.ndarray, bool]:
    """(cost[target, blob], whether a target was never seen and has no label).

    An active target is compared with its prediction within ``gate_cm`` x (1 + frames missed); an inactive
    one with its label (or, for the robot, the prior) within ``gate_cm``, else a lost one with its last
    position within a gate growing at 30 cm/s since it was lost."""
    cost = np.full((len(targets), len(bxy)), BIG)
    any_new = False
    for j, t in enumerate(targets):
        if t.active:
            px, py = preds[j]
            gate = gate_cm * (1 + t.missed)
        else:
            lab = labels_cm[j] if labels_cm is not None and j < len(labels_cm) else None
            if lab is None and t.kind == ROBOT and robot_prior_cm is not None:
                lab = robot_prior_cm
            if lab is not None:
                px, py = lab
                gate = gate_cm
            elif t.seen:  # lost: search around the last position
                px, py = t.x, t.y
                gate = gate_cm + 30.0 * (t_s - t.t_last_s)
            else:
                any_new = True
                continue
        for i, (bx, by) in enumerate(bxy):
            d = math.hypot(bx - px, by - py)
            if d <= gate:
                cost[j, i] = d
    return cost, any_new


def blob_capacities(targets: list[Target], blobs: list[Blob]) -> list[int]:
    """How many bodies each blob holds, from its area and the targets' learnt areas: round(area / the
    median fish area), at least 1 (a blob smaller than that is one body, partly hidden)."""
    areas = sorted(t.area_px for t in targets if t.kind == FISH and t.area_px > 0)
    if not areas:
        return [1] * len(blobs)
    a = areas[len(areas) // 2]
    n = len(targets)
    return [min(n, max(1, int(b.area_px / a + 0.5))) for b in blobs]


def seat_costs(cost: np.ndarray, capacities: list[int], seat_cost_cm: float) -> tuple[np.ndarray, list[int]]:
    """Each blob's column repeated once per seat, a second seat ``seat_cost_cm`` dearer: (cost per target
    and seat, the blob of each seat)."""
    nb = cost.shape[1]
    seats = [i for i in range(nb) for _ in range(capacities[i])]
    if len(seats) > nb:
        extra = np.array([0.0 if k == 0 or seats[k - 1] != i else seat_cost_cm for k, i in enumerate(seats)])
        cost = cost[:, seats] + extra[None, :]
    return cost, seats


def best_assignment(cost: np.ndarray, seats: list[int],
                    blobs: list[Blob]) -> tuple[dict[int, Blob], set[int], dict[int, list[int]]]:
    """The Hungarian method on the seats: (target -> blob for the first target on each blob, blobs used,
    blob -> further targets seated on it)."""
    from scipy.optimize import linear_sum_assignment  # imported here: scipy.optimize costs 0.3 s at import

    rows, cols = linear_sum_assignment(cost)
    out: dict[int, Blob] = {}
    used: set[int] = set()
    owners: dict[int, list[int]] = {}
    for j, c in zip(rows, cols):
        if cost[j, c] < BIG:
            i = seats[int(c)]
            if i in used:
                owners.setdefault(i, []).append(int(j))
            else:
                out[int(j)] = blobs[i]
                used.add(i)
    return out, used, owners


def seat_new_targets(targets: list[Target], blobs: list[Blob], used: set[int], out: dict[int, Blob]) -> None:
    """Targets never seen (and not labelled) take the heaviest free blobs; the robot takes the heaviest."""
    free = sorted((i for i in range(len(blobs)) if i not in used), key=lambda i: -blobs[i].mass)
    order = [j for j, t in enumerate(targets) if not t.seen and j not in out]
    order.sort(key=lambda j: 0 if targets[j].kind == ROBOT else 1)
    for j in order:
        if not free:
            break
        out[j] = blobs[free.pop(0)]
