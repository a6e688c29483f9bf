"""Paths a request may name: inside the data folder, or refused (422) with the reason.

A tank's ``background`` names an image in the data folder's ``backgrounds/`` (where POST
/api/tanks/{name}/background writes it); a ``camera`` that is a video file names a file in the data
folder. Both are relative to the data folder; an absolute path, a ``..`` that leaves the folder or a
symbolic link out of it is refused, so no request can make the service read a file it was not given to
read. (``tankside serve --background``/``--camera`` are the operator's own and may name any file.)
The background is served only as a PNG the service decoded and encoded itself (``served_background``).
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from server.tank.models import TankSetupError

BACKGROUNDS_DIR = "backgrounds"  # in the data folder: the backgrounds taken in the panel (or put there)


def inside(data_dir: Path, text: str, field: str, folder: str = "") -> str:
    """``text`` as a path relative to the data folder (or to its ``folder``) that stays inside it,
    symbolic links followed; the same text back (stored as given), or TankSetupError saying why."""
    base = (Path(data_dir) / folder).resolve()
    where = f"the data folder's {folder}/" if folder else "the data folder"
    if "\x00" in text:
        raise TankSetupError(f"{field}: a path may not hold a NUL character")
    p = PurePosixPath(text.replace("\\", "/"))
    if p.is_absolute() or Path(text).is_absolute() or (len(text) > 1 and text[1] == ":"):
        raise TankSetupError(f"{field}: {text!r} is an absolute path; name a file in {where} "
                             f"(relative, e.g. '{folder or 'videos'}/name.png')")
    rel = Path(*p.parts[1:]) if folder and p.parts and p.parts[0] == folder else Path(*p.parts)
    try:
        resolved = (base / rel).resolve()
    except (OSError, RuntimeError) as err:  # a name too long, a loop of links ...
        raise TankSetupError(f"{field}: {text[:80]!r} names no usable file ({type(err).__name__})") from None
    if not resolved.is_relative_to(base):
        raise TankSetupError(f"{field}: {text!r} leads out of {where} (through '..' or a symbolic link); "
                             f"name a file inside it")
    return text


def resolve(data_dir: Path, text: str, folder: str = "") -> Path:
    """The file a checked ``text`` names (see ``inside``)."""
    p = PurePosixPath(text.replace("\\", "/"))
    rel = Path(*p.parts[1:]) if folder and p.parts and p.parts[0] == folder else Path(*p.parts)
    return (Path(data_dir) / folder / rel).resolve()


def check_background(data_dir: Path, text: str | None) -> str | None:
    """A background named by a request: in ``backgrounds/`` (``backgrounds/a.png`` or ``a.png``); the
    path stored (``backgrounds/a.png``), or TankSetupError (422) with the reason."""
    if not text:
        return None
    inside(data_dir, text, "background", BACKGROUNDS_DIR)
    path = resolve(data_dir, text, BACKGROUNDS_DIR)
    if not _is_file(path):
        raise TankSetupError(f"background: no file {text!r} in the data folder's {BACKGROUNDS_DIR}/; take one "
                             "(POST /api/tanks/NAME/background) or put the image there")
    return path.relative_to(Path(data_dir).resolve()).as_posix()  # stored as backgrounds/NAME


def check_camera(data_dir: Path, text: str | None) -> str | None:
    """A camera named by a request: a device index, URL, basler:/biotracker: as before; a video file
    only inside the data folder."""
    if not text:
        return None
    from controller.hardware.trial import is_basler, is_biotracker

    t = text.strip()
    if t.isdigit() or "://" in t or is_basler(t) or is_biotracker(t):
        return text
    inside(data_dir, t, "camera")
    if not _is_file(resolve(data_dir, t)):
        raise TankSetupError(f"camera {text!r}: not a device index (0, 1 ...), a video file in the data folder, "
                             "a stream URL, basler:SERIAL or biotracker:HOST:PORT")
    return text


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:  # a name too long for the file system ...
        return False


def served_background(path: Path, allowed: list[Path]) -> bytes | None:
    """The background as a PNG the service encodes from the decoded image; None if ``path`` is not
    inside one of ``allowed`` (symbolic links followed) or is no image."""
    import cv2

    try:
        real = Path(path).resolve()
    except (OSError, RuntimeError):
        return None
    if not any(real == a or real.is_relative_to(a) for a in allowed) or not _is_file(real):
        return None
    image = cv2.imread(str(real), cv2.IMREAD_UNCHANGED)
    if image is None:
        return None
    ok, buf = cv2.imencode(".png", image)
    return buf.tobytes() if ok else None
