"""The composed suite's spare bag writer (``runtime.spare_writer``): when the command
line asks for a recording from sample 0, and what a spare is worth (ROS-free)."""

from __future__ import annotations

import os
import sys
import time

import pytest

from sea_vsic_ros.runtime import spare_writer as sw


def _file(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_a_parameter_on_the_command_line():
    assert sw.records_from_start(['sea_suite', '--ros-args', '-p', 'record.path:=/tmp/b'])
    assert sw.records_from_start(['x', '--ros-args', '--param', "plant_sim:record.path:='b'"])
    assert not sw.records_from_start(['x', '--ros-args', '-p', 'record.path:='])
    assert not sw.records_from_start(['x', '--ros-args', '-p', 'record.storage:=mcap'])
    assert not sw.records_from_start(['x', '-p', 'record.path:=/tmp/b'])   # not node args


@pytest.mark.parametrize('section', ['/**', '/**/plant_sim', 'plant_sim', '/sea/plant_sim'])
def test_a_params_file_section_that_reaches_the_plant(tmp_path, section):
    nested = _file(tmp_path, 'a.yaml', f'{section}:\n  ros__parameters:\n'
                                        '    record:\n      path: /tmp/bag\n')
    flat = _file(tmp_path, 'b.yaml', f'{section}:\n  ros__parameters:\n'
                                      '    record.path: /tmp/bag\n')
    for f in (nested, flat):
        assert sw.records_from_start(['x', '--ros-args', '--params-file', f])


def test_what_does_not_record(tmp_path):
    other = _file(tmp_path, 'o.yaml', '/**/vsic_controller:\n  ros__parameters:\n'
                                      '    record:\n      path: /tmp/bag\n')
    empty = _file(tmp_path, 'e.yaml', '/**:\n  ros__parameters:\n    record:\n      path: ""\n')
    broken = _file(tmp_path, 'x.yaml', '/**: [unclosed\n')
    for f in (other, empty, broken, str(tmp_path / 'missing.yaml')):
        assert not sw.records_from_start(['x', '--ros-args', '--params-file', f]), f
    # the later file wins, as in rcl: a set path, then an empty one
    setp = _file(tmp_path, 's.yaml', '/**:\n  ros__parameters:\n    record:\n      path: b\n')
    assert not sw.records_from_start(['x', '--ros-args', '--params-file', setp,
                                      '--params-file', empty])
    assert sw.records_from_start(['x', '--ros-args', '--params-file', empty,
                                  '--params-file', setp])


def test_the_spare_is_taken_once_and_ends_with_its_pipe():
    assert sw.take() is None
    assert not sw.start_if_recording(['x', '--ros-args'])
    assert sw.start_if_recording(['x', '--ros-args', '-p', 'record.path:=b'])
    proc = sw.take()
    assert proc is not None and proc.poll() is None
    assert sw.take() is None                       # once
    proc.stdin.close()                             # the suite is gone
    assert proc.wait(timeout=30) == 0
    proc.stdout.close()
    proc.stderr.close()
