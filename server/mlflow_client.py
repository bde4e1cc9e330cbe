"""Read-side MLflow access for the API (metric histories of a job's run), over HTTP."""

from __future__ import annotations

import httpx

__all__ = ["MlflowUnavailableError", "metric_history", "ping"]


class MlflowUnavailableError(RuntimeError):
    """The tracking server did not answer."""


def ping(tracking_uri: str, timeout: float = 1.0) -> bool:
    """True when the tracking server answers `/health`."""
    try:
        return httpx.get(f"{tracking_uri.rstrip('/')}/health", timeout=timeout).status_code == 200
    except httpx.HTTPError:
        return False


def metric_history(tracking_uri: str, run_id: str, timeout: float = 5.0) -> dict[str, list[dict[str, float]]]:
    """`{name: [{step, value, timestamp}]}` of every metric of run `run_id` (REST 2.0 API)."""
    base = f"{tracking_uri.rstrip('/')}/api/2.0/mlflow"
    try:
        with httpx.Client(timeout=timeout) as client:
            run = client.get(f"{base}/runs/get", params={"run_id": run_id})
            run.raise_for_status()
            names = [m["key"] for m in run.json()["run"]["data"].get("metrics", [])]
            out: dict[str, list[dict[str, float]]] = {}
            for name in names:
                r = client.get(f"{base}/metrics/get-history",
                               params={"run_id": run_id, "metric_key": name, "max_results": 25000})
                r.raise_for_status()
                points = r.json().get("metrics", [])
                out[name] = sorted(
                    ({"step": int(p.get("step", 0)), "value": float(p["value"]),
                      "timestamp": int(p.get("timestamp", 0))} for p in points),
                    key=lambda p: (p["step"], p["timestamp"]),
                )
            return out
    except (httpx.HTTPError, KeyError, ValueError) as exc:
        raise MlflowUnavailableError(f"MLflow at {tracking_uri} unavailable: {exc}") from exc
