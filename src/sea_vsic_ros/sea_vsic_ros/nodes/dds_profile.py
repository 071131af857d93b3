"""The Fast DDS profile of the sea_vsic processes (``sea_vsic_ros/fastdds_loop*.xml``).

Every node executable calls :func:`use_loop_profile` before ``rclpy.init``: Fast DDS reads
``FASTRTPS_DEFAULT_PROFILES_FILE`` when the process creates its first participant. Both
profiles shorten a reliable writer's heartbeat period from 3 s to 10 ms, so that readers
acknowledge within milliseconds; the composed lockstep loop waits for those
acknowledgements (``outbox.Outbox``).

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (what env.sh, the tests and CI export) the
process takes ``fastdds_loop_localhost.xml`` and runs with the range ``SYSTEM_DEFAULT``:
the profile is rmw_fastrtps's LOCALHOST setup (UDPv4 on 127.0.0.1 only, unicast discovery
to 127.0.0.1, no multicast) without its shared-memory transport, which blocks a writer for
seconds once a reader's process has died (see the profile). Traffic stays on the machine
either way; the profile enforces it with an interface whitelist. Other ranges keep
rmw_fastrtps's transports and take ``fastdds_loop.xml`` (heartbeat only).

A profiles file the user has named is left in force (their transports, their QoS, their
range), and so is any other RMW; the outbox then keeps its acknowledgement batches fixed
and warns when acknowledgements are slow.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROFILE_FILE = os.path.join(_PACKAGE, 'fastdds_loop.xml')
LOCALHOST_PROFILE_FILE = os.path.join(_PACKAGE, 'fastdds_loop_localhost.xml')
OUR_PROFILES = (PROFILE_FILE, LOCALHOST_PROFILE_FILE)
RANGE_VAR = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
#: Fast DDS 2.x reads the first, 3.x the second; either set by the user wins
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def _rmw(environ: MutableMapping[str, str]) -> str:
    return environ.get('RMW_IMPLEMENTATION') or 'rmw_fastrtps_cpp'   # Jazzy's default


def use_loop_profile(environ: MutableMapping[str, str] = os.environ) -> str:
    """Point Fast DDS at a sea_vsic profile unless the user chose a profile or another
    RMW; with the LOCALHOST range, the loopback profile and the SYSTEM_DEFAULT range.
    Returns what is in force, one line for a startup log."""
    rmw = _rmw(environ)
    if not rmw.startswith('rmw_fastrtps'):
        return f'{rmw}: no Fast DDS profile (acknowledgement timing is the RMW default)'
    for var in PROFILE_VARS:
        if environ.get(var) and environ[var] not in OUR_PROFILES:
            return f'Fast DDS profiles of the user ({var}={environ[var]})'
    # a child of a sea_vsic process inherits the loopback profile and SYSTEM_DEFAULT; one
    # started by Bringup gets LOCALHOST again and is set up afresh
    loopback = environ.get(RANGE_VAR) == 'LOCALHOST' or (
        environ.get(RANGE_VAR) == 'SYSTEM_DEFAULT' and
        environ.get(PROFILE_VARS[0]) == LOCALHOST_PROFILE_FILE)
    if loopback:
        environ[PROFILE_VARS[0]] = LOCALHOST_PROFILE_FILE
        environ[RANGE_VAR] = 'SYSTEM_DEFAULT'
        return (f'Fast DDS profile {LOCALHOST_PROFILE_FILE} (LOCALHOST: UDPv4 on 127.0.0.1 '
                'only, no shared memory; writer heartbeat 10 ms)')
    environ[PROFILE_VARS[0]] = PROFILE_FILE
    return f'Fast DDS profile {PROFILE_FILE} (writer heartbeat 10 ms)'


def loop_profile_in_force(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Whether this process runs Fast DDS with the sea_vsic profile (after
    :func:`use_loop_profile`): writer heartbeats every 10 ms."""
    return _rmw(environ).startswith('rmw_fastrtps') and \
        environ.get(PROFILE_VARS[0]) in OUR_PROFILES


def discovery_is_loopback(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Whether this process discovers only the participants of its own host (and
    network namespace): the LOCALHOST range, or the loopback profile that
    :func:`use_loop_profile` put in its place; not with ``ROS_STATIC_PEERS`` (peers of
    other hosts) nor with a profiles file of the user (their transports)."""
    if environ.get('ROS_STATIC_PEERS', '').strip():
        return False
    fastrtps = _rmw(environ).startswith('rmw_fastrtps')
    if fastrtps and any(environ.get(v) and environ[v] not in OUR_PROFILES
                        for v in PROFILE_VARS):
        return False
    if environ.get(RANGE_VAR) == 'LOCALHOST':
        return True
    return fastrtps and environ.get(RANGE_VAR) == 'SYSTEM_DEFAULT' and \
        environ.get(PROFILE_VARS[0]) == LOCALHOST_PROFILE_FILE
