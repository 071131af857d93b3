"""Declared parameters with descriptors, validated and staged for a cycle boundary.

``ParamSpec`` describes one ROS parameter (type, default, range, unit, read-only);
``schema_specs(node)`` builds a node's list from the one schema, ``parameters.yaml``
(``sea_vsic_ros.param_schema``), the only place a parameter is declared.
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
import difflib
import math
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterAlreadyDeclaredException)
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter

from .. import param_schema as schema
from ..config import ConfigError
from ..param_schema import suite_names as suite_parameter_names
from ..params_yaml import check_params_files
from ..runtime.guard_decision import RejectedChange   # a validate hook's refusal
from ..startup import PARAM_FIX, StartupError, register_startup_error

_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
}
BIG = 1.0e9  # a bound at or beyond +-BIG means "unbounded": the descriptor says +-inf
#            (parameters.yaml writes an open side as null)
#: appended to the description of a parameter the passivity guard checks
GUARDED_NOTE = ('; the passivity guard (passivity_guard: enforce) admits only the passive '
                'part of this range, and a rejected change names the largest/smallest '
                'passive value')


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter. ``unit`` goes into the description (the schema puts the
    thesis symbol in front of it)."""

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


# A refused parameter at start-up is the user's to fix, not a bug: one line, exit 2.
register_startup_error(RejectedChange, lambda exc: StartupError(
    f'parameters refused: {exc}', PARAM_FIX))
register_startup_error((InvalidParameterValueException, InvalidParameterTypeException),
                       lambda exc: StartupError(f'parameter refused: {exc}', PARAM_FIX))
register_startup_error(ParameterAlreadyDeclaredException, lambda exc: None)   # a bug
register_startup_error(RCLError, lambda exc: StartupError(
    f'cannot read the params file: {exc}',
    'give --params-file an existing, valid ROS 2 parameter YAML file')
    if 'params file' in str(exc) else None)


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
        #: entered while a change is answered: the composed lockstep cycle gives this
        #: thread the GIL meanwhile (``runtime.gil_demand.GilDemand.working``)
        self.busy = contextlib.nullcontext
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
        """Unknown keys in this node's own sections, keys in ``/**`` that no node of the
        suite declares, duplicate keys: a ConfigError at start (nothing silently
        ignored); a section named after the node that matches no node: a warning. The
        files are the ``--params-file`` arguments of the process. Then what rclpy took
        for this node (its parameter overrides: the files' matching sections and every
        ``-p name:=value``): a name no node of the suite declares (``-p
        torque_controller.kpp:=20``) is refused the same way."""
        argv = list(sys.argv if argv is None else argv)
        files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']
        errors, warnings = check_params_files(
            files, node.get_fully_qualified_name(), node._parameters,
            suite_parameter_names) if files else ([], [])
        known = None
        for name in sorted(getattr(node, '_parameter_overrides', {})):
            if name in node._parameters or name.startswith('qos_overrides.') or \
                    any(f"'{name}'" in e for e in errors):     # (named by the file check)
                continue
            known = known or sorted(set(node._parameters) | suite_parameter_names())
            if name in known:
                continue
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
            hint = f'; did you mean {close[0]!r}?' if close else ''
            errors.append(f'{name!r} is not a parameter of any node of the suite (a -p '
                          f'override or a params-file section for this node){hint}')
        for w in warnings:
            node.get_logger().warning(w)
        if errors:
            raise ConfigError('params file or override refused: ' + '; '.join(errors))

    def _check_undeclared(self, parameter_list):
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
        with self.busy():
            return self._answer(params)

    def _answer(self, params: list[Parameter]) -> SetParametersResult:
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


# -- the declarations: parameters.yaml (sea_vsic_ros.param_schema) ----------------------
def schema_specs(node: str, defaults: Mapping[str, Any] | None = None) -> list[ParamSpec]:
    """The parameters ``node`` declares, as ``parameters.yaml`` gives them: type, range,
    unit, choices, read-only, the symbol and the description (plus the guard's note on a
    tunable value the passivity guard checks). ``defaults`` overrides the declared
    default of a name (a ``SystemConfig`` or a computed path); a name it has that the
    node does not declare is ignored."""
    defaults = defaults or {}
    out = []
    for e in schema.node_entries(node):
        value = defaults.get(e.name, e.default_for(node))
        if e.type == 'double':
            value = float(value)
        elif e.type == 'double_array':
            value = [float(x) for x in value]
        text = e.text
        if e.none is not None:
            text += f' ({schema.format_value(e.none)} = no limit)'
        if e.guarded and e.tunable:
            text += GUARDED_NOTE
        out.append(ParamSpec(e.name, value, e.type, text, e.unit, e.lo, e.hi, e.choices,
                             e.read_only_for(node)))
    return out


def node_specs(node: str) -> Callable[..., list[ParamSpec]]:
    """The ``specs(cfg=None)`` of a node module: ``node``'s declarations
    (``schema_specs``); ``cfg`` (a ``SystemConfig``) gives the model's defaults."""
    def specs(cfg=None) -> list[ParamSpec]:
        """The node's declarations (parameters.yaml); ``cfg`` gives the model's defaults."""
        return schema_specs(node, cfg.to_flat() if cfg else None)
    return specs


def spec_defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    return {s.name: s.default for s in specs}
