"""What the callers of the bag writer need without loading rosbags: the storage names,
the error, and where a bag's counts file lies.

rosbags builds its type stores at import (~0.3-0.7 s); a process that only starts or
checks a recording (the composed suite, whose writer is a process of its own) imports
this, and ``runtime.bag_writer`` only where bags are written.
"""

from __future__ import annotations

from pathlib import Path

#: rosbag2 storage plugins a bag can be written with
STORAGE_NAMES = ('mcap', 'sqlite3')


class BagError(RuntimeError):
    pass


def bag_counts_path(path: str | Path) -> Path:
    """``<bag>.counts.json`` beside the bag directory."""
    path = Path(path)
    return path.parent / f'{path.name}.counts.json'
