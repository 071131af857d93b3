"""The suite driven as a Jazzy user drives it: the real ``ros2`` command line.

``ros2 launch`` up and Ctrl-C (SIGINT) down, ``ros2 node list`` (exactly the suite's
nodes), ``ros2 param list/describe/set/get/dump/load`` (a dump loads back; a rejected set
leaves the old value), ``ros2 service call`` estop/enable, ``ros2 topic hz`` in real
time, and ``use_sim_time`` both ways (the launch file's lockstep default, and set at run
time).

The CLI: a ``ros2`` on PATH (a real Jazzy install) is preferred; else the upstream Jazzy
sources in ``<shared>/tools/ros2cli`` are built once per session into ``.ros2cli/``
(gitignored, reused when already built). ``<shared>`` is ``$SEA_VSIC_SHARED``, default
``<repo>/../shared``. Without either, every test here SKIPS and says why. The verbs
run through a ``ros2 daemon`` of the test's own domain, as a user's CLI does by default
(``Cli.start_daemon``); ``Cli`` without one passes ``--no-daemon`` and spins for
discovery.
"""

from __future__ import annotations

import functools
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUITE = ['/sea/plant_sim', '/sea/reference_generator', '/sea/vsic_controller']
CTRL = '/sea/vsic_controller'


def _shared() -> str:
    return os.environ.get('SEA_VSIC_SHARED', os.path.join(ROOT, '..', 'shared'))


@pytest.fixture(scope='session')
def ros2_bin():
    """Directory holding the ``ros2`` to use (PATH first, else built from shared/)."""
    on_path = shutil.which('ros2')
    if on_path:
        return os.path.dirname(on_path)
    import fcntl
    out = os.path.join(ROOT, '.ros2cli')
    build = os.path.join(_shared(), 'tools', 'ros2cli', 'build.sh')
    # xdist workers each run this fixture: one builds, the others wait for it
    with open(os.path.join(ROOT, '.ros2cli.lock'), 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(os.path.join(out, 'bin', 'ros2')):
            return os.path.join(out, 'bin')
        if not os.path.isfile(build):
            pytest.skip(f'NO REAL ros2 CLI: no `ros2` on PATH and no {build} (set '
                        'SEA_VSIC_SHARED to the shared folder); the ros2 CLI tests did not run')
        venv = os.environ.get('SEA_VSIC_VENV', os.path.join(ROOT, '.venv'))
        proc = subprocess.run(['bash', build, venv, out],
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, \
            f'building the ros2 CLI failed:\n{proc.stdout}\n{proc.stderr}'
        return os.path.join(out, 'bin')


def _daemon_port_free(domain: int) -> bool:
    """Whether a ``ros2 daemon`` of ``domain`` could bind its port (11511 + domain, the
    upstream scheme) now. Upstream binds it without SO_REUSEADDR, and a daemon's
    shutdown can leave a connection of that port in TIME_WAIT (60 s): a daemon started
    then in that domain fails with 'The daemon is already running', none running."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(('127.0.0.1', 11511 + domain))
        except OSError:
            return False
    return True


@pytest.fixture
def ros_domain_candidates():
    """conftest.py's ``ros_domain`` hands out only domains whose daemon port is free: the
    CLI tests here run a ``ros2 daemon``, and the test before on this worker, in the
    same domain, may have just stopped one."""
    from sea_experiments.runs.domains import DOMAIN_RANGE
    return [d for d in DOMAIN_RANGE if _daemon_port_free(d)]


@functools.lru_cache(maxsize=None)
def _bootstrapped_env(bin_dir: str, ld_library_path: str | None) -> tuple:
    """What the shared/ overlay's start-up puts in the environment before it re-executes
    the interpreter (its ROS wheels find their libraries through LD_LIBRARY_PATH), as
    (name, value) pairs; () for any other ``ros2``. Given to every ``ros2`` from the
    start, it saves that second interpreter start-up on each call."""
    python = os.path.join(bin_dir, 'python3')
    marker = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
    if not os.path.isfile(python):
        return ()
    env = {k: v for k, v in os.environ.items() if k != 'LD_LIBRARY_PATH'}
    if ld_library_path is not None:
        env['LD_LIBRARY_PATH'] = ld_library_path
    proc = subprocess.run(
        [python, '-c', 'import json, os; print(json.dumps({k: os.environ.get(k) for k in '
         f'("LD_LIBRARY_PATH", "{marker}")}}))'],
        env=env, capture_output=True, text=True, timeout=60)
    env = json.loads(proc.stdout) if proc.returncode == 0 else {}
    if env.get(marker) != '1':
        return ()
    return tuple(env.items())


class Cli:
    # with a daemon, the spin before a verb's own calls: those wait for what they need
    # (a parameter call up to 5 s for the node's services, ``topic echo`` for a message)
    DAEMON_SPIN = '0.1'

    def __init__(self, bin_dir: str, env: dict):
        self.env = dict(env)
        self.env['PATH'] = bin_dir + os.pathsep + self.env.get('PATH', '')
        prefix = os.path.dirname(bin_dir)
        if os.path.isdir(os.path.join(prefix, 'share')):   # the overlay's ament index
            self.env['AMENT_PREFIX_PATH'] = os.pathsep.join(
                filter(None, [self.env.get('AMENT_PREFIX_PATH'), prefix]))
        self.env['PYTHONUNBUFFERED'] = '1'
        self.env.update(_bootstrapped_env(bin_dir, self.env.get('LD_LIBRARY_PATH')))
        self.with_daemon = False

    def run(self, *args, timeout: float = 60.0, check: bool = True):
        for _ in range(3):     # without a daemon, discovery can miss a node: ask again
            proc = subprocess.run(['ros2', *args], env=self.env, capture_output=True,
                                  text=True, timeout=timeout)
            if 'Node not found' not in proc.stdout + proc.stderr:
                break
        if check:
            assert proc.returncode == 0, f'ros2 {" ".join(args)}:\n{proc.stdout}\n{proc.stderr}'
        return proc

    def start_daemon(self):
        """``ros2 daemon start`` in this test's own domain, as a Jazzy user's CLI runs by
        default: a verb asks the daemon's long-lived participant for the graph instead of
        spinning a new one for discovery. ``stop_daemon`` in the test's finally."""
        r = self.run('daemon', 'start')
        # not one that was there before (``ros_domain``: a free port, no process on it)
        assert 'The daemon has been started' in r.stdout, r.stdout + r.stderr
        self.with_daemon = True

    def stop_daemon(self):
        self.with_daemon = False
        r = self.run('daemon', 'stop')
        # 'not running' when start_daemon failed
        assert 'The daemon has been stopped' in r.stdout or \
            'The daemon is not running' in r.stdout, r.stdout + r.stderr

    def graph_args(self) -> list[str]:
        """How a verb learns the graph: from the daemon when this test runs one, else
        ``--no-daemon`` (no daemon is spawned behind the test's back) with a spin."""
        if self.with_daemon:
            return ['--spin-time', self.DAEMON_SPIN]
        return ['--no-daemon', '--spin-time', '1.5']

    def param(self, verb, *args, **kw):
        """``ros2 param VERB``. Without a daemon, 1.5 s for discovery (on loopback a node
        is found in well under a second; ``run`` asks again when it was not); with one,
        the verb waits up to 10 s for the daemon to list the node (``list`` takes no
        ``--timeout``: the caller re-polls it)."""
        wait = ['--timeout', '10'] if self.with_daemon and verb != 'list' else []
        return self.run('param', verb, *self.graph_args(), *wait, *args, **kw)

    def launch(self, *args, log_path: str):
        log = open(log_path, 'wb')

        def sigint_default():     # a background shell job inherits SIGINT ignored
            signal.signal(signal.SIGINT, signal.SIG_DFL)

        proc = subprocess.Popen(['ros2', 'launch', 'sea_vsic_ros', *args], env=self.env,
                                stdout=log, stderr=subprocess.STDOUT,
                                preexec_fn=sigint_default, start_new_session=True)
        proc.log_path, proc.log_file = log_path, log
        return proc


def _log(proc) -> str:
    with open(proc.log_path, encoding='utf-8', errors='replace') as fh:
        return fh.read()


def _wait_connected(proc, n: int = 3, timeout: float = 90.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        text = _log(proc)
        if text.count('connected: ') >= n:
            return
        assert proc.poll() is None, f'ros2 launch exited:\n{text[-4000:]}'
        time.sleep(0.2)
    raise AssertionError(f'suite not connected in {timeout} s:\n{_log(proc)[-4000:]}')


def _sigint_down(proc, timeout: float = 30.0, meanwhile=None) -> str:
    """Ctrl-C as a terminal sends it (SIGINT to the launch process); returns the log.
    ``meanwhile()`` (the daemon's stop) runs while the suite shuts down."""
    proc.send_signal(signal.SIGINT)
    try:
        if meanwhile is not None:
            meanwhile()
        rc = proc.wait(timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.log_file.close()
    text = _log(proc)
    assert rc == 0, f'ros2 launch exit code {rc}:\n{text[-4000:]}'
    return text


def _node_list(cli, expect, timeout=40.0, *extra) -> list[str]:
    """``ros2 node list`` until it shows ``expect``: a new participant, and the daemon
    too, can list a node that has just come up a second or two late."""
    t_end = time.monotonic() + timeout
    while True:
        spin = [] if cli.with_daemon else ['--no-daemon', '--spin-time', '2']
        out = cli.run('node', 'list', *spin, *extra).stdout.split()
        out = sorted(n for n in out if not n.startswith('/_ros2cli'))   # the CLI's own
        if out == sorted(expect) or time.monotonic() > t_end:
            return out


def _get(cli, node, name) -> str:
    out = cli.param('get', node, name).stdout.strip()
    return out.split(': ', 1)[1]


def _clock(cli) -> float:
    graph = ['--spin-time', cli.DAEMON_SPIN] if cli.with_daemon else ['--no-daemon']
    out = cli.run('topic', 'echo', '--once', *graph, '/clock', 'rosgraph_msgs/msg/Clock',
                  timeout=60).stdout
    sec = int(re.search(r'sec: (\d+)', out).group(1))
    nsec = int(re.search(r'nanosec: (\d+)', out).group(1))
    return sec + nsec * 1e-9


@pytest.fixture
def cli(ros2_bin, ros_env):
    c = Cli(ros2_bin, ros_env)
    assert c.run('--help', timeout=60).returncode == 0
    return c


def test_launch_lockstep_params_services_sim_time_and_ctrl_c(cli, tmp_path):
    proc = cli.launch('sim.launch.py', 'composed:=false', log_path=str(tmp_path / 'launch.log'))
    try:
        cli.start_daemon()          # while the suite starts
        _wait_connected(proc)
        # exactly the suite's nodes: the per-process loop nodes are hidden
        assert _node_list(cli, SUITE) == SUITE
        # ... and shown with --all: each node's loop node, and the reference generator's
        # joint-guard client node
        hidden = [f'/sea/_{n.rsplit("/", 1)[1]}_loop' for n in SUITE] + \
            ['/sea/_reference_generator_guard']
        assert _node_list(cli, SUITE + hidden, 40.0, '--all') == sorted(SUITE + hidden)

        # use_sim_time: the launch file sets it in lockstep and the plant's /clock drives it
        assert _get(cli, CTRL, 'use_sim_time') == 'True'
        t0 = _clock(cli)
        t1 = _clock(cli)
        assert t1 > t0 >= 0.0, (t0, t1)

        # param list: fast and without a timed-out service
        # (it lists the nodes the daemon has discovered: on a loaded box one may come
        # late, so ask again, as a user would)
        start = time.monotonic()
        while True:
            listed = cli.param('list')
            assert 'timed out' not in listed.stderr + listed.stdout, listed.stderr
            if all(f'{node}:' in listed.stdout for node in SUITE) or \
                    time.monotonic() - start > 60.0:
                break
        took = time.monotonic() - start
        for node in SUITE:
            assert f'{node}:' in listed.stdout
        assert '  torque_controller.kp' in listed.stdout
        # about 1 s on a quiet machine (the CLI's start-up); a margin for a loaded one
        assert took < 60.0, f'ros2 param list took {took:.1f} s'

        # describe: the domain and unit, and the guard's note
        d = cli.param('describe', CTRL, 'torque_controller.kp').stdout
        assert 'rad/(s Nm)' in d and 'Min value: 0.0' in d and 'Max value: inf' in d, d
        assert 'passivity guard' in d, d

        # set / get; a rejected set names the parameter and its bound, leaves the value
        ok = cli.param('set', CTRL, 'torque_controller.kp', '8.0')
        assert 'Set parameter successful' in ok.stdout, ok.stdout + ok.stderr
        assert _get(cli, CTRL, 'torque_controller.kp') == '8.0'
        bad = cli.param('set', CTRL, 'torque_controller.kp', '-1.0', check=False)
        said = bad.stdout + bad.stderr
        assert 'failed' in said and 'torque_controller.kp' in said and 'Min: 0.0' in said, said
        assert 'motion_controller' not in said
        assert _get(cli, CTRL, 'torque_controller.kp') == '8.0'
        guard = cli.param('set', '/sea/reference_generator',
                          'environment.stiffness', '100000.0', check=False)
        said = guard.stdout + guard.stderr
        assert 'passivity guard' in said and 'largest passive value' in said, said
        assert _get(cli, '/sea/reference_generator', 'environment.stiffness') == '100.0'

        # dump loads back: dump (kp 8), change it, load the dump -> 8 again
        dump = tmp_path / 'ctrl.yaml'
        dump.write_text(cli.param('dump', CTRL).stdout)
        import yaml
        dumped = yaml.safe_load(dump.read_text())[CTRL]['ros__parameters']
        assert dumped['torque_controller']['kp'] == 8.0, dumped
        cli.param('set', CTRL, 'torque_controller.kp', '9.0')
        loaded = cli.param('load', CTRL, str(dump))
        said = loaded.stdout + loaded.stderr
        assert 'Set parameter torque_controller.kp successful' in said, said
        # what does not load is only what is read-only (restart to change), and the
        # string 'off' of passivity_observer.mode: ros2param re-parses every value it
        # loads as YAML, so the dump's quoted 'off' arrives as the bool false (upstream
        # ros2cli behaviour; docs/monitor.md says to quote it on the command line)
        failed = [ln for ln in said.splitlines() if 'failed' in ln]
        assert failed and all(
            'read-only' in ln or ln.startswith('Set parameter passivity_observer.mode '
                                               'failed: Wrong parameter type')
            for ln in failed), failed
        assert _get(cli, CTRL, 'torque_controller.kp') == '8.0'

        # use_sim_time the other way at run time, and back: accepted like any rclpy node's
        for value in ('false', 'true'):
            r = cli.param('set', CTRL, 'use_sim_time', value)
            assert 'Set parameter successful' in r.stdout, r.stdout + r.stderr
        assert _get(cli, CTRL, 'use_sim_time') == 'True'

        # estop / enable
        e = cli.run('service', 'call', '/sea/plant/estop', 'std_srvs/srv/Trigger').stdout
        assert 'success=True' in e and 'estop' in e, e
        en = cli.run('service', 'call', '/sea/plant/enable', 'std_srvs/srv/SetBool',
                     '{data: true}').stdout
        assert 'success=True' in en and 'cleared: estop' in en, en
        assert _clock(cli) > t1          # still stepping after all of it
    finally:
        text = _sigint_down(proc, meanwhile=cli.stop_daemon)
    for exe in ('plant_sim', 'reference_generator', 'vsic_controller'):
        assert re.search(rf'\[{exe}-\d+\]: process has finished cleanly', text), text[-3000:]


@pytest.mark.realtime
def test_launch_realtime_topic_hz_and_use_sim_time_set_at_run_time(cli, tmp_path):
    # as the other real-time tests: SCHED_FIFO where permitted (root), else a loaded
    # 2-core machine cannot hold 1 kHz through Python processes (README)
    rt = tmp_path / 'rt.yaml'
    rt.write_text('/**:\n  ros__parameters:\n    rt_priority: 10\n')
    files = os.path.join(ROOT, 'config', 'brake_pedal.yaml') + ',' + str(rt)
    proc = cli.launch('sim.launch.py', 'composed:=false', 'mode:=realtime', f'params_file:={files}',
                      log_path=str(tmp_path / 'rt.log'))
    try:
        cli.start_daemon()          # while the suite starts
        _wait_connected(proc)
        assert _node_list(cli, SUITE) == SUITE
        assert _get(cli, CTRL, 'loop.mode') == 'realtime'
        assert _get(cli, CTRL, 'use_sim_time') == 'False'     # no /clock in real time

        def hz() -> float:
            """``ros2 topic hz`` until it printed 3 averages (its start-up alone can take
            many seconds on a loaded machine), then Ctrl-C; the last average."""
            # the CLI's own subscriber must keep up with 1 kHz too: SCHED_FIFO if root
            chrt = ['chrt', '-f', '5'] if os.geteuid() == 0 and shutil.which('chrt') else []
            p = subprocess.Popen(chrt + ['ros2', 'topic', 'hz', '--window', '1000',
                                         '/sea/plant/state'], env=cli.env,
                                 stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True,
                                 start_new_session=True)
            rates, lines, t_end = [], [], time.monotonic() + 90.0
            try:
                for line in p.stdout:
                    lines.append(line)
                    m = re.search(r'average rate: ([\d.]+)', line)
                    if m:
                        rates.append(float(m.group(1)))
                    if len(rates) >= 3 or time.monotonic() > t_end:
                        break
            finally:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
            assert rates, ''.join(lines)
            return rates[-1]

        def loop_rate(since: float, span: float = 3.0) -> float:
            """The plant's own rate: of the cycles its deadlines passed (``step``: a
            real-time loop's cycle index follows the clock, missed cycles included),
            the share it published, between two of its diagnostics received after
            ``since`` and ``span`` s apart, times the nominal 1 kHz. (The probe's receive
            times of those reports jitter on a busy machine: 1,315 Hz was read off them.)"""
            def plant_reports():
                with probe.lock:
                    return [(t, {kv.key: kv.value for kv in st.values})
                            for t, st in probe.diagnostics if t >= since and
                            st.name.split(': ', 1)[0].endswith('/plant_sim')]
            t_end = time.monotonic() + span + 20.0
            while time.monotonic() < t_end:
                got = [(t, int(d['step']), int(d['published'])) for t, d in plant_reports()
                       if 'published' in d and 'step' in d]
                if got and got[-1][0] - got[0][0] >= span:
                    (t0, k0, n0), (t1, k1, n1) = got[0], got[-1]
                    return 1000.0 * (n1 - n0) / (k1 - k0), (int(t0 * 1e9), int(t1 * 1e9))
                time.sleep(0.2)
            raise AssertionError(f'no plant diagnostics {span} s apart: {plant_reports()}')

        # ``ros2 topic hz`` sees the 1 kHz stream; what it reads is bounded by its own
        # Python subscriber (on a busy 2-core machine it has read 260-990 Hz of the same
        # loop), so the loop's rate is the plant's own count, and the CLI's figure must
        # only show a live stream well above any housekeeping rate
        # and the plant's rate must be 90 % of nominal, less the share of each window the
        # machine held an empty loop above the suite's priority up (host CPU steal)
        # beyond the 20 periods the plant's loop catches up on (``RealtimeLoop``)
        from sea_experiments.runs.probe import Probe
        from sea_vsic_ros.runtime.baseline import MachineBaseline
        probe = Probe(record=())
        base = MachineBaseline(priority=11 if os.geteuid() == 0 else 0).start()
        measured = []
        try:
            for step in ('use_sim_time false', 'use_sim_time true'):
                since = time.monotonic()
                if step == 'use_sim_time true':
                    # nothing publishes /clock in real time, but housekeeping and the loop
                    # do not depend on ROS time, so the loop keeps its rate
                    r = cli.param('set', CTRL, 'use_sim_time', 'true')
                    assert 'Set parameter successful' in r.stdout, r.stdout + r.stderr
                seen = hz()
                measured.append((step, seen, *loop_rate(since)))
            cli.param('set', CTRL, 'use_sim_time', 'false')
        finally:
            probe.close()
            base.stop()
        for step, seen, rate, window in measured:
            lost = base.lost_fraction(*window, beyond_ns=20 * 1_000_000)
            print(f'\n{step}: ros2 topic hz {seen:.0f} Hz, plant loop {rate:.0f} Hz, '
                  f'machine held up {100 * lost:.1f} % of the window')
            assert 100.0 < seen < 1200.0, (step, seen)
            assert 1000.0 * (0.9 - lost) < rate <= 1001.0, (step, rate, lost)   # +-1: skew
    finally:
        _sigint_down(proc, meanwhile=cli.stop_daemon)
