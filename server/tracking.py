"""Tracking errors of the robots, measured once each on one background thread.

`GET /api/robots` only reads what was measured: the built-ins are measured when the service
starts (milliseconds each) and kept in memory; a user profile is measured once after
`POST /api/robots` stored it, and the result is stored with the profile
(`robot_profiles.tracking_error_m`), so a restart does not measure it again. Profiles whose
measurement did not finish before a shutdown are measured at the next start. One worker
thread: a burst of POSTs queues instead of running many measurements at once.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from server.db.store import Store

__all__ = ["TrackingErrors"]

_log = logging.getLogger("server.tracking")


def _measure(document_or_profile: Any) -> float:
    from cenav.embodiments.profiles import load_profile
    from cenav.embodiments.robot import RobotProfile
    from cenav.embodiments.tracking import tracking_error

    profile = (document_or_profile if isinstance(document_or_profile, RobotProfile)
               else load_profile(document_or_profile))
    return float(tracking_error(profile).error_m)


class TrackingErrors:
    """The measured tracking error of each robot [m]; None while not measured (yet)."""

    def __init__(self, store: Store) -> None:
        self.store = store
        self._builtin: dict[str, float] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cenav-tracking")
        self._pending: list[Future[None]] = []
        self._queued_user: dict[str, Future[None]] = {}  # name -> its measurement not started yet

    def start(self, builtins: dict[str, Any]) -> None:
        """Queue the built-ins and every stored user profile not measured yet."""
        for name, profile in builtins.items():
            self._submit(self._measure_builtin, name, profile)
        for row in self.store.list_robots():
            if row.tracking_error_m is None:
                self.measure_user(row.name, row.document)

    def builtin(self, name: str) -> float | None:
        """The built-in robot's tracking error, None until measured."""
        with self._lock:
            return self._builtin.get(name)

    def measure_user(self, name: str, document: dict[str, Any]) -> Future[None]:
        """Queue the measurement of a stored user profile; the result goes to the store. A
        queued measurement of an older document of the same robot is dropped (repeated POSTs
        of one name queue one measurement, not many)."""
        with self._lock:
            older = self._queued_user.get(name)
        if older is not None:
            older.cancel()  # False when it already runs: then its result is refused as stale
        fut = self._submit(self._measure_user, name, document)
        with self._lock:
            self._queued_user[name] = fut
        return fut

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until everything queued so far is measured or dropped (tests, shutdown)."""
        for fut in list(self._pending):
            if not fut.cancelled():
                fut.result(timeout=timeout_s)

    def close(self) -> None:
        """Drop what is still queued; a running measurement finishes on its own."""
        self._pool.shutdown(wait=False, cancel_futures=True)

    def _submit(self, fn: Any, *args: Any) -> Future[None]:
        fut = self._pool.submit(fn, *args)
        with self._lock:
            self._pending = [f for f in self._pending if not f.done()] + [fut]
        return fut

    def _measure_builtin(self, name: str, profile: Any) -> None:
        try:
            value = _measure(profile)
        except Exception as exc:
            _log.warning("tracking error of %s failed: %s", name, exc)
            return
        with self._lock:
            self._builtin[name] = value

    def _measure_user(self, name: str, document: dict[str, Any]) -> None:
        with self._lock:
            self._queued_user.pop(name, None)
        try:
            value = _measure(document)
        except Exception as exc:
            _log.warning("tracking error of user robot %s failed: %s", name, exc)
            return
        if not self.store.set_robot_tracking_error(name, document, value):
            _log.info("robot %s changed while measured; its new profile is measured next", name)
