"""Robofish track files (docs/method.md §10, docs/track-format.md): write one as the trial runs, read any.

    format.py    the layout, its constants, Track and Entity (what a read track holds), TrackError
    writing.py   TrackWriter: a trial's file as it runs, flushed at least every second
    disk.py      the disk under it: does it take the next flush (a probe), what a refused write says
    reading.py   read_track: any robofish 1.0 file, ours (with /tankside) or another tool's

Import the names below from ``controller.tracks``; the modules are its parts.
"""

from controller.tracks.format import FORMAT_URL, FORMAT_VERSION, Entity, Track, TrackError
from controller.tracks.reading import read_track
from controller.tracks.writing import TrackWriter

__all__ = ["FORMAT_URL", "FORMAT_VERSION", "Entity", "Track", "TrackError", "TrackWriter", "read_track"]
