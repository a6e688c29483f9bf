"""Basler cameras through pypylon (Basler's own Python binding of the pylon SDK; ``pip install
tankside[basler]``).

A Basler camera is named in ``--camera`` (or a tank's camera) as

    basler:                       the first Basler camera attached
    basler:40012345               the camera with this serial number
    40012345                      a bare serial number (seven or more digits, or pylon's emulated NNNN-NNNN)
    basler:40012345?exposure_us=8000&gain_db=2&frame_rate_hz=25

The exposure (µs), gain (dB) and frame rate (Hz) come from the query (a tank's settings) or else from
:class:`~controller.hardware.settings.HardwareSettings` (``basler_exposure_us`` ...); a value left unset
keeps what the camera has. :class:`BaslerCamera` is a FrameSource like
controller.tracking.sources.LiveCameraSource: ``read`` returns the newest frame (pylon's "latest image
only" strategy, so a slow step never reads a stale queue), grey uint8, stamped with the host's monotonic
clock when the frame was retrieved (``Frame.t_s`` from the first frame, ``Frame.captured_s`` that
``time.monotonic()`` for the end-to-end latency). A camera that is not attached or does
not open raises SourceError naming the serial numbers that are attached.

pylon's emulated camera (environment ``PYLON_CAMEMU=N`` before the first use of pypylon: N emulated
cameras, serial numbers 0815-0000, 0815-0001 ...) is what the tests run on.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from urllib.parse import parse_qsl

from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.tracking.sources import Frame, FrameIteration, SourceError, to_grey

PREFIX = "basler:"
_BARE_SERIAL = re.compile(r"^(\d{7,}|\d{4}-\d{4})$")
_KEYS = {"exposure_us": "exposure_us", "gain_db": "gain_db", "frame_rate_hz": "frame_rate_hz"}


@dataclass(frozen=True, slots=True)
class BaslerSpec:
    """Which Basler camera and how to set it; None: the first camera / the camera's own value."""

    serial: str | None = None
    exposure_us: float | None = None
    gain_db: float | None = None
    frame_rate_hz: float | None = None


def is_basler(text: str) -> bool:
    """``basler:...`` or a bare Basler serial number (see the module docstring)."""
    t = str(text).strip()
    return t.lower().startswith(PREFIX) or bool(_BARE_SERIAL.match(t))


def parse_basler(text: str, settings: HardwareSettings = DEFAULT) -> BaslerSpec:
    """The camera text as a :class:`BaslerSpec`; SourceError (one line) on an unknown or bad setting."""
    t = str(text).strip()
    body = t[len(PREFIX):] if t.lower().startswith(PREFIX) else t
    serial, _, query = body.partition("?")
    values = {"exposure_us": settings.basler_exposure_us, "gain_db": settings.basler_gain_db,
              "frame_rate_hz": settings.basler_frame_rate_hz}
    for key, raw in parse_qsl(query, keep_blank_values=True):
        if key not in _KEYS:
            raise SourceError(f"camera {t!r}: unknown Basler setting {key!r} (known: {', '.join(_KEYS)})")
        try:
            v = float(raw)
        except ValueError:
            raise SourceError(f"camera {t!r}: {key}={raw!r} is not a number") from None
        if not v > 0 and key != "gain_db":
            raise SourceError(f"camera {t!r}: {key} must be > 0, got {raw}")
        values[key] = v
    return BaslerSpec(serial=serial.strip() or None, **values)


def load_pylon():
    """The pypylon module; SourceError saying how to install it when it cannot load."""
    try:
        from pypylon import genicam, pylon
    except Exception as err:  # not installed, or its shared libraries do not load on this machine
        raise SourceError(f"Basler camera: pypylon does not load ({err}); install it with "
                          "pip install 'tankside[basler]'") from None
    return pylon, genicam


def attached_serials() -> list[str]:
    """Serial numbers of the Basler cameras pylon sees (the emulated ones included)."""
    pylon, _ = load_pylon()
    return [d.GetSerialNumber() for d in pylon.TlFactory.GetInstance().EnumerateDevices()]


def _set_first(nodemap, genicam, names: tuple[str, ...], value: float) -> str:
    """Set the first writable node of ``names`` (SFNC 2 names first, then the older *Abs ones)."""
    for name in names:
        node = nodemap.GetNode(name)
        if node is not None and genicam.IsWritable(node):
            lo, hi = node.GetMin(), node.GetMax()
            if not lo <= value <= hi:
                raise SourceError(f"Basler {name} {value:g} is outside the camera's range {lo:g}..{hi:g}")
            node.SetValue(value)
            return name
    raise SourceError(f"the Basler camera has no writable {' / '.join(names)}")


class BaslerCamera(FrameIteration):
    """A Basler camera as a FrameSource; see the module docstring."""

    def __init__(self, spec: BaslerSpec | str, timeout_s: float = 1.0, settings: HardwareSettings = DEFAULT) -> None:
        if isinstance(spec, str):
            spec = parse_basler(spec, settings)
        self.spec = spec
        self.timeout_s = float(timeout_s)
        pylon, genicam = load_pylon()
        self._pylon = pylon
        factory = pylon.TlFactory.GetInstance()
        devices = list(factory.EnumerateDevices())
        serials = [d.GetSerialNumber() for d in devices]
        if spec.serial is None:
            if not devices:
                raise SourceError("no Basler camera is attached (pylon sees none)")
            device = devices[0]
        else:
            match = [d for d in devices if d.GetSerialNumber() == spec.serial]
            if not match:
                seen = ", ".join(serials) if serials else "none"
                raise SourceError(f"Basler camera {spec.serial} is not attached (attached: {seen})")
            device = match[0]
        self.serial = device.GetSerialNumber()
        self.model = device.GetModelName()
        try:
            self.cam = pylon.InstantCamera(factory.CreateDevice(device))
            self.cam.Open()
        except Exception as err:  # in use by another program, no access rights ...
            raise SourceError(f"Basler camera {self.serial} does not open: {err}") from None
        try:
            self.applied = self._configure(genicam)
            self.width = int(self.cam.Width.GetValue())
            self.height = int(self.cam.Height.GetValue())
            self.cam.StartGrabbing(pylon.GrabStrategy_LatestImageOnly)
        except SourceError:
            self.cam.Close()
            raise
        except Exception as err:
            self.cam.Close()
            raise SourceError(f"Basler camera {self.serial}: {err}") from None
        self.status = "ok"
        self.index = 0
        self._t0: float | None = None

    def _configure(self, genicam) -> dict:
        """Exposure, gain and frame rate as asked; returns the values the camera reports back."""
        nm = self.cam.GetNodeMap()
        s = self.spec
        out: dict[str, float] = {}
        for node in ("ExposureAuto", "GainAuto"):
            n = nm.GetNode(node)
            if n is not None and genicam.IsWritable(n) and (
                    (node == "ExposureAuto" and s.exposure_us is not None) or (node == "GainAuto" and s.gain_db is not None)):
                n.FromString("Off")
        if s.exposure_us is not None:
            name = _set_first(nm, genicam, ("ExposureTime", "ExposureTimeAbs"), s.exposure_us)
            out["exposure_us"] = float(nm.GetNode(name).GetValue())
        if s.gain_db is not None:
            name = _set_first(nm, genicam, ("Gain", "GainAbs"), s.gain_db)
            out["gain_db"] = float(nm.GetNode(name).GetValue())
        if s.frame_rate_hz is not None:
            enable = nm.GetNode("AcquisitionFrameRateEnable")
            if enable is not None and genicam.IsWritable(enable):
                enable.SetValue(True)
            name = _set_first(nm, genicam, ("AcquisitionFrameRate", "AcquisitionFrameRateAbs"), s.frame_rate_hz)
            out["frame_rate_hz"] = float(nm.GetNode(name).GetValue())
        return out

    def read(self, timeout_s: float | None = None) -> Frame | None:
        if self.status != "ok":
            return None
        pylon = self._pylon
        wait_ms = int(1000 * (self.timeout_s if timeout_s is None else timeout_s))
        try:
            res = self.cam.RetrieveResult(max(1, wait_ms), pylon.TimeoutHandling_Return)
        except Exception as err:  # the camera was unplugged
            self.status = f"failed: Basler camera {self.serial}: {err}"
            return None
        if res is None or not res.IsValid():
            self.status = "failed: no frame from the Basler camera within the timeout"
            return None
        try:
            if not res.GrabSucceeded():
                self.status = f"failed: Basler grab error {res.GetErrorCode()}: {res.GetErrorDescription()}"
                return None
            image = to_grey(res.GetArray())
        finally:
            res.Release()
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        f = Frame(now - self._t0, image, self.index, now)
        self.index += 1
        return f

    def close(self) -> None:
        try:
            if self.cam.IsGrabbing():
                self.cam.StopGrabbing()
            self.cam.Close()
        except Exception:
            pass
        if self.status == "ok":
            self.status = "ended"
