"""Bring-up of the suite: the composed ``sea_suite`` process by default, or the three
nodes as separate processes (there is no ``ros2 launch`` on this machine; on a Jazzy
install the equivalent is one ``ros2 run`` line, or three).

Python API (used by the tests, the benchmarks and the experiments)::

    from sea_vsic_ros.bringup import Bringup

    with Bringup(['config/table_7_1.yaml'],            # ROS 2 params files, in order
                 overrides={'plant_sim': {'max_steps': 5000}},   # -p name:=value per node
                 env=os.environ | {'ROS_DOMAIN_ID': '150'},
                 log_dir='/tmp/run1') as b:            # each node's output -> <node>.log
        b.wait_connected(timeout=30)                   # every node saw its peers
        ...                                            # topics / services / parameters
        b.wait_exit('plant_sim', timeout=60)           # e.g. after max_steps
    # leaving the block stops all nodes: SIGINT, then SIGTERM, then SIGKILL

Other members: ``start()``, ``stop(timeout=5)`` (returns each node's exit code),
``kill(node, sig=signal.SIGKILL)``, ``pid(node)``, ``running(node)``, ``log(node)``
(the captured output so far), ``command_lines()`` (the exact argv of each node),
``ros2_run_lines()`` (the equivalent ``ros2 run`` lines for a Jazzy install).

Layouts (``layout=``): ``composed`` (the default for a whole pedal, ``SIMULATED_PEDAL``
or ``ETHERCAT_PEDAL``) starts the pedal's three nodes in ONE process, the ``sea_suite``
executable (``sea_vsic_ros.nodes.composed``: one cycle thread, direct calls, the same
node names, parameters, services and topics): the simulated pedal (``SIMULATED_PEDAL``),
or with ``nodes=ETHERCAT_PEDAL`` the real one (``sea_suite --plant ethercat``: the
EtherCAT bridge, ``nodes.composed_ethercat``); ``separate`` (the default for any other
set of nodes) starts one process per node, as below: for a node that runs on another
machine or that you replace by your own. Every member takes node names in both
layouts: ``pid``, ``kill``, ``running`` and ``wait_exit`` of a hosted node act on the
composed process, and ``log(node)`` gives that node's lines of its log.

Nodes and executables (``NODES``): plant_sim -> sea_plant_sim/plant_sim,
reference_generator -> sea_vsic_ros/reference_generator, vsic_controller ->
sea_vsic_ros/vsic_controller (the default set, ``SIMULATED_PEDAL``), and ethercat_bridge ->
sea_vsic_ros/ethercat_bridge in place of plant_sim on the real pedal; all in namespace ``/sea`` by default; each is started as
``install/<pkg>/lib/<pkg>/<exe> --ros-args -r __ns:=/sea --params-file F ...``; the
overrides go into a last params file ``<log_dir>/<node>.overrides.yaml`` (a ``-p`` would
lose against the node's own section of a params file).
"Connected" means every node logged its ``connected:`` line, which it does once its
publishers and subscriptions have matched those of its peers on DDS.

Message authentication (on unless ``authenticate=False``, console
``--no-authenticate``): the bring-up writes a new random session key to a 0600 file in
``log_dir`` (``key_file``) and gives every node ``trust.authenticate: enforce`` and
``trust.key_file`` through one more params file (``<log_dir>/trust.yaml``, before the
overrides); the loop messages and the joint guard's requests are then signed and checked
(``nodes/trust.py``). ``stop()`` deletes that key. ``key_file=PATH`` (console
``--key-file``) uses an existing key instead (the copy on each host of a two-host suite)
and leaves it in place. ``authenticate=False`` gives every node ``trust.authenticate:
off``.

Two hosts (``netns=NAME``, console ``--netns``): every process runs in that network
namespace (``ip netns exec NAME``) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, so it
finds the peers on the namespace's link; outside a namespace the discovery range is
always LOCALHOST, so a bring-up never reaches another machine by accident. On real
hosts, start one ``Bringup`` per host with its share of ``nodes`` (README, "Two hosts").

Console script: ``bringup config/table_7_1.yaml [--set node:name=value ...]
[--nodes plant_sim,vsic_controller] [--duration S]`` runs until Ctrl-C (or S seconds)
and prints the ``ros2 run`` lines it stands for.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Iterable, Mapping

import yaml

from .nodes.dds_profile import LOCALHOST_PROFILE_FILE, PROFILE_VARS
from .runtime.launcher_watch import PARENT_PID_VAR

NODES = {
    'plant_sim': ('sea_plant_sim', 'plant_sim'),
    'reference_generator': ('sea_vsic_ros', 'reference_generator'),
    'vsic_controller': ('sea_vsic_ros', 'vsic_controller'),
    'ethercat_bridge': ('sea_vsic_ros', 'ethercat_bridge'),   # the real pedal's plant
}
#: What ``Bringup`` starts unless told otherwise: the simulated pedal and its controllers.
SIMULATED_PEDAL = ('plant_sim', 'reference_generator', 'vsic_controller')
#: The real pedal: the EtherCAT bridge in place of the simulator.
ETHERCAT_PEDAL = ('ethercat_bridge', 'reference_generator', 'vsic_controller')
READY_MARK = 'connected:'
#: the composed layout: one process hosting these nodes
COMPOSED = ('sea_vsic_ros', 'sea_suite')
COMPOSED_PROCESS = 'sea_suite'
LAYOUTS = ('separate', 'composed')


def default_layout(nodes: Iterable[str]) -> str:
    """composed for a whole pedal (one machine), separate for any other set of nodes."""
    return 'composed' if sorted(nodes) in (sorted(SIMULATED_PEDAL),
                                           sorted(ETHERCAT_PEDAL)) else 'separate'


def _repo_root() -> str:
    here = os.path.dirname(os.path.realpath(__file__))
    # src/sea_vsic_ros/sea_vsic_ros/bringup.py -> repo root
    return os.path.realpath(os.path.join(here, '..', '..', '..'))


def executable(package: str, exe: str) -> str:
    """``<prefix>/lib/<package>/<exe>`` as ``ros2 run`` resolves it (ament index)."""
    try:
        # lazy: ament_index_python is optional (without it the install/ space answers)
        from ament_index_python.packages import get_package_prefix
        prefix = get_package_prefix(package)
    except Exception:
        prefix = os.path.join(os.environ.get('SEA_VSIC_ROOT', _repo_root()), 'install',
                              package)
    path = os.path.join(prefix, 'lib', package, exe)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path}: not built (run scripts/setup.sh)')
    return path


def _value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    return str(v)


class Bringup:
    def __init__(self, params_files: str | Iterable[str] = (), *,
                 nodes: Iterable[str] = SIMULATED_PEDAL, namespace: str = '/sea',
                 overrides: Mapping[str, Mapping[str, object]] | None = None,
                 env: Mapping[str, str] | None = None, log_dir: str | None = None,
                 extra_ros_args: Iterable[str] = (), layout: str | None = None,
                 authenticate: bool = True, key_file: str | None = None,
                 netns: str | None = None):
        if isinstance(params_files, (str, os.PathLike)):
            params_files = [params_files]
        self.params_files = [os.path.abspath(p) for p in params_files]
        for p in self.params_files:
            if not os.path.isfile(p):
                raise FileNotFoundError(p)
        self.nodes = list(nodes)
        unknown = [n for n in self.nodes if n not in NODES]
        if unknown:
            raise ValueError(f'unknown node(s) {unknown}; known: {list(NODES)}')
        if layout is None:
            layout = default_layout(self.nodes)
        if layout not in LAYOUTS:
            raise ValueError(f'layout: expected one of {LAYOUTS}, got {layout!r}')
        if layout == 'composed' and sorted(self.nodes) not in (sorted(SIMULATED_PEDAL),
                                                               sorted(ETHERCAT_PEDAL)):
            raise ValueError(f'the composed layout hosts exactly {SIMULATED_PEDAL} or '
                             f'{ETHERCAT_PEDAL}')
        self.layout = layout
        self.namespace = namespace
        self.overrides = {k: dict(v) for k, v in (overrides or {}).items()}
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault('PYTHONUNBUFFERED', '1')
        # never leave the machine; in a network namespace, only its own link
        self.netns = netns
        self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET' if netns else 'LOCALHOST'
        # the nodes end when this process is gone (runtime.launcher_watch)
        self.env[PARENT_PID_VAR] = str(os.getpid())
        if netns:     # a namespace stands for a host: over its link, not shared memory
            self.env.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
            # nor on the loopback profile a LOCALHOST parent passes on (its transport is
            # 127.0.0.1 only): the nodes take the network's (nodes/dds_profile.py)
            for var in PROFILE_VARS:
                if self.env.get(var) == LOCALHOST_PROFILE_FILE:
                    del self.env[var]
        self.log_dir = log_dir or tempfile.mkdtemp(prefix='sea_bringup_')
        os.makedirs(self.log_dir, exist_ok=True)
        self.extra_ros_args = list(extra_ros_args)
        self.key_file = self._trust_file = None
        self._own_key = authenticate and not key_file
        if authenticate and key_file:
            self.key_file = os.path.abspath(key_file)
            self._trust_file = self._trust_params('enforce', self.key_file)
        elif authenticate:
            self.key_file, self._trust_file = self._session_key()
        else:
            self._trust_file = self._trust_params('off', '')
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, object] = {}

    def _session_key(self) -> tuple[str, str]:
        """A new session key (0600 file) and the params file that gives it to every
        node."""
        # lazy: trust loads rclpy, which the bring-up (it only starts processes) does not
        from .nodes.trust import create_key_file
        fd, key = tempfile.mkstemp(prefix='session-', suffix='.key', dir=self.log_dir)
        os.close(fd)
        os.unlink(key)                        # create_key_file: O_EXCL, mode 0600
        create_key_file(key)
        return key, self._trust_params('enforce', key)

    def _trust_params(self, mode: str, key: str) -> str:
        """The params file that gives every node ``trust.authenticate`` / ``key_file``."""
        path = os.path.join(self.log_dir, 'trust.yaml')
        with open(path, 'w', encoding='utf-8') as fh:
            yaml.safe_dump({'/**': {'ros__parameters': {'trust': {
                'authenticate': mode, 'key_file': key}}}}, fh)
        return path

    # -- command lines ------------------------------------------------------------------
    def ros_args(self, node: str) -> list[str]:
        args = ['--ros-args', '-r', f'__ns:={self.namespace}']
        for p in self.params_files:
            args += ['--params-file', p]
        if self._trust_file:
            args += ['--params-file', self._trust_file]
        if self.overrides.get(node):
            # not `-p name:=value`: rcl applies -p like a `/**` section, which a node's own
            # section in a params file beats; a last params file with the node's own section
            # wins over the earlier ones
            args += ['--params-file', self._override_file(node)]
        return args + self.extra_ros_args

    def _override_file(self, node: str) -> str:
        path = os.path.join(self.log_dir, f'{node}.overrides.yaml')
        hosted = self.nodes if node == COMPOSED_PROCESS else [node]
        doc = {f'/**/{n}': {'ros__parameters': {
            k: (v if not isinstance(v, tuple) else list(v))
            for k, v in self.overrides[n].items()}} for n in hosted
            if self.overrides.get(n)}
        with open(path, 'w', encoding='utf-8') as fh:
            yaml.safe_dump(doc, fh)
        return path

    def _processes(self) -> dict[str, tuple[str, str]]:
        """process name -> (package, executable)"""
        if self.layout == 'composed':
            return {COMPOSED_PROCESS: COMPOSED}
        return {n: NODES[n] for n in self.nodes}

    def _ros_args_of(self, proc: str) -> list[str]:
        if proc != COMPOSED_PROCESS:
            return self.ros_args(proc)
        plant = ['--plant', 'ethercat'] if 'ethercat_bridge' in self.nodes else []
        args = plant + ['--ros-args', '-r', f'__ns:={self.namespace}']
        for p in self.params_files:
            args += ['--params-file', p]
        if self._trust_file:
            args += ['--params-file', self._trust_file]
        if any(self.overrides.get(n) for n in self.nodes):
            args += ['--params-file', self._override_file(COMPOSED_PROCESS)]
        return args + self.extra_ros_args

    def process_of(self, node: str) -> str:
        """The process (its name in ``procs``) that hosts ``node``."""
        if self.layout == 'composed' and node in self.nodes:
            return COMPOSED_PROCESS
        return node

    def command_lines(self) -> dict[str, list[str]]:
        prefix = ['ip', 'netns', 'exec', self.netns] if self.netns else []
        return {p: prefix + [executable(*exe)] + self._ros_args_of(p)
                for p, exe in self._processes().items()}

    def ros2_run_lines(self) -> list[str]:
        return [' '.join(['ros2', 'run', *exe] + self._ros_args_of(p))
                for p, exe in self._processes().items()]

    # -- life cycle -----------------------------------------------------------------------
    def start(self) -> 'Bringup':
        for node, argv in self.command_lines().items():
            log = open(self.log_path(node), 'wb')
            self._logs[node] = log
            self.procs[node] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                                env=self.env, start_new_session=True)
        return self

    def log_path(self, node: str) -> str:
        return os.path.join(self.log_dir, f'{node}.log')

    def log(self, node: str) -> str:
        proc = self.process_of(node)
        try:
            with open(self.log_path(proc), encoding='utf-8', errors='replace') as fh:
                text = fh.read()
        except FileNotFoundError:
            return ''
        if proc == node:
            return text
        # that node's lines of the composed process's log (rclpy's "[ns.node]: ..."),
        # plus any line that is no node's (a traceback)
        tags = {n: f'[{self.namespace.strip("/").replace("/", ".")}.{n}]'
                for n in self.nodes}
        return ''.join(line for line in text.splitlines(True)
                       if tags[node] in line or not any(t in line for t in tags.values()))

    def wait_connected(self, timeout: float = 30.0) -> None:
        """Block until every node logged ``connected:``; raise with the logs otherwise."""
        deadline = time.monotonic() + timeout
        waiting = set(self.nodes)
        while waiting:
            for node in list(waiting):
                proc = self.procs[self.process_of(node)]
                if READY_MARK in self.log(node):
                    waiting.discard(node)
                elif proc.poll() is not None:
                    raise RuntimeError(f'{node} exited with {proc.returncode}:\n'
                                       + self.log(node)[-3000:])
            if waiting and time.monotonic() > deadline:
                raise TimeoutError(f'not connected after {timeout} s: {sorted(waiting)}\n'
                                   + '\n'.join(f'--- {n}\n{self.log(n)[-1500:]}'
                                               for n in sorted(waiting)))
            if waiting:
                time.sleep(0.05)

    def pid(self, node: str) -> int:
        return self.procs[self.process_of(node)].pid

    def running(self, node: str) -> bool:
        proc = self.process_of(node)
        return proc in self.procs and self.procs[proc].poll() is None

    def kill(self, node: str, sig: int = signal.SIGKILL) -> None:
        self.procs[self.process_of(node)].send_signal(sig)

    def wait_exit(self, node: str, timeout: float) -> int:
        return self.procs[self.process_of(node)].wait(timeout)

    def stop(self, timeout: float = 5.0) -> dict[str, int]:
        """SIGINT to the plant first, then to all; after ``timeout`` SIGTERM; after another
        ``timeout`` SIGKILL. Returns each node's exit code."""
        codes = {}
        # the plant first: it takes its own safe state on the way out, and no watchdog
        # trip is logged because its controller went away first
        if 'plant_sim' in self.procs and self.procs['plant_sim'].poll() is None:
            self.procs['plant_sim'].send_signal(signal.SIGINT)
            try:
                self.procs['plant_sim'].wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [n for n, p in self.procs.items() if p.poll() is None]
            if not alive:
                break
            for n in alive:
                try:
                    self.procs[n].send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + timeout
            for n in alive:
                try:
                    self.procs[n].wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for n, p in self.procs.items():
            codes[n] = p.poll()
        for fh in self._logs.values():
            fh.close()
        if self._own_key and not any(p.poll() is None for p in self.procs.values()):
            try:
                os.unlink(self.key_file)      # the session is over: its key too
            except FileNotFoundError:
                pass
        return codes

    def __enter__(self) -> 'Bringup':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(prog='bringup', description=__doc__.split('\n\n')[0])
    ap.add_argument('params_files', nargs='+', help='ROS 2 params files (later wins)')
    ap.add_argument('--nodes', default=','.join(SIMULATED_PEDAL),
                    help=f'comma-separated node names, of {", ".join(NODES)}')
    ap.add_argument('--namespace', default='/sea')
    ap.add_argument('--layout', choices=LAYOUTS, default=None,
                    help='composed (default for a whole pedal): the pedal\'s three '
                         'nodes in one process (sea_suite; with ethercat_bridge in '
                         '--nodes: sea_suite --plant ethercat); separate (default for '
                         'any other --nodes): one process per node')
    ap.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                    help='parameter override, e.g. plant_sim:loop.mode=realtime')
    ap.add_argument('--duration', type=float, default=0.0, help='seconds (0 = until Ctrl-C)')
    ap.add_argument('--log-dir', default=None)
    ap.add_argument('--authenticate', action=argparse.BooleanOptionalAction, default=True,
                    help='sign and check the loop messages (trust.authenticate: enforce, '
                         'the default: a new session key per run unless --key-file; see '
                         'nodes/trust.py); --no-authenticate: trust.authenticate off')
    ap.add_argument('--key-file', default=None,
                    help='an existing session key (mode 0600) instead of a new one: the '
                         'copy of the key on each host of a two-host suite')
    ap.add_argument('--netns', default=None,
                    help='run every node in this network namespace (ip netns exec), '
                         'discovery range SUBNET')
    a = ap.parse_args(argv)
    overrides: dict[str, dict] = {}
    for item in a.set:
        node, _, kv = item.partition(':')
        name, _, value = kv.partition('=')
        if not (node and name and _):
            ap.error(f'--set {item!r}: expected NODE:NAME=VALUE')
        overrides.setdefault(node, {})[name] = yaml.safe_load(value)
    b = Bringup(a.params_files, nodes=a.nodes.split(','), namespace=a.namespace,
                overrides=overrides, log_dir=a.log_dir, layout=a.layout,
                authenticate=a.authenticate, key_file=a.key_file, netns=a.netns)
    print('equivalent on a Jazzy install:')
    for line in b.ros2_run_lines():
        print('  ' + line)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    b.start()
    try:
        b.wait_connected()
        print(f'connected; logs in {b.log_dir}', flush=True)
        t_end = time.monotonic() + a.duration if a.duration > 0 else float('inf')
        while not stop and time.monotonic() < t_end and all(b.running(n) for n in b.nodes):
            time.sleep(0.1)
    finally:
        codes = b.stop()
        print('exit codes:', codes)
    return 0


if __name__ == '__main__':
    sys.exit(main())
