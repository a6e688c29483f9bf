"""A debugging hook for the service's memory: with ``TANKSIDE_TRACEMALLOC_DIR`` set, ``tankside serve``
starts :mod:`tracemalloc` and, on each ``SIGUSR1``, dumps a snapshot into that folder
(``snapshot-<n>.tracemalloc``). ``benchmarks/soak_memory.py --tracemalloc`` compares two of them (the
lines that grew most). Off by default: tracing costs time and memory of its own.
"""

from __future__ import annotations

import os
import signal
import tracemalloc
from pathlib import Path

VARIABLE = "TANKSIDE_TRACEMALLOC_DIR"
FRAMES = 12


def install_from_environment() -> Path | None:
    """Start tracing and the SIGUSR1 snapshot if the variable names a folder; the folder, else None."""
    folder = os.environ.get(VARIABLE)
    if not folder:
        return None
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    tracemalloc.start(FRAMES)
    count = [0]

    def dump(_signum, _frame) -> None:
        count[0] += 1
        tracemalloc.take_snapshot().dump(str(out / f"snapshot-{count[0]}.tracemalloc"))
        (out / f"snapshot-{count[0]}.done").touch()

    signal.signal(signal.SIGUSR1, dump)
    return out


def top_growth(before: Path, after: Path, limit: int = 15, key: str = "traceback",
               frames_shown: int = 6) -> list[str]:
    """The allocation sites that grew most between two dumped snapshots, as printable lines."""
    old = tracemalloc.Snapshot.load(str(before))
    new = tracemalloc.Snapshot.load(str(after))
    total_old = sum(s.size for s in old.statistics("filename"))
    total_new = sum(s.size for s in new.statistics("filename"))
    lines = [f"traced by Python: {total_old / 1e6:.1f} MB at the first snapshot, {total_new / 1e6:.1f} MB at the second"]
    lines.append("by file:")
    for stat in new.compare_to(old, "filename")[:limit]:
        lines.append(f"{stat.size_diff / 1e6:+9.2f} MB {stat.count_diff:+8d} blocks  {stat.traceback[0].filename}")
    lines.append(f"by {key}:")
    for stat in new.compare_to(old, key)[:limit]:
        lines.append(f"{stat.size_diff / 1e6:+9.2f} MB {stat.count_diff:+8d} blocks")
        frames = stat.traceback.format()
        lines.extend("    " + f for f in frames[-2 * frames_shown:])
    return lines
