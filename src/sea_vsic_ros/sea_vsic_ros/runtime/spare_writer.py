"""The composed suite's bag writer process, started before the suite's own imports.

A composed suite that records from sample 0 (``record.path`` set at start-up) waits at
its first recording for its writer process (``nodes.loop_recorder``) to start Python
and import rclpy's serialisation and rosbags: ~0.8 s, after the suite's own ~0.6 s of
imports and its nodes' creation. Started by the executable's entry point
(``entry.sea_suite``) before those imports, the writer starts on the other core at the
same time, and the suite's first ``record`` finds it ready.

``start_if_recording(argv)`` reads ``record.path`` as the command line gives it (``-p
record.path:=X`` and the ``--params-file`` sections for every node or the plant); a
wrong guess costs nothing: an unused spare ends when the suite's process does (its
stdin closes), and without a spare the suite starts its writer itself.

ROS-free, and light: the standard library, and ``params_yaml`` for a params file.
"""

from __future__ import annotations

import subprocess
import sys

#: the writer process's module (``python -m``)
WRITER_MODULE = 'sea_vsic_ros.nodes.loop_recorder'

_spare: subprocess.Popen | None = None


def spawn() -> subprocess.Popen:
    """A new writer process, frames on its stdin, answers on its stdout."""
    # start_new_session: a Ctrl-C of the suite's process group does not reach it; it
    # closes its bag when its pipe closes
    return subprocess.Popen([sys.executable, '-m', WRITER_MODULE], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def take() -> subprocess.Popen | None:
    """The spare writer, if one was started and is still running (once)."""
    global _spare
    proc, _spare = _spare, None
    return proc if proc is not None and proc.poll() is None else None


def start_if_recording(argv) -> bool:
    """Start the spare writer when ``argv`` sets a non-empty ``record.path``."""
    global _spare
    if _spare is None and records_from_start(argv):
        _spare = spawn()
    return _spare is not None


def records_from_start(argv) -> bool:
    """Whether the node arguments set a non-empty ``record.path`` for the plant."""
    args = list(argv)
    if '--ros-args' not in args:
        return False
    path = None
    i = args.index('--ros-args') + 1
    while i < len(args):
        a = args[i]
        if a in ('-p', '--param') and i + 1 < len(args):
            name, _, value = args[i + 1].partition(':=')
            if name.rsplit(':', 1)[-1] == 'record.path':
                path = value.strip().strip('\'"')
            i += 2
        elif a == '--params-file' and i + 1 < len(args):
            path = _path_in_file(args[i + 1], path)
            i += 2
        else:
            i += 1
    return bool(path)


def _path_in_file(file: str, path: str | None) -> str | None:
    """``record.path`` after reading one params file (later files win, as in rcl); a
    file the suite will refuse anyway leaves the guess as it was."""
    from ..param_schema import ConfigError  # lazy: only a command line with a params file
    from ..params_yaml import load_params_yaml  # lazy: reads it (PyYAML)
    try:
        value = load_params_yaml(file, 'plant_sim').get('record.path', path)
    except ConfigError:
        return path
    return value if isinstance(value, str) else path
