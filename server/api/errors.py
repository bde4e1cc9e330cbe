"""Error responses: 422 bodies that are always valid JSON; 405 with the true `Allow`.

FastAPI's default handler echoes each refused input in the error body; a request carrying
`NaN` or `Infinity` (which Python's JSON parser accepts) then fails to serialise and turns
into a 500. This handler writes non-finite numbers as the strings "NaN", "Infinity" and
"-Infinity" instead, so the client still sees which value was refused.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException
from starlette.routing import Match, Mount

from cenav.json_safe import map_non_finite

__all__ = ["finite_json", "http_error_handler", "validation_error_handler"]


def finite_json(value: Any) -> Any:
    """`value` (JSON-like) with every non-finite float replaced by its JSON-safe name."""
    return map_non_finite(value, lambda x: "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity"))


_ECHO_LIMIT = 1000  # [chars] of JSON: a larger refused input is summarised, not echoed back


def _leaves_over(value: Any, budget: int) -> bool:
    """Whether `value` holds more than `budget` leaves (scalars), counting no further than
    that: a 3000 x 3000 grid is told large after ~1000 steps, not after 9 M."""
    todo, seen = [value], 0
    while todo:
        item = todo.pop()
        if isinstance(item, dict):
            todo += item.values()
        elif isinstance(item, list | tuple):
            todo += item
        else:
            seen += 1
        if seen + len(todo) > budget:
            return True
    return False


def _echo(value: Any) -> Any:
    """The refused input as the error shows it: itself, or a short summary when large (a
    20,000-box world gave a 320 KB error body). Sized before it is encoded."""
    if not _leaves_over(value, _ECHO_LIMIT // 4):
        size = len(json.dumps(jsonable_encoder(finite_json(value)), default=str))
        if size <= _ECHO_LIMIT:
            return value
    what = f"a list of {len(value)} items" if isinstance(value, list) else (
        f"an object with {len(value)} keys" if isinstance(value, dict) else f"a {type(value).__name__}")
    return f"<{what}: too large to echo>"


def _errors(exc: Exception, request: Request) -> list[dict[str, Any]]:
    """The 422's error list (see `validation_error_handler`); in a worker thread."""
    raw = exc.errors() if isinstance(exc, RequestValidationError) else []
    # summarise each input before encoding: encoding a 9 M-cell grid took 30 s
    errors = [{**e, "input": _echo(e["input"])} if "input" in e else dict(e) for e in raw]
    errors = finite_json(jsonable_encoder(errors))
    json_body = request.headers.get("content-type", "").split(";")[0].strip().endswith("json")
    for e in errors:
        if not json_body and list(e.get("loc", [])) == ["body"] and request.method in ("POST", "PUT", "PATCH"):
            e["msg"] += f" (the body must be JSON, sent as Content-Type: application/json; got " \
                        f"{request.headers.get('content-type') or 'none'!r})"
    return errors


async def validation_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """422 with FastAPI's usual `{"detail": [{loc, msg, type, input}, ...]}`, JSON-safe; a
    large input is summarised, and a body that is not JSON says so. Built in a worker thread,
    so that a large refused body does not stop the event loop."""
    import anyio

    errors = await anyio.to_thread.run_sync(_errors, exc, request)
    return JSONResponse(status_code=422, content={"detail": errors})


_UNPARSABLE = "There was an error parsing the body"  # FastAPI's 400 for a body it cannot decode
_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS", "TRACE")


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route serves at the request's path (Starlette's 405 names only the
    first route's, e.g. `GET, HEAD` for /api/jobs, which also takes POST). The dashboard's
    catch-all static mount at "/" is left out: it would claim GET on every path."""
    allowed = []
    for method in _METHODS:
        probe = {**request.scope, "method": method}
        for route in request.app.router.routes:
            if isinstance(route, Mount) and route.path in ("", "/"):
                continue
            if route.matches(probe)[0] == Match.FULL:
                allowed.append(method)
                break
    return allowed


def _unparsable_reason(cause: BaseException | None) -> str:
    """Why FastAPI could not decode the body (it raises its 400 `from` json.loads' error):
    bytes that are not UTF-8, or an integer longer than Python's int-from-string limit
    (`sys.get_int_max_str_digits()`, 4300 digits), which is valid JSON that Python refuses."""
    if isinstance(cause, UnicodeDecodeError):
        return "the body is not valid JSON: it is not UTF-8 text"
    if isinstance(cause, ValueError) and "integer string conversion" in str(cause):
        return (f"the body holds an integer of more than {sys.get_int_max_str_digits()} digits, "
                "which the service does not read (no field takes such a number)")
    return "the body is not valid JSON"


async def http_error_handler(request: Request, exc: Exception) -> Response:
    """FastAPI's handler, with a 422 (as for any other malformed body) where FastAPI answers
    400 to bytes it cannot decode, and a 405 whose `Allow` lists all of the path's methods, also
    where the static mount answered 404 for a method an API route does not take (GET of a
    POST-only route)."""
    assert isinstance(exc, HTTPException)
    if exc.status_code == 400 and exc.detail == _UNPARSABLE:  # bytes json.loads refused
        return JSONResponse(status_code=422, content={"detail": [
            {"loc": ["body"], "msg": _unparsable_reason(exc.__cause__), "type": "json_invalid"}]})
    if exc.status_code in (404, 405):
        allowed = _allowed_methods(request)
        if allowed and request.method not in allowed:
            exc = HTTPException(405, detail="Method Not Allowed",
                                headers={**(exc.headers or {}), "Allow": ", ".join(allowed)})
    return await http_exception_handler(request, exc)
