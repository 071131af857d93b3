"""Message trust on the loop topics: which stamps count, and who publishes.

The loop inputs are answers to plant states: ``reference/torque`` and
``controller/command`` carry the stamp of the state they answer. Anyone on the DDS
domain can publish on them (the PyPI Fast DDS has no security plug-ins, see the README),
so a receiving node admits a message only if its stamp could belong to the stream:

* not from the future: at most ``ahead_ns`` after the newest plant state the receiver
  knows (one forged message stamped 1000 s ahead would otherwise be the "freshest" input
  for ever, because every genuine one after it is older);
* not too old: at most ``max_age_ns`` before that state (the watchdog / input timeout);
* not behind the stream: never older than the newest message admitted, and a second,
  different value for the newest stamp does not replace the first.

A refused message is counted (the node's ``rejected_messages``, by reason) and dropped;
it never displaces the valid stream.

``PublisherWatch`` checks who publishes each loop topic (the graph's
``get_publishers_info_by_topic``) against the configured peer and warns, once per
intruder, when another node publishes there; diagnostics list them. It cannot tell the
messages apart: the rclpy wheels' ``MessageInfo`` has no publisher GID, and the events
executor does not deliver ``MessageInfo`` at all.

``MessageAuth`` (``trust.authenticate: enforce``, the default) tells them apart by
content: the loop peers share a secret key, and every loop message carries a MAC (keyed
BLAKE2b, 128 bits, 32 hex digits in ``header.frame_id``) of its topic and its whole
serialized content (stamp, names, values). A consumer drops and counts a message without
a valid MAC, and one older than the newest authenticated message of its topic (a replay),
before the stamp rules see it; so a forged message, whatever its stamp, never enters the
loop. The secret lives in a file readable only by its owner (mode 0600), never in a
parameter or a topic: anything on the DDS graph can be read by any process on the
domain, a 0600 file cannot be read by another user's process. (A process of the same
user can read it, and could equally ptrace the nodes: the defence is against other users
and other hosts on the domain.) ``trust.key_file`` names the file; empty (the default)
means ``default_key_file()``, ``$ROS_HOME/sea_vsic/session.key`` (``~/.ros`` without
ROS_HOME), which the first node to start creates (``find_or_create_key_file``), so nodes
started by hand on one host share a key with no set-up; the bring-up writes a new one
per session instead (``create_key_file``). Another host gets the key by copying the file
(``scp -p``, then ``chmod 600``). A key that cannot be read stops the node at start with
one line saying how to fix it (``KeyFileError`` -> ``startup.StartupError``). The same
key signs the joint guard's reserve/confirm requests (``nodes/guard_joint.py``) so a forged
confirmation is dropped instead of tripping the joint fault. Bags and observers still
read the topics (the MAC is an ordinary frame_id string). With ``trust.authenticate:
off`` nothing is signed or checked, and the stamp rules above are the whole defence: a
forged message at the genuine stamp that arrives first still counts once (the watch then
reports the intruder).
"""

from __future__ import annotations

import collections
import hmac
from hashlib import blake2b as _blake2b
import json
import os
import secrets
import stat
import struct
from typing import Callable, Iterable

from .. import param_schema as _schema
from . import contract as c
from .loopnode import loop_node_name


class StampGate:
    """Admission of one loop input by stamp (see the module docstring)."""

    def __init__(self, topic: str, ahead_ns: int, max_age_ns: int | None,
                 reject: Callable[[str, str], None], ordered: bool = True):
        self.topic = topic
        self.ordered = ordered                # apply the "not behind the stream" rules
        self.ahead_ns = int(ahead_ns)
        self.max_age_ns = None if max_age_ns is None else int(max_age_ns)
        self._reject = reject                 # the node's RejectCounter
        self.refused: collections.Counter = collections.Counter()
        self.newest: tuple[int, float] | None = None     # (stamp, value) last admitted

    def refuse(self, stamp_ns: int, value: float, now_ns: int | None) -> bool:
        """True (counted, to drop) if the message must not enter the loop. ``now_ns`` is
        the stamp of the newest plant state the receiver knows (None before the first:
        then only the order rules apply)."""
        why = kind = None
        if now_ns is not None and stamp_ns > now_ns + self.ahead_ns:
            kind, why = 'future', (f'stamp {(stamp_ns - now_ns) * 1e-6:.3f} ms after the '
                                   'newest plant state (from the future)')
        elif (now_ns is not None and self.max_age_ns is not None
              and stamp_ns < now_ns - self.max_age_ns):
            kind, why = 'old', (f'stamp {(now_ns - stamp_ns) * 1e-6:.3f} ms before the '
                                f'newest plant state (> {self.max_age_ns * 1e-6:g} ms)')
        elif self.ordered and self.newest is not None and stamp_ns < self.newest[0]:
            kind, why = 'behind', 'stamp older than the newest admitted message'
        elif (self.ordered and self.newest is not None and stamp_ns == self.newest[0]
              and value != self.newest[1]):
            kind, why = 'conflict', 'a second, different value for an admitted stamp'
        if why is None:
            if now_ns is not None:        # before any state, a stamp is not known good
                self.newest = (stamp_ns, value)
            return False
        self.refused[kind] += 1
        self._reject(self.topic, why)
        return True

    def report(self) -> dict:
        return {f'refused_{self.topic.replace("/", "_")}_{k}': n
                for k, n in sorted(self.refused.items())}


#: ``trust.authenticate`` values
AUTH_MODES = _schema.choices('trust.authenticate')
MAC_HEX = 32                              # 128-bit keyed BLAKE2b, in hex digits
KEY_BYTES = 32                            # what ``create_key_file`` writes (256 bits)
MIN_KEY_BYTES = 16
#: CDR (little endian) of ``header.frame_id``: the unsigned loop messages carry ''; the
#: signed ones a string of MAC_HEX digits. Both strings end 5 bytes past an 8-byte
#: boundary (4 + 1 and 4 + 33), so swapping one for the other shifts every later field
#: by 32 bytes and keeps its CDR alignment: the unsigned bytes are exactly the CDR that
#: ``contract.parse_*_cdr`` reads on its fast path.
_EMPTY_FRAME = struct.pack('<I', 1) + b'\x00'
_MAC_FRAME_LEN = struct.pack('<I', MAC_HEX + 1)
_FRAME_AT = 12                            # encapsulation (4) + header.stamp (8)
_SIGNED_TAIL = _FRAME_AT + 4 + MAC_HEX + 1


class KeyFileError(Exception):
    """The session key cannot be used: the cause, and the ``fix`` a user applies (the
    start-up error line, ``startup.StartupError``)."""

    def __init__(self, cause: str, fix: str):
        super().__init__(cause)
        self.fix = fix


#: where a node with ``trust.key_file`` empty finds (or creates) its key, under ROS_HOME
DEFAULT_KEY_PATH = ('sea_vsic', 'session.key')


def default_key_file(environ=os.environ) -> str:
    """``$ROS_HOME/sea_vsic/session.key`` (``~/.ros/sea_vsic/session.key`` without
    ROS_HOME, where ROS 2 keeps its own per-user files)."""
    home = environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    return os.path.join(home, *DEFAULT_KEY_PATH)


def create_key_file(path: str) -> str:
    """Write a new random session key to ``path`` (created 0600; an existing file is an
    error, so a key is never silently reused or widened). Returns ``path``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w', encoding='ascii') as fh:
        fh.write(secrets.token_hex(KEY_BYTES) + '\n')
    return path


def find_or_create_key_file(path: str) -> str:
    """``path`` if it exists, else a new key there (its directory created 0700). Nodes
    started together race for it: the key is written whole to a private temporary file
    and then hard-linked into place (atomic, and it fails if another node won), so no
    node ever reads a half-written key."""
    if os.path.lexists(path):
        return path
    directory = os.path.dirname(path) or '.'
    os.makedirs(directory, mode=0o700, exist_ok=True)
    tmp = os.path.join(directory, f'.{os.path.basename(path)}.{os.getpid()}.tmp')
    try:
        create_key_file(tmp)
        try:
            os.link(tmp, path)
        except FileExistsError:
            pass                              # another node created it first: use that one
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
    return path


def load_key(path: str) -> bytes:
    """The key in ``path``; ConfigError (naming the path; its ``fix`` says what to do)
    if the file is missing, not a regular file, readable or writable by anyone but its
    owner, owned by another user, or not at least MIN_KEY_BYTES of hex."""
    from ..config import ConfigError      # lazy: config imports the nodes' schema

    def error(cause, fix):
        exc = ConfigError(cause)
        exc.fix = fix
        return exc

    copy = (f'copy the key file of the suite\'s other host here (scp -p HOST:KEY {path}; '
            f'chmod 600 {path}), or name the key in trust.key_file, or set '
            'trust.authenticate: off')
    if not path:
        raise error('trust.authenticate is enforce but trust.key_file is empty',
                    'name the key file in trust.key_file')
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NOFOLLOW', 0))
    except OSError as exc:
        raise error(f'trust.key_file {path}: {exc.strerror}', copy) from exc
    with os.fdopen(fd, 'r', encoding='ascii', errors='replace') as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise error(f'trust.key_file {path}: not a regular file', copy)
        if st.st_mode & 0o077:
            raise error(f'trust.key_file {path}: mode {stat.S_IMODE(st.st_mode):04o} '
                        'lets other users read or change the key; it must be 0600 '
                        f'(chmod 600 {path})', f'chmod 600 {path}')
        if st.st_uid != os.getuid():
            raise error(f'trust.key_file {path}: owned by uid {st.st_uid}, not by '
                        f'this user ({os.getuid()})',
                        'run the node as the key\'s owner, or copy the key to a file of '
                        'your own with mode 0600 and name it in trust.key_file')
        text = fh.read().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b''
    if len(key) < MIN_KEY_BYTES:
        raise error(f'trust.key_file {path}: expected at least {2 * MIN_KEY_BYTES} '
                    'hex digits', f'{copy}; or delete {path} and start a node with '
                    'trust.key_file empty, which writes a new key')
    return key


def node_key(values) -> bytes:
    """The session key of a node with these parameter values: ``trust.key_file``, or
    with it empty the default place (created if missing); KeyFileError otherwise."""
    from ..config import ConfigError      # lazy: as in load_key
    path = values.get('trust.key_file', '')
    if not path:
        path = default_key_file()
        try:
            find_or_create_key_file(path)
        except OSError as exc:
            raise KeyFileError(
                f'cannot create the session key {path}: {exc.strerror}',
                'set ROS_HOME to a directory of yours, or name a key file in '
                'trust.key_file') from exc
    try:
        return load_key(path)
    except ConfigError as exc:
        raise KeyFileError(str(exc), getattr(exc, 'fix', 'correct trust.key_file')) from exc


class MessageAuth:
    """MAC of the loop messages and of the joint guard's requests (module docstring).

    ``MessageAuth.of(node)`` is the node's instance (None with ``trust.authenticate:
    off``). ``signed(pub, topic)`` wraps a publisher so that each serialized message it
    sends carries the MAC; ``verified(topic, callback)`` wraps a raw subscription's
    callback so that it sees only authenticated messages, as the unsigned CDR. Refused
    messages go to the node's ``rejected_msgs`` (by reason) and ``refused``."""

    def __init__(self, key: bytes, namespace: str = '/', reject=None):
        self._key = bytes(key)
        self._ns = namespace.rstrip('/')
        self._reject = reject or (lambda topic, why: None)
        self.refused: collections.Counter = collections.Counter()
        self.signed_messages = 0

    @classmethod
    def of(cls, node) -> 'MessageAuth | None':
        if hasattr(node, 'trust_auth'):
            return node.trust_auth
        v = node.params.values
        auth = None
        if v.get('trust.authenticate', 'enforce') == 'enforce':
            try:
                key = node_key(v)
            except KeyFileError as exc:
                from ..startup import StartupError   # lazy: only on this error path
                raise StartupError(str(exc), exc.fix) from None
            auth = cls(key, node.get_namespace(), node.rejected_msgs)
        node.trust_auth = auth
        return auth

    def full(self, topic: str) -> str:
        return topic if topic.startswith('/') else f'{self._ns}/{topic}'

    def mac(self, name: bytes, payload: bytes) -> bytes:
        # keyed BLAKE2b (RFC 7693's MAC mode): one C call, about half the cost of
        # HMAC-SHA256's two hash passes, and as a keyed PRF it needs no HMAC construction
        return _blake2b(name + b'\x00' + payload, key=self._key,
                        digest_size=MAC_HEX // 2).hexdigest().encode()

    # -- loop messages ---------------------------------------------------------------
    def sign(self, name: bytes, cdr: bytes) -> bytes:
        """The signed CDR of an unsigned loop message (frame_id '') of topic ``name``."""
        if cdr[_FRAME_AT:_FRAME_AT + 5] != _EMPTY_FRAME:
            raise ValueError('only messages with an empty frame_id can be signed')
        self.signed_messages += 1
        return b''.join((cdr[:_FRAME_AT], _MAC_FRAME_LEN, self.mac(name, cdr), b'\x00',
                         cdr[_FRAME_AT + 5:]))

    def unsigned(self, name: bytes, data: bytes) -> tuple[bytes | None, str]:
        """(the unsigned CDR, '') of an authenticated message, else (None, why)."""
        if (len(data) < _SIGNED_TAIL or data[_FRAME_AT:_FRAME_AT + 4] != _MAC_FRAME_LEN
                or data[_SIGNED_TAIL - 1] != 0 or data[:2] != b'\x00\x01'):
            return None, 'unauthenticated (no MAC in header.frame_id)'
        cdr = b''.join((data[:_FRAME_AT], _EMPTY_FRAME, data[_SIGNED_TAIL:]))
        if not hmac.compare_digest(data[_FRAME_AT + 4:_SIGNED_TAIL - 1], self.mac(name, cdr)):
            return None, 'unauthenticated (wrong MAC)'
        return cdr, ''

    def signed(self, pub, topic: str):
        return SignedPublisher(pub, self, self.full(topic).encode())

    def verified(self, topic: str, callback: Callable[[bytes], None]):
        """``callback`` of the authenticated messages of ``topic`` (unsigned CDR), in
        stamp order: a message older than the newest authenticated one (a recorded
        genuine message sent again) is refused as replayed; the same stamp again (a
        lockstep re-send) passes."""
        name = self.full(topic).encode()
        newest = [None]
        unpack_stamp = struct.Struct('<iI').unpack_from

        def on_message(data: bytes):
            cdr, why = self.unsigned(name, data)
            if cdr is None:
                kind = 'no_mac' if 'no MAC' in why else 'bad_mac'
            else:
                sec, nsec = unpack_stamp(cdr, 4)
                stamp = sec * 1_000_000_000 + nsec
                if newest[0] is not None and stamp < newest[0]:
                    cdr, kind, why = None, 'replayed', ('authenticated but older than the '
                                                        'newest one (replayed)')
                else:
                    newest[0] = stamp
            if cdr is None:
                self.refused[f'{topic}: {kind}'] += 1
                self._reject(topic, why)
                return
            callback(cdr)
        return on_message

    # -- joint guard requests --------------------------------------------------------
    def request_mac(self, service: str, values: dict, seq, mode) -> str:
        """MAC of a reserve/confirm request: the service, the values (sorted; floats by
        repr, exact), the sequence number and the guard mode."""
        body = json.dumps([service, sorted(values.items()), seq, mode],
                          separators=(',', ':')).encode()
        return self.mac(b'srv', body).decode()

    def request_ok(self, service: str, values: dict, seq, mode, mac) -> bool:
        ok = isinstance(mac, str) and hmac.compare_digest(
            mac.encode(), self.request_mac(service, values, seq, mode).encode())
        if not ok:
            self.refused[f'{service}: unauthenticated'] += 1
        return ok

    def report(self) -> dict:
        out = {'trust_authenticate': 'enforce',
               'authenticated_messages_signed': self.signed_messages}
        out.update({f'unauthenticated_{k}': n for k, n in sorted(self.refused.items())})
        return out


class SignedPublisher:
    """A loop publisher whose serialized messages leave with their MAC (``MessageAuth``)."""

    __slots__ = ('_pub', '_auth', '_name')

    def __init__(self, pub, auth: MessageAuth, name: bytes):
        self._pub, self._auth, self._name = pub, auth, name

    def publish(self, msg):
        self._pub.publish(self._auth.sign(self._name, msg) if isinstance(msg, bytes)
                          else msg)

    def __getattr__(self, name):
        return getattr(self._pub, name)


def signed_output(node, pub, topic: str):
    """``pub`` as the node publishes its loop output: signed under
    ``trust.authenticate: enforce``, else unchanged."""
    auth = MessageAuth.of(node)
    return pub if auth is None else auth.signed(pub, topic)


def verified_input(node, topic: str, callback: Callable[[bytes], None]):
    """``callback`` as a raw loop subscription's: only authenticated messages under
    ``trust.authenticate: enforce``, else unchanged."""
    auth = MessageAuth.of(node)
    return callback if auth is None else auth.verified(topic, callback)


class PublisherWatch:
    """Warns when a loop topic has a publisher other than the configured peer.

    ``expected`` maps a topic (relative to the node's namespace) to the node names
    allowed to publish it; a publisher matches when its node name is one of them or the
    hidden loop node of one of them (``loopnode.loop_node_name``, e.g.
    ``_reference_generator_loop``) and it is in the same namespace.
    """

    def __init__(self, node, expected: dict[str, Iterable[str]], period_s: float = 1.0):
        self._node = node
        self.expected = {t: tuple(n) for t, n in expected.items()}
        self.unexpected: dict[str, list[str]] = {}
        self._warned: set[tuple[str, str]] = set()
        self._timer = node.create_timer(period_s, self.poll)
        # LoopNode diagnostics show every watch of the node (and WARN while one reports)
        if not hasattr(node, 'publisher_watches'):
            node.publisher_watches = []
        node.publisher_watches.append(self)

    def _allowed(self, name: str, ns: str, allowed: tuple[str, ...]) -> bool:
        own_ns = self._node.get_namespace()
        return ns == own_ns and any(name in (a, loop_node_name(a)) for a in allowed)

    def poll(self):
        ns = self._node.get_namespace().rstrip('/')
        for topic, allowed in self.expected.items():
            full = topic if topic.startswith('/') else f'{ns}/{topic}'
            try:
                infos = self._node.get_publishers_info_by_topic(full)
            except Exception:  # noqa: BLE001 - graph not available while shutting down
                return
            bad = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos
                          if not self._allowed(i.node_name, i.node_namespace, allowed)})
            if bad:
                self.unexpected[topic] = bad
                for who in bad:
                    if (topic, who) not in self._warned:
                        self._warned.add((topic, who))
                        authenticated = getattr(self._node, 'trust_auth', None)
                        self._node.get_logger().warning(
                            f'{full} has an unexpected publisher {who} (only '
                            f'{", ".join(allowed)} may drive it); ' + (
                                'its messages are dropped unless they carry the session '
                                'MAC' if authenticated else
                                'its messages pass only the stamp checks '
                                '(trust.authenticate is off)'))
            else:
                self.unexpected.pop(topic, None)

    def report(self) -> dict:
        if not self.unexpected:
            return {}
        return {'unexpected_publishers': '; '.join(f'{t}: {", ".join(w)}'
                                                   for t, w in self.unexpected.items())}


def guard_command_input(node, ahead_ns: int, max_age_ns: int | None,
                        ordered: bool = True) -> StampGate:
    """The plant side's ``controller/command`` input (simulator and EtherCAT bridge): the
    controller is the only expected publisher; returns the stamp gate (``refuse`` with the
    newest state stamp the plant published, or its stamp clock). ``ordered=False`` leaves
    old commands to the receiver's own check (the bridge counts them as
    ``old_commands`` and its stale-command watchdog trips)."""
    MessageAuth.of(node)                   # a bad trust.key_file stops the start here
    PublisherWatch(node, {c.COMMAND_TOPIC: (c.CONTROLLER_NODE,)})
    return StampGate(c.COMMAND_TOPIC, ahead_ns, max_age_ns, node.rejected_msgs, ordered)
