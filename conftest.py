"""Repo-wide pytest fixtures: every test talks DDS only on this machine, in its own domain.

``ros_domain`` hands out a ROS_DOMAIN_ID no other test (in this run or in another
pytest run on the machine) holds, by taking an exclusive lock file per id.
"""

import fcntl
import os
import tempfile

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

_DOMAIN_RANGE = range(110, 200)  # below 232 (port limit); away from the interactive 42


def _lock_free_domain():
    lock_dir = os.path.join(tempfile.gettempdir(), 'sea_vsic_domains')
    os.makedirs(lock_dir, exist_ok=True)
    start = os.getpid() % len(_DOMAIN_RANGE)
    for i in range(len(_DOMAIN_RANGE)):
        domain = _DOMAIN_RANGE[(start + i) % len(_DOMAIN_RANGE)]
        fh = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        return domain, fh
    raise RuntimeError('no free ROS_DOMAIN_ID for the test')


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID of this test's own, exported in os.environ for subprocesses."""
    domain, fh = _lock_free_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        yield domain
    finally:
        fh.close()


@pytest.fixture
def ros_env(ros_domain):
    """os.environ copy for subprocesses: own domain, LOCALHOST discovery, unbuffered."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(ros_domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env
