"""The two ways an experiment stops early (raised by the probe, the suite and the
operator's steps; the console scripts report them)."""


class ExperimentSkipped(RuntimeError):
    """A step only a person can do was not done (no operator): stopped before anything
    moved."""


class ExperimentAborted(RuntimeError):
    """A node disappeared or stopped answering; the plant was put in its safe state."""
