"""A private network namespace with a veth pair in it: the virtual EtherCAT segment.

Both ends of the pair live inside the namespace this helper creates, so no frame can
reach any other interface of the machine. Needs root (``ip netns add``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid
from contextlib import contextmanager

MASTER_IF = 'ecm0'
SLAVE_IF = 'ecs0'


class NetnsUnavailable(RuntimeError):
    pass


def why_unavailable() -> str | None:
    """None if a namespace can be made here, else the reason (not root, no ip)."""
    if os.geteuid() != 0:
        return 'not root: creating a network namespace (ip netns add) needs root'
    if shutil.which('ip') is None:
        return "the 'ip' tool (Debian package iproute2) is not installed"
    return None


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], check=check, capture_output=True, text=True,
                          timeout=10)


@contextmanager
def virtual_segment(prefix: str = 'seavsic'):
    """Yield the namespace name; master end MASTER_IF, slave end SLAVE_IF, both inside."""
    reason = why_unavailable()
    if reason:
        raise NetnsUnavailable(reason)
    ns = f'{prefix}_{os.getpid()}_{uuid.uuid4().hex[:6]}'
    _ip('netns', 'add', ns)
    try:
        _ip('-n', ns, 'link', 'add', MASTER_IF, 'type', 'veth', 'peer', 'name', SLAVE_IF)
        for dev in (MASTER_IF, SLAVE_IF, 'lo'):
            _ip('-n', ns, 'link', 'set', dev, 'up')
        yield ns
    finally:
        pids = _ip('netns', 'pids', ns, check=False).stdout.split()
        for pid in pids:
            try:
                os.kill(int(pid), 9)
            except (ProcessLookupError, ValueError):
                pass
        _ip('netns', 'del', ns, check=False)


def in_netns(ns: str, argv: list[str]) -> list[str]:
    return ['ip', 'netns', 'exec', ns, *argv]
