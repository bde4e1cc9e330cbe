"""The embedded Ray instance of `cenav-cli up`: every Ray process listens on 127.0.0.1 only.

Ray's GCS, raylet and worker gRPC servers have no authentication of their own; whoever
reaches their ports can run code as the service's user. By default `ray.init()` binds them
to all interfaces, and it rewrites `_node_ip_address="127.0.0.1"` into the machine's
routable address (`ray._private.services.resolve_ip_for_localhost`). Ray keeps a node on
loopback only when multi-node clusters are disabled (`RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`,
the Windows/macOS default): then the node address stays 127.0.0.1 and Ray's C++ servers
bind it. A cluster joined with `RAY_ADDRESS` (docker-compose) is not started here; it keeps
its own network.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["LOOPBACK", "start_embedded_ray"]

_log = logging.getLogger("server.embedded_ray")

LOOPBACK = "127.0.0.1"
_SINGLE_NODE_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"  # ray._private.ray_constants


@contextmanager
def _single_node() -> Iterator[None]:
    """Ray's single-node mode while `ray.init` starts the node (the processes it spawns
    inherit the environment), restored afterwards so that a later `ray start` is unaffected."""
    saved_env = os.environ.get(_SINGLE_NODE_ENV)
    os.environ[_SINGLE_NODE_ENV] = "0"
    from ray._private import ray_constants  # read at import; ray may be imported already

    saved = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved
        if saved_env is None:
            os.environ.pop(_SINGLE_NODE_ENV, None)
        else:
            os.environ[_SINGLE_NODE_ENV] = saved_env


def start_embedded_ray(num_cpus: int | None) -> None:
    """Start a local Ray node bound to 127.0.0.1 (no dashboard) unless Ray is initialised.

    Raises:
        RuntimeError: Ray came up on another address (a Ray release that changed the
            mechanism above); it is shut down again rather than left listening.
    """
    import ray

    if ray.is_initialized():
        return
    with _single_node():
        ray.init(num_cpus=num_cpus, include_dashboard=False, dashboard_host=LOOPBACK,
                 namespace="cenav", log_to_driver=False, _node_ip_address=LOOPBACK)
    node_ip = ray.util.get_node_ip_address()
    if node_ip != LOOPBACK:
        ray.shutdown()
        raise RuntimeError(f"embedded Ray came up on {node_ip}, not {LOOPBACK}; refusing to run it "
                           "on a routable address")
    _log.info("embedded Ray on %s", LOOPBACK)
