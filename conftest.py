"""Repo-wide pytest fixtures: every test talks DDS only on this machine, in its own domain.

``ros_domain`` hands out a ROS_DOMAIN_ID no other test (in this run or in another
pytest run on the machine) holds, by taking an exclusive lock file per id.
"""

import os

import pytest

from sea_experiments.runs.domains import DOMAIN_RANGE, acquire_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


@pytest.fixture
def ros_domain_candidates():
    """The domains ``ros_domain`` may hand out (a test module overrides this fixture to
    narrow them)."""
    return DOMAIN_RANGE             # 110-199, shared with the experiments' scheme


@pytest.fixture
def ros_domain(monkeypatch, ros_domain_candidates):
    """A ROS_DOMAIN_ID of this test's own, exported in os.environ for subprocesses."""
    domain, fh = acquire_domain(ros_domain_candidates)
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


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Tests marked ``realtime`` (they time a 1 kHz loop, or run one at SCHED_FIFO) and
    ``root`` (the EtherCAT tests: soft slave and bridge at SCHED_FIFO 30) share one xdist
    group, so that in a run of chosen tests (``scripts/test.sh ARGS``) on two workers they
    run one after another. The whole suite (``scripts/test.sh``) runs them in a phase of
    their own, alone on the machine: a real-time suite's loops run at SCHED_FIFO, but its
    probe, its services and its DDS discovery do not, and on 2 cores another worker's
    processes delay those by seconds."""
    for item in items:
        # root tests run the soft slave and the bridge's cycle at SCHED_FIFO 30: they
        # starve a 1 kHz loop of another test at 10-11 as surely as a second suite does
        if item.get_closest_marker('realtime') is not None or \
                item.get_closest_marker('root') is not None:
            item.add_marker(pytest.mark.xdist_group('realtime'))
