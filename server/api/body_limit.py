"""A cap on request bodies: one oversized upload must not hold the API up.

The largest valid body is a few MB (a 1000 x 1000 occupancy grid, ~3 MB of JSON; a
3,600 s sysid log, ~3 MB of CSV), so `MAX_BODY_BYTES` = 16 MiB leaves room. A 27 MB grid
used to be parsed, validated and echoed into its 422 on the event loop: /api/health waited
31 s behind it. Over the cap the answer is 413 before the body is read (from
Content-Length), or as soon as a body without one (chunked) passes the cap: such a body is
read here, at most the cap, and handed on.
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["MAX_BODY_BYTES", "BodyLimit"]

MAX_BODY_BYTES = 16 * 1024 * 1024  # [bytes]


class BodyLimit:
    """ASGI middleware: 413 `{"detail": ...}` for an HTTP request body over `max_bytes`."""

    def __init__(self, app: Any, max_bytes: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def _refuse(self, send: Any) -> None:
        body = json.dumps({"detail": f"the request body is larger than {self.max_bytes // (1024 * 1024)} MiB, "
                                     "the most any request needs"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers") or ()).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            await self._refuse(send)
            return
        if length is not None or scope.get("method") not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)  # the server reads no more than Content-Length
            return
        # no Content-Length (a chunked upload): read it here, at most the cap, then replay it
        buffered: list[Any] = []
        seen = 0
        while True:
            message = await receive()
            buffered.append(message)
            if message["type"] != "http.request":
                break
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                await self._refuse(send)
                return
            if not message.get("more_body", False):
                break

        async def replay() -> Any:
            return buffered.pop(0) if buffered else await receive()

        await self.app(scope, replay, send)
