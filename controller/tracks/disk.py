"""The data disk under a track file: does it take the next flush, and what a refused write says.

HDF5 cannot flush a file again once a flush has failed (its metadata cache stays half-flushed:
"slist already enabled?"), and a flush that fails halfway on a real disk may leave some of its blocks
written and others not. So :class:`controller.tracks.TrackWriter` asks :func:`disk_takes` first: a
probe reserves as many bytes as the flush may need (in a hidden file next to the track, removed at once)
and only if the disk took them all does the writer touch the file. While the disk refuses, the
file on disk stays as its last flush left it: readable, with every step up to then.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

PROBE_MIN_BYTES = 256 * 1024  # a flush that starts new chunks of every dataset writes ~150 KiB
_ZEROS = bytes(64 * 1024)
# the write errors of a disk with no room left, with the words the message uses
_FULL = {errno.ENOSPC: "No space left on device", errno.EDQUOT: "Disk quota exceeded"}


def probe_path(track: Path) -> Path:
    return track.with_name(f".{track.name}.space-probe")


def disk_takes(track: Path, nbytes: int) -> OSError | None:
    """Reserve ``nbytes`` (at least PROBE_MIN_BYTES) next to ``track`` and remove them: None if the disk
    took every byte, else the OSError it answered. The bytes are allocated (posix_fallocate: no data
    written, so a healthy disk costs a metadata update per flush); where the file system cannot allocate
    they are written as zeros."""
    probe = probe_path(track)
    left = max(int(nbytes), PROBE_MIN_BYTES)
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    except OSError as err:
        return err
    try:
        try:
            os.posix_fallocate(fd, 0, left)
            return None
        except OSError as err:
            if err.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                return err
        while left > 0:
            n = os.write(fd, _ZEROS if left >= len(_ZEROS) else _ZEROS[:left])
            if n <= 0:  # a disk that takes nothing but does not say why
                return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            left -= n
    except OSError as err:
        return err
    finally:
        os.close(fd)
        try:
            os.unlink(probe)
        except OSError:
            pass
    return None


def write_problem(err: BaseException, folder: Path) -> str:
    """One line for a write the disk refused: "the data disk is full (No space left on device) at
    <folder>" for ENOSPC and EDQUOT, else "the data disk refused the track (<why>) at <folder>"."""
    code = getattr(err, "errno", None)
    text = " ".join(str(err).split())
    if code not in _FULL:  # HDF5's errors carry the C library's words inside their text
        code = next((c for c, words in _FULL.items() if words.lower() in text.lower()), code)
    if code in _FULL:
        return f"the data disk is full ({_FULL[code]}) at {folder}"
    why = os.strerror(code) if isinstance(code, int) and code > 0 else text
    return f"the data disk refused the track ({why or type(err).__name__}) at {folder}"
