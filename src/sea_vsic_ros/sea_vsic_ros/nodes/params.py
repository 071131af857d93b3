"""Declared parameters with descriptors, validated and staged for a cycle boundary.

``ParamSpec`` describes one ROS parameter (type, default, range, unit, read-only).
``ParameterManager`` owns a node's parameters:

1. it registers the on-set-parameters callback BEFORE declaring anything, so values
   from a params file go through the same checks as run-time changes;
2. integer values in a params file for a double parameter (``kp: 10``) are accepted as
   doubles (rclpy would otherwise refuse to start);
3. after declaration the whole set is validated once by the node's ``validate`` hook
   (cross-parameter rules); a bad file is a clear exception at start-up;
4. at run time each SetParameters / SetParametersAtomically request is checked against
   the *accepted* values (descriptor type/range by rclpy, then the node's ``validate``:
   model rules, passivity guard); a rejection carries a reason and changes nothing;
5. accepted values are staged; the loop calls ``take_staged()`` at a cycle boundary and
   applies the whole staged set at once, so a cycle never sees half of a request.

rclpy semantics worth knowing: SetParameters validates and applies each name on its own
(so one bad name does not block the others); SetParametersAtomically is all-or-nothing.
Either way everything accepted between two cycles takes effect at the same cycle.
"""

from __future__ import annotations

import contextlib
import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.parameter import Parameter

_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
}
BIG = 1.0e9  # a bound at or beyond +-BIG means "unbounded": the descriptor says +-inf
#: appended to the description of a parameter the passivity guard checks
GUARDED_NOTE = ('; the passivity guard (passivity_guard: enforce) admits only the passive '
                'part of this range, and a rejected change names the largest/smallest '
                'passive value')


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter. ``unit`` and ``symbol`` go into the description."""

    name: str
    default: Any
    kind: str                      # 'double' | 'int' | 'bool' | 'string'
    description: str
    unit: str = '-'
    lo: float | None = None        # inclusive range for double/int
    hi: float | None = None
    choices: tuple[str, ...] = ()  # for strings
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.unit and self.unit != '-':
            text += f' [{self.unit}]'
        if self.choices:
            text += f'; one of {", ".join(self.choices)}'
        if self.read_only:
            text += '; read-only (restart the node to change)'
        d = ParameterDescriptor(type=_TYPES[self.kind], description=text,
                                read_only=self.read_only)
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if self.kind == 'double' and (self.lo is not None or self.hi is not None):
            # the real domain: an open side is +-inf (rclpy compares with it; finite
            # values are still required by the set callback)
            lo = -math.inf if self.lo is None or self.lo <= -BIG else float(self.lo)
            hi = math.inf if self.hi is None or self.hi >= BIG else float(self.hi)
            if math.isfinite(lo) or math.isfinite(hi):
                d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi,
                                                             step=0.0)]
        elif self.kind == 'int' and (self.lo is not None or self.hi is not None):
            d.integer_range = [IntegerRange(
                from_value=int(-2**62 if self.lo is None else self.lo),
                to_value=int(2**62 if self.hi is None else self.hi), step=1)]
        return d


#: the bare words YAML 1.1 reads as a bool. ros2param parses every value it sets or
#: loads as YAML, and rcl a params file's values, so ``mode off`` (or the dump's
#: quoted ``'off'``, loaded back) reaches the node as the bool false
_YAML_BOOL_WORDS = {False: ('off', 'no', 'false', 'n'), True: ('on', 'yes', 'true', 'y')}


def yaml_bool_choice(spec: ParamSpec, value: Any) -> str | None:
    """The one choice of a string parameter that a YAML bool stands for, else None."""
    if spec.kind != 'string' or not isinstance(value, bool):
        return None
    words = [c for c in spec.choices if c.lower() in _YAML_BOOL_WORDS[value]]
    return words[0] if len(words) == 1 else None


def replace_spec(specs: Sequence[ParamSpec], name: str, **changes) -> list[ParamSpec]:
    import dataclasses
    return [dataclasses.replace(s, **changes) if s.name == name else s for s in specs]


class RejectedChange(Exception):
    """Raised by a validate hook; its message is the rejection reason sent to the caller."""


Validator = Callable[[dict, frozenset], None]


class ParameterManager:
    """Parameters of one node: declare, validate, stage, apply at a cycle boundary.

    ``validate(candidate_flat, changed_names)`` raises RejectedChange(reason) or any
    ValueError (ConfigError) to refuse; it is called with the full candidate set.
    """

    def __init__(self, node, specs: Iterable[ParamSpec], validate: Validator):
        self._node = node
        self.specs = {s.name: s for s in specs}
        self._validate = validate
        self._lock = threading.Lock()
        self._declaring = True
        self._staged: dict[str, Any] = {}
        self.rejected = 0
        self.last_rejection = ''
        self.accepted_changes = 0
        # a tag the validate hook may give the set it accepts (the joint guard's
        # reservation number); ``applied_tag`` is the tag of the set in force
        self.tag = None
        self._accepted_tag = None
        self.applied_tag = None
        #: held from validation to commit; the composed loop shares one between the
        #: controller and the reference generator (their single staging point)
        self.joint_lock = contextlib.nullcontext()
        # 1. callback first, so file values cannot bypass it
        node.add_on_set_parameters_callback(self._on_set)
        node.add_pre_set_parameters_callback(self._yaml_words)
        # 2. ints in files for doubles; a bare off / on for a choice of that name
        overrides = getattr(node, '_parameter_overrides', {})
        for name, spec in self.specs.items():
            p = overrides.get(name)
            if p is not None and spec.kind == 'double' and p.type_ == Parameter.Type.INTEGER:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(p.value))
            elif p is not None and p.type_ == Parameter.Type.BOOL:
                word = yaml_bool_choice(spec, p.value)
                if word is not None:
                    overrides[name] = Parameter(name, Parameter.Type.STRING, word)
        # 3. declare; then the params files must not say anything this node cannot take
        node.declare_parameters('', [(s.name, s.default, s.descriptor())
                                     for s in self.specs.values()])
        self._check_params_files(node)
        # an unknown name in a request is named in the rejection (rclpy's own check
        # consumes its generator before listing it: "undeclared parameter(s): []")
        node._check_undeclared_parameters = self._check_undeclared
        self._accepted = {name: node.get_parameter(name).value for name in self.specs}
        self._declaring = False
        self._validate(dict(self._accepted), frozenset(self.specs))  # whole-file check
        self._applied = dict(self._accepted)

    # -- start-up: the params files -------------------------------------------------------
    def _check_params_files(self, node, argv: Sequence[str] | None = None):
        """Unknown keys in this node's own sections, duplicate keys: a ConfigError at start
        (nothing silently ignored); a section named after the node that matches no node:
        a warning. The files are the ``--params-file`` arguments of the process."""
        import sys
        from ..config import ConfigError, check_params_files
        argv = list(sys.argv if argv is None else argv)
        files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']
        if not files:
            return
        errors, warnings = check_params_files(files, node.get_fully_qualified_name(),
                                              node._parameters)
        for w in warnings:
            node.get_logger().warning(w)
        if errors:
            raise ConfigError('params file refused: ' + '; '.join(errors))

    def _check_undeclared(self, parameter_list):
        import difflib
        from rclpy.exceptions import ParameterNotDeclaredException
        known = self._node._parameters
        unknown = [p.name for p in parameter_list if p.name not in known]
        if not unknown:
            return
        named = []
        for name in unknown:
            close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
            named.append(f'{name} (not a parameter of {self._node.get_fully_qualified_name()}'
                         + (f'; did you mean {close[0]}?)' if close else ')'))
        self.rejected += 1
        self.last_rejection = 'undeclared: ' + ', '.join(named)
        self._node.get_logger().warning(f'parameter change rejected: {self.last_rejection}')
        raise ParameterNotDeclaredException(named)

    # -- values ------------------------------------------------------------------------
    @property
    def values(self) -> dict[str, Any]:
        """The values in effect in the loop (applied at the last cycle boundary)."""
        return dict(self._applied)

    @property
    def accepted(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._accepted)

    def take_staged(self) -> dict[str, Any] | None:
        """At a cycle boundary: the accepted-but-unapplied changes (or None), now applied."""
        if not self._staged:
            return None
        with self._lock:
            staged, self._staged = self._staged, {}
            self._applied.update(staged)
            self.applied_tag = self._accepted_tag
        return staged

    def revalidate(self) -> str | None:
        """Check the accepted set again (e.g. after a peer changed); reason or None."""
        try:
            self._validate(self.accepted, frozenset())
        except (RejectedChange, ValueError) as exc:
            return str(exc)
        return None

    # -- callback ----------------------------------------------------------------------
    def _yaml_words(self, params: list[Parameter]) -> list[Parameter]:
        """Before rclpy's type check: a bool for a string parameter whose choices hold
        the word YAML read as that bool is that word (``ros2 param set ... mode off``)."""
        out = []
        for p in params:
            spec = self.specs.get(p.name)
            word = yaml_bool_choice(spec, p.value) \
                if spec is not None and p.type_ == Parameter.Type.BOOL else None
            out.append(p if word is None else Parameter(p.name, Parameter.Type.STRING, word))
        return out

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        if self._declaring:
            # per-name checks are the descriptors' (already applied by rclpy);
            # cross-name rules run once on the whole declared set
            for p in params:
                if p.type_ == Parameter.Type.DOUBLE and not math.isfinite(p.value):
                    return SetParametersResult(successful=False,
                                               reason=f'{p.name}: must be finite')
            return SetParametersResult(successful=True)
        changes = {}
        for p in params:
            if p.name not in self.specs:
                if self._node.has_parameter(p.name):
                    # node-standard (declared by rclpy: use_sim_time, qos_overrides.*,
                    # start_type_description_service): rclpy's descriptor and its own
                    # callbacks (TimeSource) judge it; nothing of the loop's to stage
                    continue
                return self._reject(f'{p.name}: not a parameter of this node')
            if p.type_ == Parameter.Type.DOUBLE and not math.isfinite(p.value):
                return self._reject(f'{p.name}: must be finite, got {p.value}')
            spec = self.specs[p.name]
            if spec.choices and p.value not in spec.choices:
                return self._reject(f'{p.name}: expected one of {list(spec.choices)}, '
                                    f'got {p.value!r}')
            changes[p.name] = p.value
        with self.joint_lock:
            with self._lock:
                candidate = dict(self._accepted)
            candidate.update(changes)
            self.tag = None
            try:
                self._validate(candidate, frozenset(changes))
            except (RejectedChange, ValueError) as exc:
                return self._reject(str(exc))
            with self._lock:
                # a name set to the value already accepted changes nothing in the loop
                # (a client that re-sends an unanswered request): not staged again
                self._staged.update({k: v for k, v in changes.items()
                                     if k in self._staged or self._accepted[k] != v})
                self._accepted.update(changes)
                if self.tag is not None:
                    self._accepted_tag = self.tag
                self.tag = None
                self.accepted_changes += 1
        return SetParametersResult(successful=True)

    def _reject(self, reason: str) -> SetParametersResult:
        self.rejected += 1
        self.last_rejection = reason
        self._node.get_logger().warning(f'parameter change rejected: {reason}')
        return SetParametersResult(successful=False, reason=reason)


# -- the schema of the shared model (ARCHITECTURE.md section 4) --------------------------
def _d(name, default, desc, unit, lo=None, hi=None, read_only=False, guarded=False):
    return ParamSpec(name, float(default), 'double', desc + (GUARDED_NOTE if guarded else ''),
                     unit, lo, hi, read_only=read_only)


def _s(name, default, desc, choices, read_only=False):
    return ParamSpec(name, default, 'string', desc, '-', choices=tuple(choices),
                     read_only=read_only)


def plant_specs(cfg) -> list[ParamSpec]:
    """plant.* (shared through ``/**``): read-only, a different plant needs a restart."""
    p = cfg.plant
    return [
        # K, J, n > 0 (config.PlantParams refuses 0: the loop model divides by them)
        _d('plant.stiffness', p.stiffness, 'K, spring stiffness (> 0)', 'Nm/rad', 0.0,
           None, True),
        _d('plant.inertia', p.inertia, 'J, motor inertia, motor side (> 0)', 'kg m^2', 0.0,
           None, True),
        _d('plant.damping', p.damping, 'B, motor viscous damping, motor side', 'Nms/rad',
           0.0, None, True),
        _d('plant.transmission_ratio', p.transmission_ratio,
           'n, transmission ratio (1 for the numerical tables, 38.1 for the pedal; > 0)', '-',
           0.0, None, True),
    ]


def loop_specs(cfg) -> list[ParamSpec]:
    from ..config import LOOP_MODES
    return [
        _d('loop.rate_hz', cfg.loop.rate_hz, '1/Ts, loop rate', 'Hz', 1.0, 1.0e6, True),
        _s('loop.mode', cfg.loop.mode, 'timing mode (ARCHITECTURE.md section 5)',
           LOOP_MODES, True),
    ]


def controller_specs(cfg) -> list[ParamSpec]:
    from ..config import (COMMAND_MODES, MOTION_CONTROLLER_TYPES, TORQUE_CONTROLLER_TYPES)
    t, m = cfg.torque_controller, cfg.motion_controller
    return [
        _s('torque_controller.type', t.type, 'C_t structure: P, IR (integral with '
           'roll-off), lead/lag, PI, I', TORQUE_CONTROLLER_TYPES),
        # gains >= 0: a negative gain turns the feedback into positive feedback
        _d('torque_controller.kp', t.kp, 'Pt, torque-loop proportional gain, motor side',
           'rad/(s Nm)', 0.0, None, guarded=True),
        _d('torque_controller.ki', t.ki, 'It, torque-loop integral gain (pi/i: rad/(s^2 Nm)'
           '; ir: gain of It wc/(s+wc), rad/(s Nm))', 'see description', 0.0, None,
           guarded=True),
        _d('torque_controller.eta', t.eta, 'eta, lead/lag zero-to-pole ratio (eta<1 lead, '
           'eta>1 lag)', '-', 0.0, None, guarded=True),
        _d('torque_controller.cutoff', t.cutoff, 'wa (lead/lag pole) or wc (IR roll-off); '
           '> 0 for lead_lag and ir', 'rad/s', 0.0, None, guarded=True),
        _s('motion_controller.type', m.type, 'C_m structure: P or PI', MOTION_CONTROLLER_TYPES),
        _d('motion_controller.kp', m.kp, 'Pm, motion-loop proportional gain, motor side; '
           'the sampled loop also needs (B+Pm)/J well below pi*loop.rate_hz', 'Nms/rad',
           0.0, None, guarded=True),
        _d('motion_controller.ki', m.ki, 'Im, motion-loop integral gain, motor side',
           'Nm/rad', 0.0, None, guarded=True),
        _d('velocity_filter.cutoff', cfg.velocity_filter.cutoff,
           'wc of the velocity-feedback low-pass F = wc/(s+wc); 0 = no filter', 'rad/s',
           0.0, None, guarded=True),
        _s('command_mode', cfg.command_mode, 'torque: the controller closes the motion loop '
           'and sends tau_m; velocity: the drive does and the controller sends w_ref',
           COMMAND_MODES, True),
    ]


def environment_specs(cfg) -> list[ParamSpec]:
    from ..config import ENVIRONMENT_TYPES
    e = cfg.environment
    return [
        _s('environment.type', e.type, 'Z_d, the virtual environment', ENVIRONMENT_TYPES),
        # a physical (passive) environment: no negative spring, damper or mass
        _d('environment.stiffness', e.stiffness, 'Kref, virtual stiffness', 'Nm/rad', 0.0,
           None, guarded=True),
        _d('environment.damping', e.damping, 'Bref, virtual damping', 'Nms/rad', 0.0, None,
           guarded=True),
        _d('environment.mass', e.mass, 'Mref, virtual mass', 'kg m^2', 0.0, None,
           guarded=True),
        _d('environment.cutoff', e.cutoff, 'wa, roll-off G = wa/(s+wa) of damping and mass '
           '(0 = none where causal)', 'rad/s', 0.0, None, guarded=True),
        ParamSpec('environment.filter_stiffness', bool(e.filter_stiffness), 'bool',
                  'G_k = G: roll the stiffness off too (Thm. 5.1)'),
    ]


def guard_specs(cfg) -> list[ParamSpec]:
    from ..config import GUARD_MODES, PASSIVITY_MODELS
    # read-only: a safety setting that could be loosened over the same parameter service
    # as the gains would let one atomic request switch the guard off and apply a gain
    return [
        _s('passivity_guard', cfg.passivity_guard, 'enforce: reject changes that make the '
           'closed loop non-passive; warn: accept and report; off', GUARD_MODES,
           read_only=True),
        _s('passivity_model', cfg.passivity_model, 'which exact test the guard uses: the '
           'continuous loop or the sampled loop at loop.rate_hz', PASSIVITY_MODELS,
           read_only=True),
    ]


def spec_defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    return {s.name: s.default for s in specs}
