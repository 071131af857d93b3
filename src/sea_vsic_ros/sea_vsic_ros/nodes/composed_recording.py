"""Recording control of the composed suite: the ``record.*`` parameters and the
``record/start`` / ``record/stop`` services (std_srvs/Trigger, in the suite's namespace,
on the plant node) around one ``nodes.loop_recorder.LoopRecorder`` at a time.

* ``record.path`` non-empty at start-up: the recording starts before sample 0 (the
  first record of the cycle is in the bag);
* ``record/start``: starts a recording into ``record.path`` as the parameter stands now
  (``ros2 param set /sea/plant_sim record.path runs/b2`` first), ``record.storage``
  mcap or sqlite3; refused while one runs, or when the path is empty or exists. The
  answer names the path and the stamp it starts from (``stamp_ns=``: the first record
  in the bag is that state's or a later one);
* ``record/stop``: closes the bag (queue drained, metadata, counts file) and answers
  with its counts (JSON) and ``stamp_ns=`` of its last record;
* the suite stopping (Ctrl-C, max_steps) closes a running recording the same way.

The simulated pedal's suite has it (plant_sim declares ``record.*``); the EtherCAT
suite (``sea_suite --plant ethercat``) not yet: record it with ``bag_recorder``.

``record_*`` keys in the plant's diagnostics: the path, records written and dropped.
"""

from __future__ import annotations

import json
import threading
import time

from std_srvs.srv import Trigger

from .contract import RECORD_START_SERVICE as START_SERVICE
from .contract import RECORD_STOP_SERVICE as STOP_SERVICE
from .loop_recorder import LoopRecorder, WriterProcess
from ..runtime.bag_format import BagError


class SuiteRecording:
    """The composed suite's recorder slot (``suite.recording``)."""

    def __init__(self, suite, monitor_topic: str | None = None):
        self.suite = suite
        self.plant = suite.plant
        self.monitor_topic = monitor_topic
        self.recorder: LoopRecorder | None = None
        self.writer: WriterProcess | None = None
        self.last_summary: dict | None = None
        self._lock = threading.Lock()            # start/stop from services and stop()
        if not self.plant.has_parameter('record.path'):
            return       # a plant without the record.* parameters (the EtherCAT bridge)
        self.plant.create_service(Trigger, START_SERVICE, self._on_start)
        self.plant.create_service(Trigger, STOP_SERVICE, self._on_stop)
        path = self.plant.get_parameter('record.path').value
        if path:
            self.start(path)                     # a bad path is a start-up error

    def start(self, path: str) -> LoopRecorder:
        p = self.plant
        get = lambda n: p.get_parameter(n).value          # noqa: E731 - as set now
        if self.writer is None:
            # one per suite, started at the first recording: a later record/start only
            # opens a bag in it
            self.writer = WriterProcess()
        rec = LoopRecorder(path, get('record.storage'), p.get_namespace(),
                           p.command_mode, lockstep=self.suite.mode == 'lockstep',
                           capacity=int(get('record.queue_size')),
                           qos_depth=int(get('qos_depth')), monitor_topic=self.monitor_topic,
                           writer=self.writer)
        self.recorder = rec
        p.get_logger().info(f'recording in-process to {rec.path} ({rec.storage})')
        return rec

    def stop(self) -> dict | None:
        """Detach the recorder from the cycle, let the cycle's record in flight land,
        close the bag."""
        rec, self.recorder = self.recorder, None
        if rec is None:
            return None
        time.sleep(max(0.002, 2 * self.suite.period_ns * 1e-9))
        self.last_summary = rec.close()
        self.plant.get_logger().info(
            f'recording closed: {rec.path}: {self.last_summary["written"]} messages written, '
            f'{self.last_summary["dropped_queue_full"]} dropped (queue full)')
        return self.last_summary

    def close(self) -> dict | None:
        """The suite stops: close a running recording (services may race with it)."""
        with self._lock:
            try:
                return self.stop()
            finally:
                if self.writer is not None:
                    self.writer.stop()

    # -- the cycle thread -------------------------------------------------------------
    def record(self, cycle_record):
        rec = self.recorder
        if rec is not None:
            rec.record(cycle_record)

    def record_monitor(self, msg):
        rec = self.recorder
        if rec is not None:
            rec.record_monitor(msg)

    # -- services -----------------------------------------------------------------------
    def _on_start(self, req, res):
        with self._lock:
            path = self.plant.get_parameter('record.path').value
            if self.recorder is not None:
                res.success = False
                res.message = f'already recording to {self.recorder.path}; record/stop first'
            elif not path:
                res.success = False
                res.message = 'record.path is empty: set it to a new bag directory first'
            else:
                try:
                    rec = self.start(path)
                except (BagError, OSError) as exc:
                    res.success, res.message = False, f'cannot record to {path}: {exc}'
                else:
                    res.success = True
                    res.message = (f'recording to {rec.path} ({rec.storage}); '
                                   f'stamp_ns={self.plant._newest_stamp_ns()}')
        return res

    def _on_stop(self, req, res):
        with self._lock:
            if self.recorder is None:
                res.success, res.message = False, 'not recording'
                return res
            try:
                s = self.stop()
            except Exception as exc:  # noqa: BLE001 - the answer says what failed
                res.success, res.message = False, f'closing the bag failed: {exc!r}'
                return res
        res.success = s['error'] is None
        res.message = f'closed {s["path"]}; stamp_ns={s["last_stamp_ns"] or 0}; ' \
                      f'counts {json.dumps(s)}'
        return res

    def report(self) -> dict:
        rec = self.recorder
        if rec is None:
            s = self.last_summary
            return {} if s is None else {
                'record_path': f'{s["path"]} (closed)', 'record_written': s['written'],
                'record_dropped': s['dropped_queue_full']}
        return {'record_path': str(rec.path), 'record_sent': rec.sent,
                'record_dropped': rec.dropped, 'record_queued': rec.pending()}
