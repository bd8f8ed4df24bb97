"""Refuse every socket connection that would leave 127.0.0.1, so a test proves it never reaches out.

huggingface_hub hard-codes https://huggingface.co for some calls (0.35: DatasetCard.validate); with
this guard installed such a call fails loudly instead of silently depending on the network.
"""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Callable

import huggingface_hub.constants

_INET = (socket.AF_INET, socket.AF_INET6)

try:  # what a refused connection raises through huggingface_hub: its HTTP client's (httpx in 1.x,
    # httpx2 in 2.x) or requests' (0.x)
    from huggingface_hub.utils import httpx as _http

    CONNECTION_ERRORS: tuple[type[Exception], ...] = (_http.ConnectError,)
except ImportError:
    import requests

    CONNECTION_ERRORS = (requests.ConnectionError,)


def _is_loopback(address: object) -> bool:
    try:
        return ipaddress.ip_address(address[0]).is_loopback  # type: ignore[index]
    except (TypeError, ValueError, IndexError):
        return False


def _guarded(connect: Callable) -> Callable:
    def checked(sock: socket.socket, address: object):
        if sock.family in _INET and not _is_loopback(address):
            raise ConnectionRefusedError(f"loopback-only test: refused connection to {address!r}")
        return connect(sock, address)

    return checked


def _guarded_methods() -> dict[str, Callable]:
    return {name: _guarded(getattr(socket.socket, name)) for name in ("connect", "connect_ex")}


def install() -> None:
    """Guard this whole process (for the fresh processes the tests start)."""
    for name, method in _guarded_methods().items():
        setattr(socket.socket, name, method)


def guard(monkeypatch) -> None:
    """Guard the test process until `monkeypatch` (pytest's) is undone."""
    for name, method in _guarded_methods().items():
        monkeypatch.setattr(socket.socket, name, method)


def use_hub(monkeypatch, endpoint: str) -> None:
    """In-process, what HF_ENDPOINT=endpoint and HF_HUB_DISABLE_IMPLICIT_TOKEN=1 do for a fresh process
    (huggingface_hub reads both at import), with the guard on and no proxy for the loopback."""
    guard(monkeypatch)
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")
    monkeypatch.setattr(huggingface_hub.constants, "ENDPOINT", endpoint)
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_DISABLE_IMPLICIT_TOKEN", True)
