"""Checks on the network port before the EtherCAT master opens it (no frame is sent).

EtherCAT frames are layer-2 broadcasts: on the wrong port they reach every switch and
host of that network. An EtherCAT port normally has no IP address and no route, so an
interface with a global IPv4/IPv6 address or the default route (or the loopback) is
taken for a LAN port and refused, unless the user overrides it
(``ethercat.allow_addressed_interface``). All checks read the kernel's tables (rtnetlink,
/proc/net, /sys/class/net); none sends anything. ROS-free; Linux only.
"""

from __future__ import annotations

import errno
import ipaddress
import os
import socket
import struct

from ..startup import StartupError

ETH_P_ECAT = 0x88A4
FIND_PORT = ("set ethercat.interface to the port the drive's cable is in "
             "('ip link' lists the interfaces; the EtherCAT port is the one whose link "
             "goes UP when the drive is powered, and it has no IP address)")
OVERRIDE = ('unplug the LAN from that port and remove its address and routes, or, if '
            'this really is the EtherCAT segment, set ethercat.allow_addressed_interface: true')

_RTM_GETADDR, _NLMSG_DONE, _NLMSG_ERROR = 22, 3, 2
_NLM_F_REQUEST_DUMP = 0x1 | 0x300
_IFA_ADDRESS, _IFA_LOCAL = 1, 2
_RT_SCOPE_UNIVERSE = 0
IFF_LOOPBACK = 0x8
_RTF_UP, _RTF_REJECT = 0x0001, 0x0200


def interface_addresses() -> list[tuple[int, str, int]]:
    """(interface index, address, scope) of every IPv4/IPv6 address (rtnetlink dump)."""
    out = []
    with socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, socket.NETLINK_ROUTE) as s:
        s.settimeout(2.0)
        req = struct.pack('=IHHII', 16 + 8, _RTM_GETADDR, _NLM_F_REQUEST_DUMP, 1, 0) + \
            struct.pack('=BBBBI', socket.AF_UNSPEC, 0, 0, 0, 0)
        s.send(req)
        while True:
            data = s.recv(65536)
            off = 0
            while off + 16 <= len(data):
                length, kind = struct.unpack_from('=IH', data, off)
                if length < 16:
                    return out
                if kind == _NLMSG_DONE:
                    return out
                if kind == _NLMSG_ERROR:
                    code = -struct.unpack_from('=i', data, off + 16)[0]
                    raise OSError(code, f'rtnetlink address dump: {os.strerror(code)}')
                family, _plen, _flags, scope, index = struct.unpack_from('=BBBBI', data,
                                                                           off + 16)
                attrs = {}
                a = off + 24
                while a + 4 <= off + length:
                    alen, atype = struct.unpack_from('=HH', data, a)
                    if alen < 4:
                        break
                    attrs[atype] = data[a + 4:a + alen]
                    a += (alen + 3) & ~3
                raw = attrs.get(_IFA_LOCAL) or attrs.get(_IFA_ADDRESS)
                if raw is not None and family in (socket.AF_INET, socket.AF_INET6):
                    out.append((index, str(ipaddress.ip_address(raw)), scope))
                off += (length + 3) & ~3


def _routes(flags: int) -> bool:
    # up and not a reject route (the kernel keeps an 'unreachable ::/0' on lo)
    return bool(flags & _RTF_UP) and not flags & _RTF_REJECT


def default_route_families(ifname: str) -> list[str]:
    """'IPv4' / 'IPv6' for each default route (0.0.0.0/0, ::/0) that leaves via ifname."""
    fams = []
    try:
        with open('/proc/net/route') as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if len(cols) >= 8 and cols[0] == ifname and cols[1] == '00000000' \
                        and cols[7] == '00000000' and _routes(int(cols[3], 16)):
                    fams.append('IPv4')
                    break
    except FileNotFoundError:
        pass
    try:
        with open('/proc/net/ipv6_route') as f:
            for line in f:
                cols = line.split()
                if len(cols) >= 10 and cols[9] == ifname and cols[0] == '0' * 32 \
                        and cols[1] == '00' and _routes(int(cols[8], 16)):
                    fams.append('IPv6')
                    break
    except FileNotFoundError:
        pass
    return fams


def interface_problems(ifname: str) -> list[str]:
    """Why ``ifname`` looks like a LAN port rather than an EtherCAT port ([] = none).
    Raises StartupError when there is no such interface."""
    try:
        index = socket.if_nametoindex(ifname)
    except OSError:
        names = ', '.join(n for _, n in socket.if_nameindex()) or 'none'
        raise StartupError(f'ethercat.interface {ifname!r}: no such network interface '
                           f'here (interfaces: {names})', FIND_PORT) from None
    problems = []
    try:
        with open(f'/sys/class/net/{ifname}/flags') as f:
            if int(f.read().strip(), 16) & IFF_LOOPBACK:
                problems.append('it is the loopback interface')
    except (OSError, ValueError):
        pass
    for idx, addr, scope in interface_addresses():
        if idx == index and scope == _RT_SCOPE_UNIVERSE:
            fam = 'IPv6' if ':' in addr else 'IPv4'
            problems.append(f'it has the global {fam} address {addr}')
    for fam in default_route_families(ifname):
        problems.append(f'it carries the {fam} default route')
    return problems


def check_port(ifname: str, allow_addressed: bool = False) -> str | None:
    """Refuse (StartupError) an empty name, a missing interface, or one that looks like
    a LAN unless ``allow_addressed``; returns the warning to log when overridden."""
    if not ifname:
        raise StartupError('ethercat.interface is empty: the bridge has no default port',
                           FIND_PORT + ', e.g. -p ethercat.interface:=enp3s0')
    problems = interface_problems(ifname)
    if not problems:
        return None
    what = f'ethercat.interface {ifname!r} does not look like an EtherCAT port ' \
           f'(refused: {"; ".join(problems)})'
    if not allow_addressed:
        raise StartupError(f'{what}: EtherCAT broadcasts would reach that network', OVERRIDE)
    return f'{what}: ethercat.allow_addressed_interface is true, using it anyway'


def check_raw_socket(ifname: str) -> None:
    """A raw (AF_PACKET) socket can be opened: the master needs one. Opening sends
    nothing; the socket is closed at once."""
    try:
        socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ECAT)).close()
    except PermissionError:
        raise StartupError(
            f'no permission to open a raw socket on {ifname!r} (the EtherCAT master sends '
            'raw Ethernet frames)',
            'run the bridge as root, or give the Python interpreter the capability: '
            'sudo setcap cap_net_raw,cap_net_admin+ep "$(readlink -f "$(which python3)")"'
        ) from None
    except OSError as exc:
        if exc.errno in (errno.EPERM, errno.EACCES):
            raise StartupError(f'no permission to open a raw socket on {ifname!r}',
                               'run the bridge as root or with CAP_NET_RAW') from None
        raise
