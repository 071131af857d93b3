"""One run of the node suite: plant_sim + vsic_controller + reference_generator
(``sea_vsic_ros.bringup``), the recorder and the probe, with the start gate (a lockstep
plant starts only once every recorded topic is matched from both ends) and the watchdog
that aborts the experiment when a node disappears or the state stream stalls, leaving
the plant in its safe state (estop) and the partial bag closed (SIGINT to the recorder).

Layouts: composed (default; ``SEA_VSIC_LAYOUT=separate`` for three processes). The
composed suite records its own bag in-process from sample 0 (``record.path``) and the
probe is a ``runs.bag_probe.BagProbe``: no reader on the loop topics, so nothing paces
the lockstep loop, and the experiment's data come from the bag. Three processes: the
``bag_recorder`` process and a probe that reads plant/state and reference/torque.

The session key (message authentication, ``sea_vsic_ros.nodes.trust``): the file named by
``SEA_VSIC_KEY_FILE`` when set; else a suite that starts its own plant gets a new key
per run (``Bringup``), and one beside an external plant (the pedal, or a simulator
somebody started) signs with the key such a plant finds by default,
``$ROS_HOME/sea_vsic/session.key``: an experiment whose key differs from the plant's
would have every command refused.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from sea_vsic_ros.bringup import Bringup
from sea_vsic_ros.nodes.trust import default_key_file
from sea_vsic_ros.params_yaml import load_params_yaml
from sea_vsic_ros.runtime.bag_format import bag_counts_path

from .errors import ExperimentAborted
from .params_file import SIM_SUITE

if TYPE_CHECKING:
    from .probe import SuiteProbe
    from .recorder import Recorder

#: the environment variable naming the session key an experiment signs with
KEY_FILE_VAR = 'SEA_VSIC_KEY_FILE'


def session_key_file(env: Mapping[str, str], external_plant: bool) -> str | None:
    """The key file an experiment's nodes use (module docstring); None: a new one.
    ExperimentAborted if the key an external plant needs is not there."""
    path = env.get(KEY_FILE_VAR, '').strip()
    if not path and not external_plant:
        return None
    path = os.path.abspath(os.path.expanduser(path or default_key_file(env)))
    if not os.path.isfile(path):
        how = (f'{KEY_FILE_VAR}={path}' if env.get(KEY_FILE_VAR, '').strip() else
               f'{path} (the default key of a plant started by hand or by launch)')
        raise ExperimentAborted(
            f'no session key at {how}: set {KEY_FILE_VAR} to the key file the plant was '
            'started with (trust.key_file; the copy on this host, mode 0600)')
    return path


#: how long a closing suite waits for its bag writer to finish the last bag [s]
BAG_CLOSE_TIMEOUT_S = 30.0


class Suite:
    """plant_sim + vsic_controller + reference_generator (+ recorder) for one run."""

    def __init__(self, params_file: Path, log_dir: Path, env: Mapping[str, str], *,
                 bag_path: Path | None = None, namespace: str = '/sea',
                 stall_timeout: float = 15.0, start_timeout: float = 120.0, nodes=None,
                 layout: str | None = None, storage: str = 'mcap'):
        self.env = dict(env)
        self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        nodes = SIM_SUITE if nodes is None else nodes
        # composed (default): the three nodes in one process (sea_suite);
        # SEA_VSIC_LAYOUT=separate runs every experiment on three processes (an external
        # plant always runs separate)
        layout = layout or self.env.get('SEA_VSIC_LAYOUT', 'composed')
        if sorted(nodes) != sorted(SIM_SUITE):
            layout = 'separate'
        self.composed = layout == 'composed'
        # the start gate: a lockstep plant waits for plant/start, which start() calls once
        # the recorder and the probe have matched every publisher (complete bags)
        self.gated = 'plant_sim' in nodes and load_params_yaml(
            params_file, 'plant_sim').get('loop.mode', 'lockstep') == 'lockstep'
        plant = {'lockstep.autostart': False} if self.gated else {}
        if self.composed:
            # its own bag (the data of the experiment even when no bag is asked for),
            # and no DDS reader of plant/state to wait for: controller and generator
            # are called directly
            bag_path = Path(bag_path if bag_path is not None else Path(log_dir) / 'bag')
            plant.update({'record.path': str(bag_path.absolute()),
                          'record.storage': storage, 'lockstep.wait_subscribers': 2})
        overrides = {'plant_sim': plant} if plant else None
        key_file = session_key_file(self.env, 'plant_sim' not in nodes)
        self.bringup = Bringup([str(params_file)], namespace=namespace, env=self.env,
                               log_dir=str(log_dir), nodes=nodes, overrides=overrides,
                               layout=layout, key_file=key_file)
        self.bag_path = bag_path
        self.storage = storage
        self.namespace = namespace
        self.stall_timeout = stall_timeout
        self.start_timeout = start_timeout
        self.recorder: Recorder | None = None
        self.probe: SuiteProbe | None = None     # composed: a BagProbe
        self.bag_summary: dict | None = None
        self.aborted: str | None = None

    def start(self, timeout: float = 90.0) -> 'Suite':
        domain = int(self.env['ROS_DOMAIN_ID'])
        # lazy: the probes and the bag reader (rclpy nodes, rosbags, ~0.2-0.4 s of imports)
        # load once the composed suite's process is starting, beside its own start-up
        if self.composed:
            # the suite's process first, so that its start-up (~1 s of imports) overlaps
            # the probe's: the composed suite records in-process from its sample 0, and a
            # lockstep plant waits for plant/start (the gate), so nothing can be missed.
            # Three processes: the probe and the recorder first, their readers then match
            # the publishers as they appear.
            self.bringup.start()
        try:
            if self.composed:      # the composed suite reads no loop topic: no key needed
                from .bag_probe import BagProbe     # lazy: see above
                self.probe = BagProbe(self.bag_path, self.namespace, domain_id=domain)
            else:
                from .probe import SuiteProbe       # lazy: see above
                self.probe = SuiteProbe(self.namespace, domain_id=domain,
                                        key_file=self.bringup.key_file)
            if 'vsic_controller' not in self.bringup.nodes:
                self.probe.command_publisher()      # the experiment is the plant's controller
            if self.bag_path is not None and not self.composed:
                from .recorder import Recorder      # lazy: see above
                self.recorder = Recorder(self.bag_path, self.env, self.namespace,
                                         self.storage)
            if not self.composed:
                self.bringup.start()
            self.bringup.wait_connected(timeout)
            if 'plant_sim' not in self.bringup.nodes and not self.composed:
                self.wait_for_external_plant(timeout)
            if self.gated:
                self.open_start_gate(timeout)
        except Exception as exc:
            self.abort(f'bring-up failed: {exc}')
            raise ExperimentAborted(f'bring-up failed: {exc}') from exc
        return self

    def wait_for_external_plant(self, timeout: float):
        """A plant this experiment did not start (the pedal, or a simulator somebody
        started): until its plant/state is matched by the probe and its plant/enable
        service answers discovery, so that the operator's first step (enabling the drive)
        does not race the plant's discovery on a busy machine."""
        # lazy: the ROS interfaces load only when an experiment runs beside a plant
        from std_srvs.srv import SetBool
        from sea_vsic_ros.nodes import contract as c
        enable = self.probe.probe.client(SetBool, f'{self.probe.ns}/{c.ENABLE_SERVICE}')
        state = self.probe.subs[c.STATE_TOPIC]
        end = time.monotonic() + timeout
        while state.get_publisher_count() < 1 or not enable.service_is_ready():
            if time.monotonic() > end:
                raise ExperimentAborted(
                    f'no plant in {self.probe.ns} after {timeout:g} s (plant/state matched: '
                    f'{state.get_publisher_count() >= 1}, plant/enable available: '
                    f'{enable.service_is_ready()}): start the pedal bridge or the simulator')
            time.sleep(0.05)

    #: loop topic -> the node that publishes it (the experiment itself when absent)
    WRITERS = {'plant/state': 'plant_sim', 'reference/torque': 'reference_generator',
               'controller/command': 'vsic_controller'}

    def gate_missing(self) -> str | None:
        """What the start gate still waits for, or None. DDS matches each writer/reader
        pair from both ends separately, and a reliable writer sends only to the readers
        it has matched itself: so every loop topic's publishers must be matched by the
        recorder's and the probe's readers (reader side), and every publishing node must
        count all the topic's subscriptions as matched (writer side, its
        ``output_subscribers`` in diagnostics)."""
        if self.composed:
            return None        # no reader of the loop topics: the bag is in-process
        ns = self.namespace.rstrip('/')
        node = self.probe.node
        matched = self.recorder.matched() if self.recorder is not None else {}
        for rel, writer in self.WRITERS.items():
            topic = f'{ns}/{rel}'
            if writer not in self.bringup.nodes:
                continue
            pubs = node.count_publishers(topic)
            if pubs < 1:
                return f'a publisher of {topic}'
            if self.recorder is not None and matched.get(topic, 0) < pubs:
                return f'the recorder to match the {pubs} publisher(s) of {topic}'
            sub = self.probe.subs.get(topic)
            if sub is not None and sub.get_publisher_count() < pubs:
                return f'the probe to match the publisher(s) of {topic}'
            with self.probe.lock:
                d = dict(self.probe.diagnostics.get(writer, {}))
            readers = node.count_subscribers(topic)
            if int(d.get('output_subscribers', -1)) < readers:
                return (f'{writer} to match all {readers} subscriptions of {topic} '
                        f'(its diagnostics: {d.get("output_subscribers", "none yet")})')
        return None

    def open_start_gate(self, timeout: float = 60.0):
        """plant/start once nothing is missing (see ``gate_missing``)."""
        t_end = time.monotonic() + timeout
        while (why := self.gate_missing()) is not None:
            if time.monotonic() > t_end:
                raise TimeoutError(f'start gate: still waiting for {why} after {timeout} s')
            time.sleep(0.05)
        self.probe.start_plant()

    def check(self):
        """Raise ExperimentAborted (after making the plant safe) if the suite broke."""
        b = self.bringup
        for n in b.nodes:
            if not b.running(n):
                proc = b.process_of(n)
                what = f'node {n}' if proc == n else \
                    f'the composed suite {proc} ({", ".join(b.nodes)})'
                self.abort(f'{what} disappeared (exit code {b.procs[proc].poll()})')
        if self.probe:
            now = time.monotonic()
            if self.probe.last_rx is None:
                if now - self.probe.created > self.start_timeout:
                    self.abort(f'no plant/state within {self.start_timeout:g} s of start')
            elif now - self.probe.last_rx > self.stall_timeout:
                self.abort(f'no plant/state for {self.stall_timeout:g} s')
            elif now - self.probe.last_advance > self.stall_timeout:
                self.abort(f'plant/state stamps stopped advancing for {self.stall_timeout:g} s '
                           '(a node is not answering: see the node logs, e.g. a start-up '
                           'configuration refused by passivity_guard=enforce)')

    def abort(self, reason: str):
        self.aborted = reason
        # the simulator if it is ours and still running; an external plant always
        if self.probe is not None and ('plant_sim' not in self.bringup.nodes
                                       or self.bringup.running('plant_sim')):
            try:
                self.probe.estop()
            except Exception:  # noqa: BLE001 - best effort, the plant's watchdog also trips
                pass
        self.close()
        raise ExperimentAborted(reason + ' -> plant safe state requested, bag closed')

    def wait_first_state(self, timeout: float | None = None) -> float:
        """Block until the first plant/state arrived; returns its stamp (s)."""
        self.wait_sim_time(0.0, timeout)     # sim_time() is -1 ns before the first state
        return self.probe.sim_time()

    def wait_sim_time(self, t: float, timeout: float | None = None, progress=None):
        """Block until plant/state reached sim time t (checking the suite meanwhile)."""
        end = None if timeout is None else time.monotonic() + timeout
        while self.probe.sim_time() < t:
            self.check()
            if end is not None and time.monotonic() > end:
                self.abort(f'sim time {t:g} s not reached within {timeout:g} s')
            if progress:
                progress(self.probe.sim_time())
            time.sleep(0.02)

    def close(self):
        # the nodes first: each one's last diagnostics (final published count) reaches
        # the recorder, which then compares what it recorded with what was sent
        self.bringup.stop()
        if self.recorder is not None and self.bag_summary is None:
            self.bag_summary = self.recorder.stop()
        if self.composed and self.bag_summary is None:
            self.bag_summary = self._composed_bag_summary()
        if self.probe is not None:
            self.probe.close()
            self.probe = None

    def final_arrays(self, t0: float = -np.inf, t1: float = np.inf) -> tuple[dict, 'Closing']:
        """The run's data (``probe.arrays(t0, t1, final=True)``) when nothing more will be
        asked of the suite, and the suite closing in a thread (``Closing``): its shutdown
        (~0.3-0.5 s, mostly waiting on processes) overlaps the read-back and whatever the
        caller does with the data. Composed: the recording stops first (the bag is
        complete on disk when record/stop answers), then the suite closes while its bag
        is read, so its lockstep loop, which would run on until the close, no longer
        takes a core from the read-back. ``join()`` the Closing before ``bag_summary`` is
        read and before another suite starts (same namespace and node names)."""
        probe = self.probe
        if self.composed:                       # a BagProbe (start)
            path = probe.stop_segment()
            closing = Closing(self)
            try:
                if path is not None:
                    probe.read_segment(path)
                return probe.arrays(t0, t1, final=True), closing
            except BaseException:
                closing.join()
                raise
        data = probe.arrays(t0, t1, final=True)
        return data, Closing(self)

    def _composed_bag_summary(self) -> dict | None:
        """The counts of the suite's first bag (from sample 0) as bag_recorder's summary,
        plus ``segments``: the counts of every bag the run wrote."""
        paths = [self.bag_path] + sorted(
            self.bag_path.parent.glob(f'{self.bag_path.name}_[0-9]*'),
            key=lambda p: int(p.name.rsplit('_', 1)[1]) if p.is_dir() else -1)
        # the suite's bag writer is a child process: when the suite died (SIGKILL), it
        # closes the open bag at the end of its stdin, after the suite's exit; a bag is
        # complete once its counts file is there (written after metadata.yaml)
        t_end = time.monotonic() + BAG_CLOSE_TIMEOUT_S
        while any(p.is_dir() and not bag_counts_path(p).is_file() for p in paths) \
                and time.monotonic() < t_end:
            time.sleep(0.05)
        counts = [json.loads(bag_counts_path(p).read_text()) for p in paths
                  if p.is_dir() and bag_counts_path(p).is_file()]
        if not counts:
            return None
        return dict(counts[0], segments=counts)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


class Closing:
    """A suite closing in a thread (``Suite.final_arrays``); ``join()`` waits and raises
    what ``close()`` raised."""

    def __init__(self, suite: Suite):
        self.suite = suite
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name='suite-close', daemon=True)
        self.thread.start()

    def _run(self):
        try:
            self.suite.close()
        except BaseException as exc:  # noqa: BLE001 - handed to join()
            self.error = exc

    def join(self) -> Suite:
        self.thread.join()
        if self.error is not None:
            raise self.error
        return self.suite
