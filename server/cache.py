"""A cache of GET responses, valid until the next database commit (server.db.data_version).

The panel and scripts poll the same few resources; between two changes the answer is the same bytes.
Only the listed, purely database-derived paths are cached; the live state, health, traces of a running
trial and track downloads never are. Nothing is cached where several services may share the database
(``--db URL``: another service's commits do not reach this process's version).
"""

from __future__ import annotations

import re
from collections import OrderedDict

from server.db import data_version

CACHED = re.compile(r"^/api/(fish(/\d+(/body-sizes)?)?|experiments(/\d+(/trials)?)?|trials(/\d+)?)$")
MAX_ENTRIES = 512
MAX_BYTES = 16 * 1024 * 1024  # all cached bodies together
MAX_ENTRY_BYTES = 1024 * 1024  # a larger answer is not kept (computed again: it is rare and large)


def body_bytes(messages: list[dict]) -> int:
    return sum(len(m.get("body", b"")) for m in messages)


class ResponseCache:
    """Pure ASGI middleware (no per-request task or thread).

    Bounded by :data:`MAX_ENTRIES` answers and :data:`MAX_BYTES` of bodies together, least recently used
    first out; an answer over :data:`MAX_ENTRY_BYTES` is never kept. Entries of an older data version can
    never be served again and are dropped at the first request after a commit (before, they stayed until
    the cache held 512: under generated requests, 512 lists of thousands of fish with distinct query
    strings, hundreds of MB).
    """

    def __init__(self, app, enabled: bool = True, state=None) -> None:
        self.app = app
        if state is not None:
            state.response_cache = self  # GET /api/health/memory reports its size
        self.enabled = enabled  # off where several services may share the database (Settings.database_shared)
        self.entries: OrderedDict[tuple[str, bytes], list[dict]] = OrderedDict()
        self.version = data_version.value  # the data version of every entry
        self.bytes = 0
        self.hits = 0

    def _drop_stale(self, version: int) -> None:
        if version != self.version:
            self.entries.clear()
            self.bytes = 0
            self.version = version

    def store(self, key: tuple[str, bytes], version: int, messages: list[dict]) -> None:
        """Keep an answer computed at ``version`` (not if a commit came meanwhile, or if it is too large)."""
        self._drop_stale(data_version.value)
        size = body_bytes(messages)
        if version != self.version or size > MAX_ENTRY_BYTES:
            return
        old = self.entries.pop(key, None)
        if old is not None:
            self.bytes -= body_bytes(old)
        self.entries[key] = messages
        self.bytes += size
        while self.entries and (len(self.entries) > MAX_ENTRIES or self.bytes > MAX_BYTES):
            _, out = self.entries.popitem(last=False)
            self.bytes -= body_bytes(out)

    def sizes(self) -> dict:
        return {"entries": len(self.entries), "bytes": self.bytes, "max_entries": MAX_ENTRIES, "max_bytes": MAX_BYTES}

    async def __call__(self, scope, receive, send) -> None:
        if (not self.enabled or scope["type"] != "http" or scope["method"] != "GET"
                or not CACHED.match(scope["path"])):
            await self.app(scope, receive, send)
            return
        key = (scope["path"], scope.get("query_string", b""))
        version = data_version.value  # read before computing: a commit meanwhile invalidates it
        self._drop_stale(version)
        hit = self.entries.get(key)
        if hit is not None:
            self.entries.move_to_end(key)
            self.hits += 1
            for message in hit:
                await send(message)
            return
        messages: list[dict] = []

        async def capture(message) -> None:
            messages.append(message)
            await send(message)

        await self.app(scope, receive, capture)
        if messages and messages[0].get("status") == 200 and not any(m.get("more_body") for m in messages):
            self.store(key, version, messages)
