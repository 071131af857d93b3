"""Run the soft slave on a raw AF_PACKET socket:  python -m sea_vsic_ros.ethercat.soft_slave IFACE

Meant for the far end of a veth pair inside a network namespace the caller created
(frames never leave it). Prints ``READY <iface>`` on stdout once the socket is bound.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import sys
import time

from .drive import SeaDrive, SeaPedalModel
from .esc import ETH_P_ECAT, SoftEsc


def serve(iface: str, *, amplitude: float, frequency: float, tick: float = 0.0005,
          drop_mailbox_replies: int = 0, stop=lambda: False) -> None:
    """Answer frames on ``iface`` until ``stop()``. ``drop_mailbox_replies``: the first n
    replies that emptied the read mailbox are not sent (a lost frame, for the test of
    the master's mailbox repeat request)."""
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ECAT))
    sock.bind((iface, ETH_P_ECAT))
    sock.settimeout(tick)
    model = SeaPedalModel()
    model.amplitude, model.frequency = amplitude, frequency
    esc = SoftEsc(SeaDrive(model))
    print(f'READY {iface}', flush=True)
    while not stop():
        try:
            frame = sock.recv(2048)
        except socket.timeout:
            frame = None
        except OSError:  # link down: keep the device alive, retry
            time.sleep(tick)
            frame = None
        if frame:
            reply = esc.handle_frame(frame)
            if reply is not None and esc.mailbox_emptied and drop_mailbox_replies > 0:
                drop_mailbox_replies -= 1
                esc.log('dropped the reply that emptied the read mailbox (test fault)')
                reply = None
            if reply is not None:
                try:
                    sock.send(reply)
                except OSError:
                    pass
        esc.tick()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('iface')
    ap.add_argument('--amplitude', type=float, default=0.05,
                    help='operator motion amplitude at the pedal [rad]')
    ap.add_argument('--frequency', type=float, default=0.5, help='operator motion [Hz]')
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='SCHED_FIFO priority of the slave process (0 = normal scheduling)')
    ap.add_argument('--drop-mailbox-replies', type=int, default=0,
                    help='lose the first N replies that emptied the read mailbox (test)')
    args = ap.parse_args(argv)
    if args.rt_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except OSError as exc:
            print(f'[soft_slave] no real-time priority: {exc}', file=sys.stderr)
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(1))
    signal.signal(signal.SIGINT, lambda *_: stopping.append(1))
    serve(args.iface, amplitude=args.amplitude, frequency=args.frequency,
          drop_mailbox_replies=args.drop_mailbox_replies, stop=lambda: bool(stopping))
    return 0


if __name__ == '__main__':
    sys.exit(main())
