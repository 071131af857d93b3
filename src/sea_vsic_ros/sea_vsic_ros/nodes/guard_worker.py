"""The old name of ``runtime.guard_worker``, for the two modules that still import the
worker from here: the composed suite (``composed.py``) and ``run_node``
(``timing.py``). Once they import ``runtime.guard_worker``, this file goes."""

from ..runtime.guard_worker import prestart, shutdown  # noqa: F401
