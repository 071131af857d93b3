"""The experiment's probe against the composed suite: no reader on the loop topics.

A Python DDS reader of ``plant/state`` paces a lockstep loop (the composed suite's
publisher waits for its readers' acknowledgements, so that none loses a sample): the
loop then runs at the reader's speed, ~1,000 steps/s, not the suite's. ``BagProbe`` is
a ``SuiteProbe`` that reads none of them; its data come from the suite's own in-process
bag (``sea_vsic_ros.nodes.loop_recorder``), in segments:

* the suite records from sample 0 into ``<bag>`` (``record.path`` at start-up);
* ``arrays(t0, t1)`` closes the open segment (``record/stop``), reads it back, opens
  the next one (``record.path`` = ``<bag>_<n>``, ``record/start``) and answers from
  every segment read so far; the few cycles between two segments are in neither;
  ``arrays(t0, t1, final=True)``: no next segment (no more data will be asked);
* a segment is read in bulk (``read_loop_bag``: the contract's fixed layout decoded at
  once with numpy, anything else by the per-message parser), the same data either way;
* ``sim_time()`` is the plant's newest stamp, asked from ``plant/start`` (which answers
  a running plant with ``stamp_ns=``), at most every ``POLL_S``.

Everything else (SetParameters, ``plant/impact``, ``plant/estop``, ``plant/enable``) is
``SuiteProbe``'s: what is measured is still the running suite through its ROS interface.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader
from std_srvs.srv import Trigger

from sea_vsic_ros.nodes import contract as c

from ..bag import TYPESTORE, bag_counts_path
from .errors import ExperimentAborted
from .probe import SuiteProbe, param_msg

#: the shortest interval between two sim-time questions (wall s)
POLL_S = 0.05


def _stamp_of(message: str) -> int | None:
    m = re.search(r'stamp_ns=(\d+)', message)
    return int(m.group(1)) if m else None


class BagProbe(SuiteProbe):
    """A SuiteProbe whose loop data come from the composed suite's bag segments."""

    def __init__(self, bag_path: Path, namespace: str = '/sea', name: str = 'experiment',
                 domain_id: int | None = None):
        super().__init__(namespace, name, domain_id, loop_topics=False)
        self.bag_path = Path(bag_path)
        self.segments: list[Path] = []      # closed and read
        self.open_segment: Path | None = self.bag_path
        self.summaries: list[dict] = []
        self._asked = 0.0
        for name_ in (c.RECORD_START_SERVICE, c.RECORD_STOP_SERVICE):
            self.probe.client(Trigger, f'{self.ns}/{name_}')

    # -- sim time -------------------------------------------------------------------------
    def sim_time(self) -> float:
        now = time.monotonic()
        if now - self._asked >= POLL_S:
            self._asked = now
            try:
                res = self.probe.trigger(c.START_SERVICE, 2.0, resend_after=0.5)
            except ExperimentAborted:
                # no answer: the stall watch (runs.suite.Suite.check) tells a dead or
                # stalled suite from a slow answer; the last stamp stands meanwhile
                with self.lock:
                    return self.latest_stamp_ns * 1e-9
            stamp = _stamp_of(res.message)
            if stamp is not None:
                with self.lock:
                    self.last_rx = time.monotonic()
                    if stamp > self.latest_stamp_ns:
                        self.latest_stamp_ns = stamp
                        self.last_advance = self.last_rx
        with self.lock:
            return self.latest_stamp_ns * 1e-9

    # -- data -------------------------------------------------------------------------------
    def _record(self, service: str) -> str:
        res = self.probe.trigger(service, 60.0)
        if not res.success:
            raise ExperimentAborted(f'{service} refused: {res.message}')
        return res.message

    def close_segment(self) -> None:
        """record/stop, and read the closed segment into the stamp-indexed data."""
        path = self.stop_segment()
        if path is not None:
            self.read_segment(path)

    def stop_segment(self) -> Path | None:
        """record/stop; the closed segment's path (None: none was open). The suite answers
        once the bag is complete on disk (metadata and counts file), so from then on
        nothing the suite does changes it: ``read_segment`` may run beside its close."""
        if self.open_segment is None:
            return None
        path, self.open_segment = self.open_segment, None
        self._record(c.RECORD_STOP_SERVICE)
        return path

    def open_next_segment(self) -> Path:
        path = self.bag_path.with_name(f'{self.bag_path.name}_{len(self.segments)}')
        res = self.probe.set_parameters_raw('plant_sim', [param_msg('record.path', str(path))])
        if not res[0].successful:
            raise ExperimentAborted(f'record.path {path}: {res[0].reason}')
        self._record(c.RECORD_START_SERVICE)
        self.open_segment = path
        return path

    def read_segment(self, path: Path) -> None:
        """A closed segment (``stop_segment``) into the stamp-indexed data."""
        state, reference = read_loop_bag(path, self.ns)
        with self.lock:
            self.state.update(state)
            self.reference.update(reference)
        self.segments.append(path)
        self.summaries.append(json.loads(bag_counts_path(path).read_text()))

    def arrays(self, t0: float = -np.inf, t1: float = np.inf,
               final: bool = False) -> dict[str, np.ndarray]:
        """The data up to now (closes the open segment and opens the next). ``final``: no
        more data will be asked, so no next segment is opened (the suite records nothing
        more; its first bag stays complete from sample 0 up to this read)."""
        self.close_segment()
        if not final:
            self.open_next_segment()
        return super().arrays(t0, t1)


def read_loop_bag(path: Path, namespace: str = '/sea') -> tuple[dict, dict]:
    """The loop data of a suite's bag: ({stamp_ns: (th_m, th_e, w_m, w_e, tau_m, tau_s)}
    of plant/state, {stamp_ns: tau_d} of reference/torque), in bag order (a repeated
    stamp keeps its last record)."""
    ns = namespace.rstrip('/')
    state_t, ref_t = f'{ns}/{c.STATE_TOPIC}', f'{ns}/{c.REFERENCE_TOPIC}'
    states, refs, msgtype = [], [], None
    with Reader(path) as reader:
        conns = [x for x in reader.connections if x.topic in (state_t, ref_t)]
        for conn, _, raw in reader.messages(connections=conns):
            if conn.topic == state_t:
                states.append(raw)
                msgtype = conn.msgtype
            else:
                refs.append(raw)
    state = _decode(states, c.STATE_NAMES, 2, 2, 2, lambda raw: _state_of(raw, msgtype))
    reference = _decode(refs, (c.END_EFFECTOR,), 0, 0, 1, _reference_of)
    return (dict(kv for kv in state if kv is not None),
            {k: v[0] for k, v in (kv for kv in reference if kv is not None)})


def _decode(records: list[bytes], names, n_pos, n_vel, n_eff, one) -> list:
    """[(stamp_ns, values) or None] per record, in order: the records of the contract's
    fixed layout decoded at once (``contract.unpack_jointstate_bulk``: a 25 s bag is
    ~50,000 records, ~0.2 s one by one), every other one and any non-finite one by
    ``one(raw)``, the per-message parser, so that both give the same data."""
    rows, stamp, values = c.unpack_jointstate_bulk(records, names, n_pos, n_vel, n_eff)
    finite = np.isfinite(values).all(axis=1)
    if len(rows) == len(records) and finite.all():      # the normal bag: every record
        return list(zip(stamp.tolist(), map(tuple, values.tolist())))
    out: list = [None] * len(records)
    for i, k, v in zip(rows[finite].tolist(), stamp[finite].tolist(),
                       values[finite].tolist()):
        out[i] = (k, tuple(v))
    done = np.zeros(len(records), bool)
    done[rows[finite]] = True
    for i in np.flatnonzero(~done).tolist():
        out[i] = one(records[i])
    return out


def _state_of(raw: bytes, msgtype: str):
    """(stamp_ns, (th_m, th_e, w_m, w_e, tau_m, tau_s)) of one plant/state record, or None.
    A state the contract refuses (non-finite) is kept as it came: the bag is the record
    of what the plant did."""
    s, _ = c.parse_state_cdr(raw)
    if s is not None:
        return s.stamp_ns, (s.th_m, s.th_e, s.w_m, s.w_e, s.tau_m, s.tau_s)
    m = TYPESTORE.deserialize_cdr(raw, msgtype)
    if len(m.position) == 2 and len(m.effort) == 2:
        k = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        return k, (m.position[0], m.position[1],
                   *(list(m.velocity) + [np.nan, np.nan])[:2], m.effort[0], m.effort[1])
    return None


def _reference_of(raw: bytes):
    """(stamp_ns, (tau_d,)) of one reference/torque record, or None (refused)."""
    r, _ = c.parse_reference_cdr(raw)
    return None if r is None else (r[0], (r[1],))
