"""The tests' one-off HTTP calls: ``httpx.get`` and its siblings with one TLS context for the whole process.

Each ``httpx.get(...)`` builds a new client, and with it a new TLS context that loads the CA bundle again:
about 30 ms of CPU per call, even for plain http:// to the test's own service. The tests poll services
(``wait_for`` every 50 ms, a service's start every 100 ms), so that was more than half a core while they
waited. These functions are ``httpx``'s own, called with a context made once (about 1 ms a call), and
otherwise the same: a fresh connection per call, no cookies kept between calls.
"""

from __future__ import annotations

import ssl

import httpx

_TLS = ssl.create_default_context()


def request(method: str, url: str, **kwargs) -> httpx.Response:
    kwargs.setdefault("verify", _TLS)
    return httpx.request(method, url, **kwargs)


def get(url: str, **kwargs) -> httpx.Response:
    return request("GET", url, **kwargs)


def post(url: str, **kwargs) -> httpx.Response:
    return request("POST", url, **kwargs)


def put(url: str, **kwargs) -> httpx.Response:
    return request("PUT", url, **kwargs)


def patch(url: str, **kwargs) -> httpx.Response:
    return request("PATCH", url, **kwargs)


def delete(url: str, **kwargs) -> httpx.Response:
    return request("DELETE", url, **kwargs)
