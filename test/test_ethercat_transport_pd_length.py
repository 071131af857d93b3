"""The real pysoem transport's process-data length check (root only).

pysoem's ``slave.output = data`` does not check the length: a longer image runs into
the inputs of the IO map, a shorter one leaves stale bytes. ``PysoemTransport.
write_outputs`` refuses any image whose length is not the mapped output size. This test
brings the real master up against the soft slave (a veth pair in a namespace the test
makes) and offers it wrong-length images; run as a script (``probe``) inside the
namespace, it prints one ``RESULT`` JSON line. Without root it skips LOUDLY.
"""

import json
import subprocess
import sys

import pytest

from sea_vsic_ros.ethercat.soft_slave.netns import in_netns, virtual_segment, why_unavailable

pytestmark = [pytest.mark.root]
REASON = why_unavailable()
if REASON:
    print(f'\n*** pysoem PD length test SKIPPED: {REASON} ***\n', file=sys.stderr)


def probe() -> dict:
    from sea_vsic_ros.ethercat.soft_slave.scenarios import Slave, _bridge
    from sea_vsic_ros.ethercat.transport import ProcessDataLengthError
    slave = Slave().start()
    try:
        b = _bridge()
        b.bring_up()
        t, pos = b.t, b.pos
        n_out, n_in = t.io_sizes(pos)
        good = b._safe_image()
        t.write_outputs(pos, good)
        inputs = t.read_inputs(pos)
        verdicts = {}
        for n in (0, n_out - 1, n_out + 1, n_out + n_in):
            try:
                t.write_outputs(pos, b'\xa5' * n)
                verdicts[n] = 'accepted'
            except ProcessDataLengthError as exc:
                verdicts[n] = f'refused: {exc}'
        res = {'sizes': [n_out, n_in], 'verdicts': verdicts,
               'inputs_unchanged': t.read_inputs(pos) == inputs,
               'outputs_unchanged': bytes(t._slave(pos).output) == good}
        t.write_outputs(pos, good)            # the right length still goes through
        res['wkc_after'] = t.exchange(0.01)
        res['expected_wkc'] = t.expected_wkc
        t.request_state(None, 1)
        t.close()
        return res
    finally:
        slave.stop()


def test_pysoem_transport_refuses_wrong_length_output_images():
    if REASON:
        pytest.skip(f'needs a private network namespace: {REASON}')
    with virtual_segment('sv_pdlen') as ns:
        r = subprocess.run(in_netns(ns, [sys.executable, __file__, 'probe']),
                           capture_output=True, text=True, timeout=90)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    assert r.returncode == 0 and lines, f'{r.stdout[-3000:]}\n{r.stderr[-3000:]}'
    res = json.loads(lines[-1][7:])
    n_out, n_in = res['sizes']
    assert (n_out, n_in) == (9, 19), res
    for n, verdict in res['verdicts'].items():
        assert verdict.startswith('refused') and f'{n} bytes, mapped {n_out}' in verdict, res
    assert res['inputs_unchanged'] and res['outputs_unchanged'], res
    assert res['wkc_after'] == res['expected_wkc'], res


if __name__ == '__main__' and sys.argv[1:] == ['probe']:
    print('RESULT ' + json.dumps(probe()), flush=True)
