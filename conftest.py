"""Repo-wide pytest fixtures: every test talks DDS only on this machine, in its own domain.

``ros_domain`` hands out a ROS_DOMAIN_ID no other test (in this run or in another
pytest run on the machine) holds, by taking an exclusive lock file per id.
"""

import os

import pytest

from sea_experiments.runs.domains import acquire_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID of this test's own, exported in os.environ for subprocesses."""
    domain, fh = acquire_domain()   # 110-199, shared with the experiments' scheme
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
