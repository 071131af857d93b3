"""PDO packing, scaling, length checks, remapping sequence and the slave config loader."""

import math
import struct
from pathlib import Path

import pytest

from sea_vsic_ros.ethercat.pdo import Channel, Pdo, PdoError, PdoLayout, remap_sequence
from sea_vsic_ros.ethercat.slave_config import (SlaveConfigError, load_slave_config,
                                                parse_slave_config)

ROOT = Path(__file__).resolve().parents[3]
MAIN_CFG = ROOT / 'config' / 'ethercat' / 'sea_pedal_drive.yaml'
EE_CFG = ROOT / 'config' / 'ethercat' / 'sea_pedal_drive_ee_encoder.yaml'


def _layout():
    return PdoLayout([Pdo(0x1600, (
        Channel(0x6040, 0, 'uint16', 'control_word'),
        Channel(0x6060, 0, 'int8', 'mode_of_operation', default=10),
        Channel(0x6071, 0, 'int16', 'effort', factor=2000.0),
        Channel(0x60FF, 0, 'int32', 'velocity', factor=1000.0, offset=5.0),
        Channel(0x2010, 0, 'real32', None, default=0.25),
    ))])


def test_pack_layout_scaling_and_defaults():
    lay = _layout()
    assert lay.size == 2 + 1 + 2 + 4 + 4
    data = lay.pack({'control_word': 0x0F, 'effort': 0.0123, 'velocity': -1.5})
    cw, mode, tq, vel, extra = struct.unpack('<HbhIf'.replace('I', 'i'), data)
    assert cw == 0x0F and mode == 10                  # default used when not given
    assert tq == round(2000 * 0.0123)                 # raw = factor * value + offset
    assert vel == round(1000 * -1.5 + 5.0)
    assert extra == pytest.approx(0.25)


def test_saturation_and_non_finite_are_counted_never_packed():
    lay = _layout()
    data = lay.pack({'effort': 100.0, 'velocity': float('nan'), 'control_word': -3})
    _, _, tq, vel, _ = struct.unpack('<Hbhif', data)
    assert tq == 32767                                # int16 saturates
    assert vel == 0                                   # NaN -> channel default (0)
    assert lay.stats.saturated == 2 and lay.stats.non_finite == 1


def test_unpack_scaling_roundtrip_and_length_check():
    lay = PdoLayout([Pdo(0x1A00, (Channel(0x6064, 0, 'int32', 'position', factor=1e-3,
                                          offset=0.5),
                                  Channel(0x6041, 0, 'uint16', 'status_word')))])
    raw = struct.pack('<iH', -2000, 0x0237)
    v = lay.unpack(raw)
    assert v['position'] == pytest.approx(-2.0 + 0.5) and v['status_word'] == 0x0237
    for bad in (raw[:-1], raw + b'\x00'):
        with pytest.raises(PdoError, match='bytes'):
            lay.unpack(bad)
    assert lay.stats.length_errors == 2


def test_bad_channels_rejected():
    with pytest.raises(PdoError, match='type'):
        Channel(0x6040, 0, 'bool', 'x')
    with pytest.raises(PdoError, match='factor'):
        Channel(0x6040, 0, 'int16', 'x', factor=0.0)
    with pytest.raises(PdoError, match='twice'):
        PdoLayout([Pdo(0x1600, (Channel(1, 0, 'int8', 'a'), Channel(2, 0, 'int8', 'a')))])
    with pytest.raises(PdoError, match='no channel'):
        _layout().pack({'position': 1.0})


def test_remap_sequence_follows_cia301_order():
    pdo = Pdo(0x1601, (Channel(0x6040, 0, 'uint16'), Channel(0x6071, 0, 'int16')))
    seq = [(w.index, w.sub_index, w.value) for w in remap_sequence(0x1C12, (pdo,))]
    assert seq == [(0x1C12, 0, 0), (0x1601, 0, 0), (0x1601, 1, 0x60400010),
                   (0x1601, 2, 0x60710010), (0x1601, 0, 2), (0x1C12, 1, 0x1601),
                   (0x1C12, 0, 1)]


def test_project_slave_configs_load():
    cfg = load_slave_config(MAIN_CFG)
    assert (cfg.vendor_id, cfg.product_id) == (0xDE5, 0x5EA40201)
    assert cfg.outputs.size == 9 and cfg.inputs.size == 19
    assert cfg.output_watchdog and cfg.sm_watchdog_ms == 100.0
    scale = cfg.inputs.channels[cfg.inputs.by_interface['position']].factor
    assert scale == pytest.approx(2 * math.pi / 8192)
    ee = load_slave_config(EE_CFG)
    assert ee.rpdo[0].index == 0x1601 and 'end_effector_position' in ee.inputs.by_interface
    assert ee.auto_fault_reset is True


def _doc():
    import yaml
    return yaml.safe_load(MAIN_CFG.read_text())


@pytest.mark.parametrize('mutate, match', [
    (lambda d: d.pop('vendor_id'), 'missing'),
    (lambda d: d.update(bogus=1), 'unknown keys'),
    (lambda d: d['rpdo'][0]['channels'].pop(0), 'control_word'),
    (lambda d: d['tpdo'][0]['channels'].pop(-1), 'spring_deflection'),
    (lambda d: d['rpdo'][0]['channels'][2].update(type='float'), 'type'),
    (lambda d: d['sm'][2].update(watchdog='on'), 'watchdog'),
    (lambda d: d['sdo'][0].update(value='x'), 'integer'),
    (lambda d: d.update(sm_watchdog_ms=0), 'sm_watchdog_ms'),
    (lambda d: d['tpdo'][0]['channels'][0].update(state_interface='torque_sensor'),
     'unknown state_interface'),
])
def test_slave_config_errors_are_explicit(mutate, match):
    doc = _doc()
    mutate(doc)
    with pytest.raises(SlaveConfigError, match=match):
        parse_slave_config(doc)


def test_startup_writes_are_sdo_list_then_remap():
    cfg = load_slave_config(MAIN_CFG)
    writes = cfg.startup_writes()
    assert [(w.index, w.sub_index) for w in writes[:3]] == [(0x6076, 0), (0x6072, 0),
                                                             (0x2010, 0)]
    assert writes[2].encode() == struct.pack('<f', 0.0576)
    assert (writes[3].index, writes[3].sub_index, writes[3].value) == (0x1C12, 0, 0)
    assert (writes[-1].index, writes[-1].value) == (0x1C13, 1)
