"""Start-up errors of the executables: one line on stderr (cause and fix), exit code 2.

A user who starts a node with a wrong port, a bad params file or without the needed
privilege made a mistake, and a Python traceback hides the one sentence that says what
to change. ``StartupError`` carries that sentence (the cause and the fix); ``classify``
maps the few library exceptions that are start-up errors by nature (rclpy's refusal of
a params file or of a parameter value, this package's parameter validation and slave
config errors) onto it. Everything else is a bug and keeps its traceback.

ROS-free at import (rclpy is imported only inside ``classify``), so ROS-free modules
(the EtherCAT port check) can raise ``StartupError`` too.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager

EXIT_CODE = 2   # as argparse: the command line / configuration is wrong


class StartupError(Exception):
    """A start-up failure that the user fixes: ``cause`` and ``fix`` are one sentence
    each (no newline)."""

    def __init__(self, cause: str, fix: str):
        super().__init__(cause, fix)
        self.cause = ' '.join(str(cause).split())   # one line, whatever the source said
        self.fix = ' '.join(str(fix).split())

    def __str__(self) -> str:
        return f'{self.cause}; fix: {self.fix}'


PARAM_FIX = ('correct the value in the params file or the -p override '
             '(<executable> --help lists each parameter with its range)')


def classify(exc: BaseException) -> StartupError | None:
    """The StartupError that ``exc`` is, or None when it is a bug (keep the traceback)."""
    if isinstance(exc, StartupError):
        return exc
    from .nodes.params import RejectedChange
    if isinstance(exc, RejectedChange):
        return StartupError(f'parameters refused: {exc}', PARAM_FIX)
    from .config import ConfigError
    if isinstance(exc, ConfigError) and str(exc).startswith('params file or override refused: '):
        # config.check_params_files (an unknown or renamed key, a key given twice) and
        # the node's own check of its overrides (-p typos)
        return StartupError(str(exc), 'correct the params file as the message says '
                            '(<executable> --help lists every parameter)')
    from .ethercat.slave_config import SlaveConfigError
    if isinstance(exc, SlaveConfigError):
        return StartupError(f'bad EtherCAT slave config: {exc}',
                            'correct the file named by ethercat.slave_config '
                            '(format: docs/ethercat.md)')
    try:
        from rclpy.exceptions import (InvalidParameterTypeException,
                                      InvalidParameterValueException,
                                      ParameterAlreadyDeclaredException)
        from rclpy._rclpy_pybind11 import RCLError
    except ImportError:  # pragma: no cover - ROS-free use
        return None
    if isinstance(exc, (InvalidParameterValueException, InvalidParameterTypeException)):
        return StartupError(f'parameter refused: {exc}', PARAM_FIX)
    if isinstance(exc, ParameterAlreadyDeclaredException):
        return None
    if isinstance(exc, RCLError) and 'params file' in str(exc):
        return StartupError(f'cannot read the params file: {exc}',
                            'give --params-file an existing, valid ROS 2 parameter YAML file')
    return None


def prog_name() -> str:
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'sea_vsic'
    return name[:-3] if name.endswith('.py') else name   # python -m gives the file


@contextmanager
def exit_on_startup_error(prog: str | None = None):
    """Around an executable's start-up: a StartupError (or an exception ``classify``
    recognises) prints ``<prog>: error: <cause>; fix: <fix>`` and exits with code 2."""
    try:
        yield
    except BaseException as exc:  # noqa: BLE001 - re-raised unless it is a start-up error
        err = classify(exc) if isinstance(exc, Exception) else None
        if err is None:
            raise
        print(f'{prog or prog_name()}: error: {err}', file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CODE) from None
