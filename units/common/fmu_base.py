"""The project's base PythonFMU slave.

PythonFMU 0.7.0 writes a model description that fmpy's validator rejects (no
InitialUnknowns, Integer/Boolean variables without variability) and leaves out units,
min/max and output dependencies. Every cranesim unit derives from :class:`CranesimSlave`,
declares its variables through :meth:`CranesimSlave.declare`, and gets a complete,
valid ``modelDescription.xml`` from :meth:`CranesimSlave.to_xml`.

Python exceptions must never escape an FMI call (the PythonFMU wrapper turns them into
fmi2Fatal and a later call may crash the host), so ``do_step`` catches everything,
logs it through the FMI logger and returns False (fmi2Discard: PythonFMU 0.7.0 maps a False
do_step to fmi2Discard and any exception to fmi2Fatal; it has no way to return fmi2Error).
"""

from __future__ import annotations

import importlib.metadata
import keyword
import math
import operator
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from units.common.si_units import UNIT_EXPONENTS


def _package_version() -> str:
    """cranesim's version from its package metadata (pyproject.toml is the one source); an FMU's
    model description carries the version it was built with."""
    try:
        return importlib.metadata.version("cranesim")
    except importlib.metadata.PackageNotFoundError:  # a unit running outside any installation
        return "0+unknown"


_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {c.name: c for c in Fmi2Causality}
_VARIABILITY = {v.name: v for v in Fmi2Variability}
_CACHE_LIMIT = 256  # distinct value-reference lists kept per instance; a master uses a handful


@dataclass(frozen=True)
class VariableSpec:
    """What the model description says about one variable."""

    name: str
    attribute: str
    type_name: str
    causality: str
    variability: str
    unit: str | None
    description: str
    minimum: float | None
    maximum: float | None
    depends_on: tuple[str, ...]


def _plain(attr: str) -> bool:
    """An attribute generated code can name as ``o.attr``."""
    return attr.isidentifier() and not keyword.iskeyword(attr)


def _compiled(source: str, name: str) -> Callable[..., Any]:
    namespace: dict[str, Any] = {}
    exec(compile(source, f"<cranesim {name}>", "exec"), namespace)  # noqa: S102 - names checked by _plain
    return namespace[name]


def attribute_name(variable_name: str) -> str:
    """Python attribute that holds a variable's value (``slew.torque`` -> ``slew_torque``)."""
    return variable_name.replace(".", "_").replace("[", "_").replace("]", "")


class CranesimSlave(Fmi2Slave):
    """Base class of every cranesim FMU slave.

    Subclasses call :meth:`declare` in ``__init__`` and implement :meth:`step`.
    """

    author = "cranesim developers"
    license = "MIT"
    version = _package_version()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("exit_initialization_mode")
        if own is not None and not getattr(own, "_cranesim_guarded", False):
            # A unit that overrides exit_initialization_mode still gets the state bookkeeping and
            # the exception guard (an escaping exception would become fmi2Fatal).
            def guarded(self: CranesimSlave, _own=own) -> None:
                self._fmi_state = "stepping"
                try:
                    _own(self)
                except Exception as exc:  # noqa: BLE001
                    self._init_error = f"{type(exc).__name__}: {exc} (in {type(self).__name__} initialization)"
                    self.log(f"{self._init_error}\n{traceback.format_exc()}", Fmi2Status.error)

            guarded._cranesim_guarded = True
            cls.exit_initialization_mode = guarded

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._fmi_state = "instantiated"
        self._specs: dict[str, VariableSpec] = {}
        self._real_attr: dict[int, str] = {}
        self._real_settable: dict[int, str] = {}
        self._int_attr: dict[int, str] = {}
        self._bool_attr: dict[int, str] = {}
        self._str_attr: dict[int, str] = {}
        self._int_settable: dict[int, str] = {}
        self._bool_settable: dict[int, str] = {}
        self._str_settable: dict[int, str] = {}
        kinds = ("Real", "Integer", "Boolean", "String")
        self._get_cache: dict[str, dict[tuple, Callable[[Any], Any]]] = {kind: {} for kind in kinds}
        self._set_cache: dict[str, dict[tuple, tuple[str, ...]]] = {kind: {} for kind in kinds}
        # get_real's and set_real's own caches: value-reference tuple -> compiled function
        self._real_get: dict[tuple, Callable[[Any], list[float]]] = {}
        self._real_set: dict[tuple, Callable[[Any, list[float]], None]] = {}
        self._init_error: str | None = None

    # ------------------------------------------------------------------ declaring
    def declare(
        self,
        name: str,
        causality: str,
        start: Any,
        *,
        unit: str | None = None,
        description: str = "",
        type_name: str | None = None,
        variability: str | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
        depends_on: tuple[str, ...] = (),
    ) -> None:
        """Register a variable and give it its start value.

        ``depends_on`` lists the inputs an output depends on *directly* within a step
        (direct feedthrough). Co-simulation outputs of a stateful unit usually depend on
        nothing directly, which is the default.
        """
        if type_name is None:
            type_name = {bool: "Boolean", int: "Integer", str: "String"}.get(type(start), "Real")
        if type_name not in _TYPES:
            raise ValueError(f"variable {name!r}: type {type_name!r} is not one of {sorted(_TYPES)}")
        if unit is not None and unit not in UNIT_EXPONENTS:
            raise ValueError(f"variable {name!r}: unit {unit!r} is not in units.common.si_units")
        if variability is None:
            if causality == "parameter":
                variability = "fixed"
            elif type_name == "Real":
                variability = "continuous"
            else:
                variability = "discrete"
        attr = attribute_name(name)
        if attr in self.__dict__ and name not in self._specs:
            raise ValueError(f"variable {name!r}: attribute {attr!r} already used")
        if type_name == "Real":
            start = float(start)
        elif type_name == "Integer":
            start = int(start)
        elif type_name == "Boolean":
            start = bool(start)
        setattr(self, attr, start)
        initial = Fmi2Initial.exact if causality in ("parameter",) else None
        var_cls = _TYPES[type_name]
        var = var_cls(
            name,
            causality=_CAUSALITY[causality],
            variability=_VARIABILITY[variability],
            description=description or None,
            initial=initial,
            getter=lambda a=attr: getattr(self, a),
            setter=None if causality == "output" else (lambda v, a=attr: setattr(self, a, v)),
        )
        self.register_variable(var, nested=False)
        if causality == "output":
            var.setter = None  # PythonFMU would make an output settable because its attribute exists
        vr = var.value_reference
        {"Real": self._real_attr, "Integer": self._int_attr, "Boolean": self._bool_attr,
         "String": self._str_attr}[type_name][vr] = attr
        if causality != "output":
            {"Real": self._real_settable, "Integer": self._int_settable, "Boolean": self._bool_settable,
             "String": self._str_settable}[type_name][vr] = attr
        self._specs[name] = VariableSpec(name, attr, type_name, causality, variability, unit,
                                         description, minimum, maximum, tuple(depends_on))

    def specs(self) -> dict[str, VariableSpec]:
        return dict(self._specs)

    # ------------------------------------------------------------------ FMI calls
    def enter_initialization_mode(self) -> None:
        self._fmi_state = "initializing"

    def exit_initialization_mode(self) -> None:
        self._fmi_state = "stepping"
        # An exception here would become fmi2Fatal: log it and fail the first step instead.
        try:
            self.initialize()
        except Exception as exc:  # noqa: BLE001
            self._init_error = f"{type(exc).__name__}: {exc} (in {type(self).__name__}.initialize)"
            self.log(f"{self._init_error}\n{traceback.format_exc()}", Fmi2Status.error)

    def terminate(self) -> None:
        self._fmi_state = "terminated"

    def initialize(self) -> None:
        """Set up from parameters when initialization ends (override; outputs valid at t=0)."""

    def do_step(self, current_time: float, step_size: float) -> bool:
        # The common case costs two comparisons: this runs once per unit and step.
        if self._fmi_state != "stepping" or self._init_error is not None:
            return self._refuse_step()
        if not 0.0 < step_size < math.inf:  # NaN fails this too
            self.log(f"step size {step_size!r} must be positive and finite", Fmi2Status.error)
            return False
        try:
            return self.step(current_time, step_size) is not False
        except Exception as exc:  # noqa: BLE001 - an escaping exception would become fmi2Fatal
            self.log(f"{type(exc).__name__}: {exc} (in {type(self).__name__}.step at t={current_time})\n"
                     f"{traceback.format_exc()}", Fmi2Status.error)
            return False

    def _refuse_step(self) -> bool:
        if self._fmi_state != "stepping":
            self.log(f"fmi2DoStep called while {self._fmi_state}; it is allowed after fmi2ExitInitializationMode "
                     "only", Fmi2Status.error)
        else:
            self.log(f"initialization had failed: {self._init_error}", Fmi2Status.error)
        return False

    def step(self, current_time: float, step_size: float) -> bool | None:
        raise NotImplementedError

    # PythonFMU's wrapper passes a fresh list of value references on every call, but a master asks
    # for the same few lists again and again: each distinct list is resolved to attribute names
    # once (an unknown or read-only reference raises then, an FMI error) and kept.
    def _getter(self, kind: str, vrs: list[int]) -> Callable[[Any], Any]:
        cache = self._get_cache[kind]
        key = tuple(vrs)
        fetch = cache.get(key)
        if fetch is None:
            table = {"Real": self._real_attr, "Integer": self._int_attr, "Boolean": self._bool_attr,
                     "String": self._str_attr}[kind]
            fetch = operator.attrgetter(*[table[vr] for vr in vrs]) if vrs else (lambda _slave: ())
            if len(cache) < _CACHE_LIMIT:
                cache[key] = fetch
        return fetch

    def _real_fetch(self, vrs: list[int]) -> Callable[[Any], list[float]]:
        """get_real's function for this list: the values as a list, in one generated expression
        (``[o.a, o.b, ...]``, each attribute read specialised by the interpreter), cheaper than
        an attrgetter's tuple copied into a list."""
        key = tuple(vrs)
        names = [self._real_attr[vr] for vr in vrs]  # an unknown reference raises here: an FMI error
        if names and all(_plain(n) for n in names):
            fetch = _compiled(f"def fetch(o):\n    return [{', '.join(f'o.{n}' for n in names)}]\n", "fetch")
        elif len(names) == 1:
            one = operator.attrgetter(names[0])

            def fetch(o: Any) -> list[float]:
                return [one(o)]
        else:
            many = operator.attrgetter(*names) if names else (lambda _o: ())

            def fetch(o: Any) -> list[float]:
                return list(many(o))
        if len(self._real_get) < _CACHE_LIMIT:
            self._real_get[key] = fetch
        return fetch

    def _real_put(self, vrs: list[int]) -> Callable[[Any, list[float]], None]:
        """set_real's function for this list: one generated unpacking assignment
        (``o.a, o.b, ... = values``; a wrong count of values raises, an FMI error)."""
        key = tuple(vrs)
        names = self._setter_names("Real", vrs)
        if names and all(_plain(n) for n in names):
            put = _compiled(f"def put(o, v):\n    {', '.join(f'o.{n}' for n in names)}, = v\n", "put")
        else:
            def put(o: Any, values: list[float]) -> None:
                o.__dict__.update(zip(names, values, strict=True))
        if len(self._real_set) < _CACHE_LIMIT:
            self._real_set[key] = put
        return put

    def _setter_names(self, kind: str, vrs: list[int]) -> tuple[str, ...]:
        cache = self._set_cache[kind]
        key = tuple(vrs)
        names = cache.get(key)
        if names is None:
            table = {"Real": self._real_settable, "Integer": self._int_settable, "Boolean": self._bool_settable,
                     "String": self._str_settable}[kind]
            unknown = [vr for vr in vrs if vr not in table]
            if unknown:
                raise TypeError(f"valueReference {unknown[0]} is not a settable {kind} variable of "
                                f"{type(self).__name__}")
            names = tuple(table[vr] for vr in vrs)
            if len(cache) < _CACHE_LIMIT:
                cache[key] = names
        return names

    # Real values go through on every step: these two look their list up in the Real cache
    # directly (a tuple, not a method call) and compile it into one function the first time.
    def get_real(self, vrs: list[int]) -> list[float]:
        return (self._real_get.get(tuple(vrs)) or self._real_fetch(vrs))(self)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        (self._real_set.get(tuple(vrs)) or self._real_put(vrs))(self, values)

    def direct_attributes(self) -> tuple[dict[int, str], bool, bool]:
        """What a master stepping this object in its own process (``--direct``,
        orchestrator/slaves/direct.py) may do instead of calling it through FMI: the attribute of
        each Real, Integer and Boolean value reference, and whether reading (``get_real``) and
        writing (``set_real``) a variable is only that attribute access. A unit that overrides
        either to do work on access (direct feedthrough) says False for it."""
        cls = type(self)
        # a value reference is unique across types here, so the order only settles ties
        return ({**self._bool_attr, **self._int_attr, **self._real_attr},
                cls.get_real is CranesimSlave.get_real, cls.set_real is CranesimSlave.set_real)

    def get_integer(self, vrs: list[int]) -> list[int]:
        if len(vrs) == 1:
            return [int(self._getter("Integer", vrs)(self))]
        return [int(v) for v in self._getter("Integer", vrs)(self)]

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        names = self._setter_names("Integer", vrs)
        self.__dict__.update(zip(names, map(int, values), strict=True))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        if len(vrs) == 1:
            return [bool(self._getter("Boolean", vrs)(self))]
        return [bool(v) for v in self._getter("Boolean", vrs)(self)]

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        names = self._setter_names("Boolean", vrs)
        self.__dict__.update(zip(names, map(bool, values), strict=True))

    def get_string(self, vrs: list[int]) -> list[str]:
        if len(vrs) == 1:
            return [str(self._getter("String", vrs)(self))]
        return [str(v) for v in self._getter("String", vrs)(self)]

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        names = self._setter_names("String", vrs)
        self.__dict__.update(zip(names, map(str, values), strict=True))

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        """Unit state beyond its registered variables, JSON-serialisable (override)."""
        return {}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`internal_state` (override)."""

    def _get_fmu_state(self) -> dict[str, Any]:
        return {"variables": {s.attribute: getattr(self, s.attribute) for s in self._specs.values()},
                "internal": self.internal_state()}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        for attr, value in state["variables"].items():
            setattr(self, attr, value)
        self.restore_internal_state(state["internal"])

    # ------------------------------------------------------------------ description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        root = super().to_xml(model_options or {})
        used_units = sorted({s.unit for s in self._specs.values() if s.unit})
        if used_units:
            unit_defs = Element("UnitDefinitions")
            for unit in used_units:
                unit_el = SubElement(unit_defs, "Unit", name=unit)
                exponents = {k: str(v) for k, v in UNIT_EXPONENTS[unit].items() if v}
                SubElement(unit_el, "BaseUnit", exponents)
            cosim_index = list(root).index(root.find("CoSimulation"))
            root.insert(cosim_index + 1, unit_defs)

        index_of: dict[str, int] = {}
        for position, scalar in enumerate(root.find("ModelVariables"), start=1):
            name = scalar.get("name")
            index_of[name] = position
            spec = self._specs.get(name)
            if spec is None:
                continue
            type_el = scalar[0]
            if spec.unit:
                type_el.set("unit", spec.unit)
            # FMI writes Integer bounds as integers; a "0.0" fails schema validation.
            as_text = (lambda x: str(int(x))) if spec.type_name == "Integer" else (lambda x: repr(float(x)))
            if spec.minimum is not None:
                type_el.set("min", as_text(spec.minimum))
            if spec.maximum is not None:
                type_el.set("max", as_text(spec.maximum))
            if spec.type_name == "Boolean" and "start" in type_el.attrib:
                type_el.set("start", "true" if type_el.get("start") in ("True", "true", "1") else "false")

        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = [s for s in self._specs.values() if s.causality == "output"]
        if outputs:
            outputs_el = SubElement(structure, "Outputs")
            initial_el = Element("InitialUnknowns")
            for spec in outputs:
                for dep in spec.depends_on:
                    if self._specs.get(dep) is None or self._specs[dep].causality != "input":
                        raise ValueError(f"output {spec.name!r} depends on {dep!r}, which is not an input")
                deps = " ".join(str(index_of[d]) for d in spec.depends_on)
                SubElement(outputs_el, "Unknown", index=str(index_of[spec.name]), dependencies=deps)
                # No dependencies attribute: initial outputs may depend on any start value.
                SubElement(initial_el, "Unknown", index=str(index_of[spec.name]))
            structure.append(initial_el)
        return root
