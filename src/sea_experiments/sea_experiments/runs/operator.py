"""The steps only a person can do on hardware (coupling an external motion source, a
human impact, enabling a drive): prompted on a terminal, confirmed by a scripted
operator (``SEA_VSIC_OPERATOR=confirm``), or skipped with a message."""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING

from .errors import ExperimentSkipped

if TYPE_CHECKING:
    from .suite import Suite


def hardware_step(message: str, interactive: bool | None = None) -> bool:
    """A step only a person can do. Prompt on a terminal; otherwise skip with a message.
    Returns True if the operator confirmed. ``SEA_VSIC_OPERATOR=confirm`` in the
    environment confirms every step with a log line (a scripted operator: tests that
    stand a simulator in for the hardware)."""
    if os.environ.get('SEA_VSIC_OPERATOR') == 'confirm':   # a scripted operator (tests)
        print(f'[hardware step confirmed by SEA_VSIC_OPERATOR] {message}', flush=True)
        return True
    interactive = sys.stdin.isatty() if interactive is None else interactive
    if not interactive:
        print(f'[hardware step skipped, no operator] {message}', flush=True)
        return False
    input(f'[hardware step] {message} -- press Enter when done ')
    return True


def operator_step(message: str, skipped: str) -> None:
    """``hardware_step`` that stops the experiment when nobody confirms it:
    ``ExperimentSkipped(skipped)``."""
    if not hardware_step(message):
        raise ExperimentSkipped(skipped)


def enable_drive(suite: 'Suite', commanding: str) -> None:
    """A real drive is enabled only on request: the operator confirms, then plant/enable.
    ``commanding`` says who starts commanding what, e.g. 'controller ... torque'."""
    operator_step(f'enable the drive: the {commanding}',
                  'the drive was not enabled by an operator; nothing was moved')
    suite.probe.enable(True)
