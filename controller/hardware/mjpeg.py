"""An MJPEG-over-HTTP camera stream of the robot emulator (what many IP cameras serve).

``GET /stream.mjpg`` answers ``multipart/x-mixed-replace`` with one JPEG part per new frame; OpenCV opens it
with ``cv2.VideoCapture("http://host:port/stream.mjpg")``, so the controller reads the emulated camera
through the same LiveCameraSource as a real one. ``GET /frame.jpg`` returns the newest frame once (for a
browser or for clicking the tank corners).
"""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2

BOUNDARY = "tanksideframe"


class MjpegServer:
    def __init__(self, emulator, host: str, port: int, jpeg_quality: int = 90) -> None:
        self.emulator = emulator
        quality = [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)]
        stop = emulator._stop

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # quiet
                pass

            def do_GET(self) -> None:  # noqa: N802 - http.server API
                path = self.path.split("?")[0]
                if path == "/frame.jpg":
                    f = emulator.wait_frame(-1, 2.0)
                    if f is None:
                        self.send_error(503, "no frame yet")
                        return
                    ok, buf = cv2.imencode(".jpg", f.image, quality)
                    self.send_response(200)
                    self.send_header("Content-Type", "image/jpeg")
                    self.send_header("Content-Length", str(len(buf)))
                    self.end_headers()
                    self.wfile.write(buf.tobytes())
                    return
                if path != "/stream.mjpg":
                    self.send_error(404, "try /stream.mjpg or /frame.jpg")
                    return
                if emulator.camera_failed is not None:
                    self.send_error(503, "the camera is unplugged")
                    return
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                last = -1
                try:
                    while not stop.is_set():
                        if emulator.camera_failed is not None:
                            return  # the cable is pulled: the stream ends
                        f = emulator.wait_frame(last, 1.0)
                        if f is None:
                            continue
                        last = f.index
                        ok, buf = cv2.imencode(".jpg", f.image, quality)
                        data = buf.tobytes()
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n\r\n".encode()
                        )
                        self.wfile.write(data)
                        self.wfile.write(b"\r\n")
                except (BrokenPipeError, ConnectionResetError):
                    return

        self.httpd = ThreadingHTTPServer((host, port), Handler)
        self.httpd.daemon_threads = True
        h, p = self.httpd.server_address[:2]
        self.url = f"http://{h}:{p}/stream.mjpg"
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="mjpeg", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
