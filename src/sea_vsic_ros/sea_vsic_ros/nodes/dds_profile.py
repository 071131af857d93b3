"""The Fast DDS profile of the sea_vsic processes (``sea_vsic_ros/fastdds_loop.xml``).

Every node executable calls :func:`use_loop_profile` before ``rclpy.init``: Fast DDS reads
``FASTRTPS_DEFAULT_PROFILES_FILE`` when the process creates its first participant. The
profile shortens a reliable writer's heartbeat period from 3 s to 10 ms, so that readers
acknowledge within milliseconds; the composed lockstep loop waits for those
acknowledgements (``composed.Outbox``). A profiles file the user has named is left in
force (their transports, their QoS), and so is any other RMW; the outbox then keeps its
acknowledgement batches fixed and warns when acknowledgements are slow.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

PROFILE_FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            'fastdds_loop.xml')
#: Fast DDS 2.x reads the first, 3.x the second; either set by the user wins
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def _rmw(environ: MutableMapping[str, str]) -> str:
    return environ.get('RMW_IMPLEMENTATION') or 'rmw_fastrtps_cpp'   # Jazzy's default


def use_loop_profile(environ: MutableMapping[str, str] = os.environ) -> str:
    """Point Fast DDS at the sea_vsic profile unless the user chose a profile or another
    RMW. Returns what is in force, one line for a startup log."""
    rmw = _rmw(environ)
    if not rmw.startswith('rmw_fastrtps'):
        return f'{rmw}: no Fast DDS profile (acknowledgement timing is the RMW default)'
    ours = f'Fast DDS profile {PROFILE_FILE} (writer heartbeat 10 ms)'
    for var in PROFILE_VARS:
        if environ.get(var):
            if environ[var] == PROFILE_FILE:        # set by a parent sea_vsic process
                return ours
            return f'Fast DDS profiles of the user ({var}={environ[var]})'
    environ[PROFILE_VARS[0]] = PROFILE_FILE
    return ours


def loop_profile_in_force(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Whether this process runs Fast DDS with the sea_vsic profile (after
    :func:`use_loop_profile`): writer heartbeats every 10 ms."""
    return _rmw(environ).startswith('rmw_fastrtps') and \
        environ.get(PROFILE_VARS[0]) == PROFILE_FILE
