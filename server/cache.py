"""A cache of GET responses, valid until the next database commit (server.db.data_version).

The panel and scripts poll the same few resources; between two changes the answer is the same bytes.
Only the listed, purely database-derived paths are cached; the live state, health, traces of a running
trial and track downloads never are. Nothing is cached where several services may share the database
(``--db URL``: another service's commits do not reach this process's version).
"""

from __future__ import annotations

import re

from server.db import data_version

CACHED = re.compile(r"^/api/(fish(/\d+(/body-sizes)?)?|experiments(/\d+(/trials)?)?|trials(/\d+)?)$")
MAX_ENTRIES = 512


class ResponseCache:
    """Pure ASGI middleware (no per-request task or thread)."""

    def __init__(self, app, enabled: bool = True) -> None:
        self.app = app
        self.enabled = enabled  # off where several services may share the database (Settings.database_shared)
        self.entries: dict[tuple[str, bytes], tuple[int, list[dict]]] = {}
        self.hits = 0

    async def __call__(self, scope, receive, send) -> None:
        if (not self.enabled or scope["type"] != "http" or scope["method"] != "GET"
                or not CACHED.match(scope["path"])):
            await self.app(scope, receive, send)
            return
        key = (scope["path"], scope.get("query_string", b""))
        version = data_version.value  # read before computing: a commit meanwhile invalidates it
        hit = self.entries.get(key)
        if hit is not None and hit[0] == version:
            self.hits += 1
            for message in hit[1]:
                await send(message)
            return
        messages: list[dict] = []

        async def capture(message) -> None:
            messages.append(message)
            await send(message)

        await self.app(scope, receive, capture)
        if messages and messages[0].get("status") == 200 and not any(m.get("more_body") for m in messages):
            if len(self.entries) >= MAX_ENTRIES:
                self.entries.clear()
            self.entries[key] = (version, messages)
