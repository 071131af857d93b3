"""A node started by ``Bringup`` ends when the process that started it is gone.

An experiment or a test that dies without its ``finally`` (SIGKILL, a test timeout that
ends the pytest worker) leaves its suite behind, and a lockstep suite with nobody to stop
it steps at full speed for ever: one core of a 2-core machine gone, and every later test
slowed. ``Bringup`` names itself in ``PARENT_PID_VAR``; the node, when that process is
its parent, watches for it to go (its parent then changes: the orphan is adopted) and
sends itself SIGTERM, the orderly stop of a terminal's Ctrl-C (the plant's safe state,
the bag closed). A node started any other way (``ros2 launch``, ``ros2 run``, a shell)
does not watch: its parent is not the one named.
"""

from __future__ import annotations

import os
import signal
import threading
import time

#: the environment variable ``Bringup`` sets to its own process id
PARENT_PID_VAR = 'SEA_VSIC_PARENT_PID'
#: how often the parent is looked at [s]
POLL_S = 0.25


def watch_launcher(environ=os.environ) -> bool:
    """Start the watch if this process's parent is the one ``PARENT_PID_VAR`` names;
    True if it started."""
    named = environ.get(PARENT_PID_VAR, '')
    if not named.isdigit() or int(named) != os.getppid():
        return False
    parent = int(named)

    def watch():
        while os.getppid() == parent:
            time.sleep(POLL_S)
        os.kill(os.getpid(), signal.SIGTERM)
    threading.Thread(target=watch, name='launcher-watch', daemon=True).start()
    return True
