"""Faults injected at the operating system's boundary, for the fault tests (tests/server/test_faults.py).

full_disk.c is a small LD_PRELOAD library that makes a real service process see a full data disk
(write calls answering ENOSPC) without mounting anything, for machines where a test cannot mount a
small tmpfs. ``build_full_disk`` compiles it with gcc; ``full_disk_env`` gives the variables that load
it into the service (and the trial workers, which inherit the environment) and point it at a folder and
a flag file: while the flag file exists, every write to a file in that folder fails with ENOSPC.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

SOURCE = Path(__file__).with_name("full_disk.c")


def build_full_disk(out_dir: Path) -> Path:
    """Compile full_disk.c into ``out_dir``/full_disk.so; raises RuntimeError saying why it could not."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("the full-disk fault test needs gcc to build tests/support/faults/full_disk.c (apt install gcc)")
    lib = Path(out_dir) / "full_disk.so"
    r = subprocess.run([gcc, "-shared", "-fPIC", "-O2", "-Wall", "-o", str(lib), str(SOURCE), "-ldl"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"gcc could not build {SOURCE.name}:\n{r.stderr}")
    return lib


def full_disk_env(lib: Path, disk_dir: Path, flag: Path) -> dict[str, str]:
    """The service's environment additions: writes under ``disk_dir`` fail with ENOSPC while ``flag`` exists."""
    preload = " ".join(p for p in (str(lib), os.environ.get("LD_PRELOAD", "")) if p)
    return {"LD_PRELOAD": preload, "TANKSIDE_FAULT_DIR": str(disk_dir), "TANKSIDE_FAULT_FLAG": str(flag)}
