"""Dask schedulers for sweeps: the address check, a probe with a hard timeout, the client."""

from __future__ import annotations

import re
from typing import Any

from quad_ctrl.errors import ConfigError, escape_text

__all__ = ["SCHEDULER_TIMEOUT_S", "open_scheduler", "require_cluster"]


#: seconds allowed to reach a scheduler and read its identity (a hard limit)
SCHEDULER_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]{1,253}):(\d{1,5})$")


def require_cluster(address: str) -> tuple[str, str, int] | None:
    """Check a ``--scheduler`` address before anything is made; ConfigError (exit 2) if bad.

    Accepted: ``local``, ``tcp://host:port`` and ``tls://host:port`` (port 1-65535).
    Needs Dask's ``distributed`` (the extra ``cluster``). Returns (scheme, host, port), or None
    for ``local``.
    """
    shown = escape_text(address)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(
            f"--scheduler {shown}: needs Dask's distributed: pip install 'quad-ctrl[cluster]'"
        ) from None
    if address == "local":
        return None
    m = _ADDRESS.fullmatch(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ConfigError(
            f"--scheduler {shown}: expected 'local', tcp://HOST:PORT or tls://HOST:PORT"
        )
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))


def _probe_scheduler(address: str, timeout: float, security: Any = None) -> None:
    """Connect with a hard timeout and ask the endpoint who it is; ConfigError unless Dask's."""
    import asyncio

    from distributed.comm import connect

    async def ask() -> Any:
        kwargs = security.get_connection_args("client") if security is not None else {}
        comm = await connect(address, timeout=timeout, **kwargs)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> Any:
        return await asyncio.wait_for(ask(), timeout)

    shown = escape_text(address)
    try:
        reply = asyncio.run(bounded())
    except TimeoutError:
        raise ConfigError(
            f"--scheduler {shown}: cannot connect: no Dask scheduler answered within {timeout:g} s"
        ) from None
    except Exception as exc:  # refused, reset, garbage instead of Dask's protocol, TLS errors
        detail = escape_text(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        raise ConfigError(
            f"--scheduler {shown}: cannot connect (not a reachable Dask scheduler): {detail}"
        ) from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ConfigError(
            f"--scheduler {shown}: cannot connect: the endpoint is not a Dask scheduler"
        )


def open_scheduler(address: str) -> tuple[Any, Any]:
    """A Dask client and the cluster it started (or None).

    ``local`` starts a cluster on the loopback interface only (its dashboard too); anything else
    is the address of an existing scheduler.

    Raises:
        ConfigError: Dask's ``distributed`` is not installed (it is the extra ``cluster``), or
            the scheduler cannot be reached.
    """
    require_cluster(address)
    from distributed import Client, LocalCluster

    if address == "local":
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0", silence_logs=40,
        )  # fmt: skip
        return Client(cluster), cluster
    security = None
    if address.startswith("tls://"):
        from distributed.security import Security

        security = Security()  # certificates from the Dask configuration (distributed.comm.tls)
        if not security.tls_client_cert and not security.tls_ca_file:
            raise ConfigError(
                f"--scheduler {escape_text(address)}: tls:// needs TLS certificates in the Dask "
                "configuration (distributed.comm.tls.ca-file, .client.cert, .client.key)"
            )
    parsed = require_cluster(address)
    assert parsed is not None
    import socket

    try:  # a closed port fails at once, before Dask's own retries
        socket.create_connection(parsed[1:], timeout=SCHEDULER_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(
            f"--scheduler {escape_text(address)}: cannot connect: "
            f"{escape_text(exc.strerror or exc)}"
        ) from None
    _probe_scheduler(address, SCHEDULER_TIMEOUT_S, security)
    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT_S, security=security), None
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(
            f"--scheduler {escape_text(address)}: cannot connect: {escape_text(exc)}"
        ) from None
