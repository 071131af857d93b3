"""GilDemand: when the composed lockstep cycle steps aside for another thread."""

import threading
import time

from sea_vsic_ros.runtime.gil_demand import GilDemand

MS = 1_000_000


def test_nothing_wanted_before_any_work():
    assert not GilDemand().wanted(time.monotonic_ns(), 10 * MS)


def test_wanted_for_the_whole_of_a_long_callback_and_a_while_after():
    d = GilDemand()
    with d.working():
        time.sleep(0.03)                       # longer than the window after work
        assert d.wanted(time.monotonic_ns(), 10 * MS)
    end = time.monotonic_ns()
    assert d.wanted(end, 10 * MS)
    assert not d.wanted(end + 11 * MS, 10 * MS)


def test_mark_opens_the_window_after_a_short_callback():
    d = GilDemand()
    d.mark()
    now = time.monotonic_ns()
    assert d.wanted(now, 10 * MS) and not d.wanted(now + 11 * MS, 10 * MS)


def test_nested_and_concurrent_work_counts_until_the_last_one_ends():
    d = GilDemand()
    inside, release = threading.Event(), threading.Event()

    def other():
        with d.working():
            inside.set()
            release.wait(5)
    t = threading.Thread(target=other)
    t.start()
    assert inside.wait(5)
    with d.working():
        pass
    # this thread's work ended, the other's has not: still wanted, however long after
    assert d.wanted(time.monotonic_ns() + 10**12, 10 * MS)
    release.set()
    t.join(5)
    assert not d.wanted(time.monotonic_ns() + 11 * MS, 10 * MS)


def test_an_exception_in_the_callback_closes_its_work():
    d = GilDemand()
    try:
        with d.working():
            raise ValueError('refused')
    except ValueError:
        pass
    assert not d.wanted(time.monotonic_ns() + 11 * MS, 10 * MS)
