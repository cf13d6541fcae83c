"""What the three pythonfmu slaves share: declaring variables with units, fast get/set, refresh.

Bundled into every FMU next to its script (stdlib + pythonfmu only).  A slave's variables are plain
instance attributes (never properties: ``set_real``/``get_real`` go through ``__dict__``); its
outputs are a pure function of parameters, inputs, time and internal state.  ``refresh()``
recomputes them, lazily: a set, a step or the end of initialisation only marks them stale, and the
next get of a derived output runs ``refresh()`` once, so a get after a set still sees the new inputs
(direct feedthrough) and gives the same numbers as refreshing eagerly after every change, without
paying for refreshes nobody reads (a master sets before it gets, and steps before it sets again).
Outputs declared with ``derived=False`` are state that ``start()``/``advance()`` write directly;
reading them never triggers a refresh.  Under the project's export library the same set, get and
step are done in C on these tables and flags (fmus/native/direct.c) for every method a class keeps
from this base (``_native_direct``); the Python methods here are what any other binary calls and
what the library falls back on, and both must stay the same behaviour.

A class's variables are declared once: the first instance's declarations (pythonfmu's variable
objects, the value references, the type and derived tables) become the class's table, and every
later instance, making the same declaration calls, only sets its attributes and shares the table
(a controller declares ~300 variables).  An instance whose calls differ from the table's gets its
own table from that call on.  The variables' values are the instances' own attributes: no get or
set goes through a variable object's getter or setter.

FMU state (fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate) is the slave's whole Python state: every
instance attribute (the variables, the model's objects such as the logic, the estimator, the
sensors' random generators and a link's queue, the lazy-output flags), pickled, so a restored
slave continues bit for bit.  What is not state stays with the live instance: pythonfmu's own
fields, the declaration tables, and functions bound in ``__init__``.  A state carries the slave's
class and a digest of its package's code, and is refused by another class or build (StateError,
raised before any value changes: the FMU logs it and answers with an error status).
"""
from __future__ import annotations

import hashlib
import json
import pickle
import sys
import types
from collections import OrderedDict
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import (Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer,
                       Real, String)

from pythonfmu.default_experiment import DefaultExperiment

from .model import currents, sampling, signals
from .model.ocean import DEPTH_MAX, DEPTH_MIN

# unit name -> SI base-unit exponents (FMI 2.0 UnitDefinitions)
UNITS = {
    "m": {"m": 1}, "s": {"s": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "m2/s": {"m": 2, "s": -1}, "m2/s3": {"m": 2, "s": -3}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
    "rad/m": {"rad": 1, "m": -1}, "1/s": {"s": -1}, "1/m": {"m": -1}, "1": {},
    "m3": {"m": 3}, "m3/s": {"m": 3, "s": -1}, "J": {"kg": 1, "m": 2, "s": -2},
}


def _attributes(node: Element, tag: str, **attrs) -> Element:
    """Set the FMI type element's attributes that pythonfmu does not write (unit, min, max)."""
    element = node.find(tag)
    for key, value in attrs.items():
        if value is not None:
            element.set(key, value if isinstance(value, str) else f"{value:.16g}")
    return node


class UnitReal(Real):
    """pythonfmu's Real plus the FMI ``unit``, ``min`` and ``max`` attributes."""

    def __init__(self, name, unit=None, minimum=None, maximum=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit, self.minimum, self.maximum = unit, minimum, maximum

    def to_xml(self) -> Element:
        return _attributes(super().to_xml(), "Real", unit=self.unit, min=self.minimum,
                           max=self.maximum)


class BoundedInteger(Integer):
    """pythonfmu's Integer plus ``min`` and ``max`` (a code such as the drifter model)."""

    def __init__(self, name, minimum=None, maximum=None, **kwargs):
        super().__init__(name, **kwargs)
        self.minimum, self.maximum = minimum, maximum

    def to_xml(self) -> Element:
        return _attributes(super().to_xml(), "Integer",
                           min=None if self.minimum is None else str(int(self.minimum)),
                           max=None if self.maximum is None else str(int(self.maximum)))


_SHARED_TABLES: dict = {}  # (class, value references -> keys, derived) -> the tables, shared


class _Elsewhere:
    """The home of a value reference of another type: set/get through it fail (fmi2Error)."""

    def __init__(self, kind: str):
        self.kind = kind

    def __getitem__(self, key):
        raise KeyError(f"not a {self.kind} variable")

    def __setitem__(self, key, value):
        raise KeyError(f"not a {self.kind} variable")


#: the serialized FMU state: magic, header length (4 bytes, little endian), JSON header, pickle
STATE_MAGIC = b"drifters-fmu-state\x00"
STATE_FORMAT = 1  #: the layout of the state (the header's "format")
STATE_PROTOCOL = 5  #: pickle protocol of the state, fixed so that a build writes one format
#: attributes that are not state: pythonfmu's fields and the declaration tables (the live
#: instance keeps its own; the tables are rebuilt at the next get or set)
NOT_STATE = frozenset({"vars", "instance_name", "resources", "visible", "log_queue", "guid",
                       "author", "license", "version", "copyright", "modelName", "description",
                       "default_experiment", "_typed", "_derived", "_keys", "_homes",
                       "_int_homes", "_bool_homes"})
_BUILDS: dict = {}  # slave class -> digest of its package's code


class StateError(ValueError):
    """An FMU state this slave cannot take (another class or build, damaged bytes)."""


def build_digest(cls) -> str:
    """A digest of the code the package holding ``cls`` was imported from (every .py under it):
    two builds of a block that differ in any line have different digests.

    Taken when the class is made (``Slave.__init_subclass__``), while the folder it is imported
    from exists: a host may remove an FMU's extracted folder while its modules stay imported (a
    second run in one process imports nothing again), so a digest read from the files later
    would read none."""
    if cls not in _BUILDS:
        _BUILDS[cls] = _package_digest(cls)
    return _BUILDS[cls]


def _package_digest(cls) -> str:
    module = sys.modules[cls.__module__]
    top_name = module.__name__.split(".")[0]
    top = sys.modules.get(top_name, module)
    root = Path(getattr(top, "__file__", None) or module.__file__).parent
    digest = hashlib.sha256()
    files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    archive = getattr(getattr(top, "__spec__", None), "loader", None)
    if not files and getattr(archive, "archive", None):  # imported from a zip (a built FMU's)
        files = _zipped_digest(digest, archive.archive, getattr(archive, "prefix", "") + top_name)
    if not files:  # neither: the modules' own sources
        for name in sorted(n for n in sys.modules if n == top_name or n.startswith(top_name + ".")):
            spec = getattr(sys.modules[name], "__spec__", None)
            loader = getattr(spec, "loader", None)
            try:
                digest.update(name.encode() + b"\0" + loader.get_data(spec.origin) + b"\0")
            except (AttributeError, TypeError, OSError):
                digest.update(name.encode() + b"\0")  # a module without a source of its own
    return digest.hexdigest()[:16]


def _zipped_digest(digest, archive: str, package: str) -> int:
    """Digest every .py under ``package`` in the zip ``archive`` as the folder's would be (its
    path below the package, its bytes); returns how many."""
    import zipfile

    prefix = package.replace("\\", "/").rstrip("/") + "/"
    try:
        with zipfile.ZipFile(archive) as z:
            names = sorted((Path(n[len(prefix):]), n) for n in z.namelist()
                           if n.startswith(prefix) and n.endswith(".py"))
            for relative, name in names:
                digest.update(relative.as_posix().encode() + b"\0")
                digest.update(z.read(name) + b"\0")
    except (OSError, zipfile.BadZipFile):
        return 0
    return len(names)


def state_header(cls) -> dict:
    return {"format": STATE_FORMAT, "class": f"{cls.__module__.split('.')[-1]}.{cls.__qualname__}",
            "build": build_digest(cls)}


_KIND_OF: dict = {}  #: variable class -> its FMI type (signals.REAL, ...), or None (String)
_KINDS = ("Real", "Integer", "Boolean")  # the types whose get/set go through the tables
_ELSEWHERE = {kind: _Elsewhere(kind) for kind in _KINDS}
#: FMI type -> (how a value of it is stored, an output's value before anything writes it)
_TYPES = {signals.REAL: (float, 0.0), signals.INTEGER: (int, 0), signals.BOOLEAN: (bool, False)}


class _Declarations:
    """A slave class's variables as its first instance declared them.  Every instance of a class
    declares the same variables (the same calls with the same arguments, checked call by call);
    a later instance shares these objects and makes none of its own, which is most of a
    controller's set-up (its ~300 variables).  An instance whose declarations differ in any call
    makes its own from there (``Slave._own_variables``)."""

    __slots__ = ("calls", "vars", "typed", "derived")

    def __init__(self, calls, variables, typed, derived):
        self.calls, self.vars, self.typed, self.derived = calls, variables, typed, derived


_DECLARATIONS: dict = {}  #: slave class -> its _Declarations, once an instance was made


class _DeclaredOnce(type(Fmi2Slave)):
    """The metaclass of our slaves: when an instance is made, its declarations become its class's
    table (the first instance) or are found to be the table's (``Slave._declared_all``)."""

    def __call__(cls, *args, **kwargs):
        slave = super().__call__(*args, **kwargs)
        slave._declared_all()
        return slave


class Slave(Fmi2Slave, metaclass=_DeclaredOnce):
    """Base of the project's slaves: variables by name, batched get/set, outputs kept fresh."""

    #: what an importer runs by default (fmpy simulate, ...): 100 s at the examples' 0.1 s step
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.1)

    #: an attribute every Real set stamps with the slave's time (the time its inputs were set),
    #: or None
    input_stamp = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        build_digest(cls)  # now, while the files it was imported from exist
        cls._native_direct = _direct_mask(cls)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._typed: dict[int, tuple[str, str]] = {}  # value reference -> (FMI type, name)
        self._derived: set[int] = set()  # value references of outputs refresh() computes
        self._routes: dict[str, tuple] = {}  # variable name -> (the dict it lives in, its key)
        self._keys = self._homes = None  # per value reference: key, and the dict holding it
        self._time = 0.0
        self._stale = True  # outputs not yet recomputed for the current inputs, time and state
        # until initialisation ends, a get sees the parameters set so far (FMI 2.0: outputs in
        # Initialization Mode follow them; fmpy's FMU container copies its connections there)
        self._initialised = False
        self._unstarted = False  # set since start() last took the parameters
        # the class's variables if an instance was made before (shared: none made here), and
        # the declaration calls made so far (checked against the table's, or recorded)
        self._table = _DECLARATIONS.get(type(self))
        self._calls = []
        if self._table is not None:
            self.vars, self._typed = self._table.vars, self._table.typed
            self._derived = set(self._table.derived)

    def _replayed(self, call) -> bool:
        """Whether declaration ``call`` (its method and arguments) is the class table's next one:
        the instance then shares the table's variable and makes none."""
        if "_calls" not in self.__dict__:  # the table is shared by now: never change it
            raise TypeError(f"{type(self).__name__}: variable declared after the slave was "
                            f"made; declare every variable in __init__")
        table = self._table
        if table is not None:
            k = len(self._calls)
            if k < len(table.calls) and table.calls[k] == call:
                self._calls.append(call)
                return True
            self._own_variables()  # another declaration than the class's: its own from here on
        self._calls.append(call)
        return False

    def _own_variables(self) -> None:
        """Stop sharing the class's variables: the ones declared so far (the table's first, the
        same value references) in a table of this instance's own, which takes the rest."""
        table, self._table = self._table, None
        k = len(self._calls)
        self.vars = OrderedDict((vr, var) for vr, var in table.vars.items() if vr < k)
        self._typed = {vr: typed for vr, typed in table.typed.items() if vr < k}
        self._derived = {vr for vr in table.derived if vr < k}

    def _declared_all(self) -> None:
        """After construction: the first instance's declarations become the class's table; a
        later one that declared fewer than the table's gets its own variables."""
        if self._table is not None:
            if len(self._calls) != len(self._table.calls):
                self._own_variables()
        elif type(self) not in _DECLARATIONS:
            for var in self.vars.values():  # pythonfmu's getters and setters would read and
                var.getter = var.setter = None  # write this instance: values are attributes
            _DECLARATIONS[type(self)] = _Declarations(tuple(self._calls), self.vars,
                                                      dict(self._typed), frozenset(self._derived))
        del self._table, self._calls  # not state (FMU state pickles the instance's attributes)

    # -- declaring -----------------------------------------------------------------------------
    def parameter(self, name, start, description, unit=None, minimum=None, maximum=None,
                  kind="real"):
        """A fixed parameter; ``minimum``/``maximum`` where physics bounds it (FMI min/max)."""
        setattr(self, name, start)
        if self._replayed(("parameter", name, description, unit, minimum, maximum, kind)):
            return
        var_cls = {"real": UnitReal, "integer": BoundedInteger, "boolean": Boolean}[kind]
        extra = {"boolean": {}, "integer": {"minimum": minimum, "maximum": maximum}}.get(
            kind, {"unit": unit, "minimum": minimum, "maximum": maximum})
        self._declare(var_cls(name, causality=Fmi2Causality.parameter,
                              variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                              description=description, **extra))

    def input(self, name, start, description, unit, kind=signals.REAL, minimum=None,
              maximum=None):
        """An input of FMI type ``kind`` (a signal's ``type``: Real, Integer or Boolean)."""
        setattr(self, name, _TYPES[kind][0](start))
        if self._replayed(("input", name, description, unit, kind, minimum, maximum)):
            return
        self._declare(self._variable(name, kind, Fmi2Causality.input, description, unit,
                                     minimum, maximum))

    def output(self, name, description, unit, derived=True, kind=signals.REAL, minimum=None,
               maximum=None):
        setattr(self, name, _TYPES[kind][1])
        if self._replayed(("output", name, description, unit, derived, kind, minimum, maximum)):
            return
        var = self._variable(name, kind, Fmi2Causality.output, description, unit, minimum,
                             maximum, initial=Fmi2Initial.exact)
        self._declare(var)
        if derived:
            self._derived.add(var.value_reference)

    def signal_input(self, sig, name=None, start=0.0, description=None):
        """An input carrying signal ``sig`` (fmus/model/signals.py: its unit, type and bounds)."""
        self.input(name or sig.name, start, description or sig.description, sig.unit, sig.type,
                   sig.minimum, sig.maximum)

    def signal_output(self, sig, name=None, description=None, derived=True):
        """An output carrying signal ``sig`` (its unit, type and bounds from the table)."""
        self.output(name or sig.name, description or sig.description, sig.unit, derived,
                    sig.type, sig.minimum, sig.maximum)

    def revision_output(self, derived):
        """signals.DISCRETE_REVISION: a Real that changes whenever an Integer or Boolean output
        does (the slave adds 1), so a master may skip reading those while it does not."""
        sig = signals.DISCRETE_REVISION
        self.discrete_revision = 0.0
        if self._replayed(("revision", derived)):
            return
        var = UnitReal(sig.name, causality=Fmi2Causality.output,
                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact,
                       description=sig.description, unit=sig.unit)
        self._declare(var)
        if derived:
            self._derived.add(var.value_reference)

    @staticmethod
    def _variable(name, kind, causality, description, unit, minimum, maximum, **extra):
        """The pythonfmu variable of a signal: a Real with its unit, an Integer with its bounds,
        a Boolean (FMI 2.0: Integer and Boolean signals are discrete, Reals continuous)."""
        if kind == signals.REAL:
            return UnitReal(name, causality=causality, variability=Fmi2Variability.continuous,
                            description=description, unit=unit, **extra)
        if kind == signals.INTEGER:
            return BoundedInteger(name, minimum, maximum, causality=causality,
                                  variability=Fmi2Variability.discrete, description=description,
                                  **extra)
        return Boolean(name, causality=causality, variability=Fmi2Variability.discrete,
                       description=description, **extra)

    def ocean_probe_signals(self):
        """The ocean role's contract signals (docs/interfaces.md): inputs x, z; outputs fx, fz and
        the flow's partial derivatives (optional in the contract: they make the coupling second
        order)."""
        for sig, start in zip(signals.POSITION, (0.0, -50.0)):
            self.input(sig.name, start, f"probe {sig.description}", sig.unit)
        for sig in (*signals.FLOW, *signals.GRADIENT):
            self.output(sig.name, f"{sig.description} at (x, z, t)", sig.unit)
        for sig in signals.SAMPLE:  # optional in the contract: the sample's own stamps
            self.output(sig.name, f"{sig.description} (this FMU's time, its x, z inputs)", sig.unit)

    def gradient_inputs(self):
        """The vehicle's optional inputs: the flow's partial derivatives at the drifter (0 when
        nothing is connected: the water velocity is then held over the step)."""
        for sig in signals.GRADIENT:
            self.input(sig.name, 0.0, f"{sig.description} at the drifter", sig.unit)
        self.sample_inputs("the flow inputs")

    def sample_inputs(self, what):
        """Optional inputs: where and when ``what`` were sampled (unconnected: taken as fresh)."""
        for sig in signals.SAMPLE:
            self.input(sig.name, sampling.NO_STAMP, f"{sig.description}: stamp of {what}",
                       sig.unit)

    def recover_input(self):
        """Optional input: the recovery model (fmus/model/sampling.recovered)."""
        self.signal_input(signals.RECOVER, start=False)

    def engine_parameters(self):
        """The buoyancy engine's limits, shared by the vehicle slaves (vehicle.Engine)."""
        self.parameter("u_max", 0.0, "largest vertical speed through the water (0: no limit); "
                       "larger commands are clipped", "m/s", 0.0)
        self.parameter("tau", 0.0, "response time of the vertical speed to the command "
                       "(0: at once)", "s", 0.0)
        self.parameter("pump_rate", 0.0, "largest volume rate of the buoyancy pump (0: no rate "
                       "limit)", "m3/s", 0.0)
        self.parameter("volume", 0.0, "displaced volume change from neutral that gives u_max "
                       "(0: no pump model)", "m3", 0.0)
        self.parameter("pump_efficiency", 0.0, "fraction of the pump's energy that becomes "
                       "work against the sea pressure (0: no energy budget)", "1", 0.0, 1.0)
        for sig in signals.ENERGY:
            self.output(sig.name, sig.description, sig.unit, derived=False)

    def vehicle_signals(self, v0_note="", state=("x", "z")):
        """The vehicle role's contract: H, x0, z0, v0; inputs fx, fz, u; outputs x, z, v, a
        (those named in ``state`` are written by start()/advance(), the others by refresh())."""
        bounds = {"H": (DEPTH_MIN, DEPTH_MAX), "z0": (-DEPTH_MAX, 0.0)}
        for sig, start in zip(signals.INITIAL, (100.0, 0.0, -50.0, 0.0)):
            note = v0_note if sig.name == "v0" else ""
            self.parameter(sig.name, start, sig.description + note, sig.unit,
                           *bounds.get(sig.name, (None, None)))
        for sig in signals.FLOW:
            self.input(sig.name, 0.0, f"{sig.description} at the drifter", sig.unit)
        self.input(signals.COMMAND.name, 0.0, signals.COMMAND.description, signals.COMMAND.unit)
        for sig in signals.STATE:
            self.output(sig.name, sig.description, sig.unit, derived=sig.name not in state)

    def route(self, name: str, owner, key: str | None = None) -> None:
        """Keep variable ``name`` (Real, Integer or Boolean) in attribute ``key`` of ``owner`` (an
        object the model owns, such as a dataclass instance) instead of an attribute of the slave:
        set and get then write and read the model's own object, with nothing copied per step.
        The owner itself is kept (not its ``__dict__``), so a restored FMU state routes to the
        restored object."""
        if isinstance(owner, dict):
            raise TypeError(f"route {name!r}: give the object owning the value, not a dict")
        self._routes[name] = (owner, key or name)
        self._homes = None  # rebuilt at the next set or get

    def _tables(self) -> None:
        """Per value reference: its key (shared by every instance of the class) and, per type,
        its home (the dict holding it; for a value reference of another type, a home that
        refuses: a get or set of the wrong type is fmi2Error).  Tuples, replaced whole when
        they change, never changed in place: the export library keeps what it resolved from
        them as long as they are the same objects."""
        size = max((v.value_reference for v in self.vars.values()), default=-1) + 1
        keys = [None] * size
        homes = {kind: [_ELSEWHERE[kind]] * size for kind in _KINDS}
        for vr, (kind, name) in self._typed.items():
            owner, key = self._routes.get(name, (self, name))
            keys[vr], homes[kind][vr] = key, vars(owner)
        keys = tuple(keys)
        shared = (type(self), keys, frozenset(self._derived))
        # every instance of a class declares the same variables: share one copy of the tables the
        # hot path reads (fewer distinct cache lines per instance in large fleets)
        self._keys, self._derived = _SHARED_TABLES.setdefault(shared, (keys, self._derived))
        self._homes = tuple(homes["Real"])
        self._int_homes, self._bool_homes = tuple(homes["Integer"]), tuple(homes["Boolean"])

    def register_variable(self, var, nested: bool = True):
        """pythonfmu's registration (for a variable made by the slave itself, such as a String),
        shared with the class's other instances like every declaration."""
        if not self._replayed(("variable", type(var), var.name, var.causality, var.variability,
                               var.initial, var.description, nested)):
            self._declare(var, nested)

    def _declare(self, var, nested: bool = True):
        Fmi2Slave.register_variable(self, var, nested)
        cls = type(var)
        kind = _KIND_OF.get(cls)
        if kind is None and cls not in _KIND_OF:  # a variable class seen the first time
            kind = _KIND_OF[cls] = next(
                (k for k, base in ((signals.REAL, Real), (signals.INTEGER, Integer),
                                   (signals.BOOLEAN, Boolean)) if issubclass(cls, base)), None)
        if kind is not None:
            self._typed[var.value_reference] = (kind, var.name)

    # -- behaviour -----------------------------------------------------------------------------
    def refresh(self) -> None:
        """Recompute the outputs from parameters, inputs, time and state."""

    def advance(self, t: float, dt: float) -> None:
        """Integrate internal state from t to t + dt (inputs held)."""

    def exit_initialization_mode(self):
        self._initialised = True
        self._restart()

    def _restart(self) -> None:
        """Take the parameters (start()) and mark the outputs stale."""
        self.start()
        self._stale = True
        self._tables()  # start() may have routed variables to the model's objects
        self._unstarted = False

    def start(self) -> None:
        """Take the parameters: called once when initialisation ends."""

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = start_time
        self._stale = True

    def do_step(self, current_time, step_size):
        try:
            self.advance(current_time, step_size)
        except Exception as exc:  # an exception here would be fmi2Fatal: report Error instead
            return self._step_failed(current_time, exc)
        self._time = current_time + step_size
        self._stale = True
        return True

    def _step_failed(self, current_time, exc) -> bool:
        """advance() raised ``exc``: logged, and the step refused (do_step's False)."""
        self.log(f"{self.instance_name}: step at t={current_time}: {exc!r}")
        return False

    def set_real(self, vrs, values):
        # a value reference that is not a Real's raises (KeyError, IndexError) -> fmi2Error
        if self._homes is None:
            self._tables()
        homes, keys = self._homes, self._keys
        for vr, value in zip(vrs, values):
            homes[vr][keys[vr]] = value
        self._stale = True
        if not self._initialised:
            self._unstarted = True
        if self.input_stamp is not None:
            setattr(self, self.input_stamp, self._time)

    def set_integer(self, vrs, values):
        self._set_typed("_int_homes", vrs, values)

    def set_boolean(self, vrs, values):
        self._set_typed("_bool_homes", vrs, values)

    def _set_typed(self, table: str, vrs, values):
        """set_real's twin for the Integer and Boolean homes (called only when a value changed,
        orchestrator/master.py, so the extra call costs nothing per step)."""
        if self._homes is None:
            self._tables()
        homes, keys = getattr(self, table), self._keys
        for vr, value in zip(vrs, values):
            homes[vr][keys[vr]] = value
        self._stale = True
        if not self._initialised:
            self._unstarted = True

    def _fresh(self, vrs):
        """Before a get: the parameters taken, the derived outputs among ``vrs`` recomputed."""
        if self._unstarted:
            self._restart()
        if self._stale and not self._derived.isdisjoint(vrs):
            self.refresh()
            self._stale = False
        if self._homes is None:
            self._tables()

    def get_real(self, vrs):
        if self._unstarted:  # _fresh, inlined: the hot path
            self._restart()
        if self._stale and not self._derived.isdisjoint(vrs):
            self.refresh()
            self._stale = False
        if self._homes is None:
            self._tables()
        homes, keys = self._homes, self._keys
        return [homes[vr][keys[vr]] for vr in vrs]

    def get_integer(self, vrs):
        # int(): the model may keep a count as a float (1.0 + 1.0)
        self._fresh(vrs)
        homes, keys = self._int_homes, self._keys
        return [int(homes[vr][keys[vr]]) for vr in vrs]

    def get_boolean(self, vrs):
        self._fresh(vrs)
        homes, keys = self._bool_homes, self._keys
        return [bool(homes[vr][keys[vr]]) for vr in vrs]

    def get_string(self, vrs):
        # the instance's own attribute: a variable's getter may belong to another instance of
        # the class (the variables are shared, _Declarations)
        return [str(getattr(self, self._string(vr).name)) for vr in vrs]

    def set_string(self, vrs, values):
        for vr, value in zip(vrs, values):
            setattr(self, self._string(vr).name, value)

    def _string(self, vr):
        var = self.vars[vr]
        if not isinstance(var, String):
            raise TypeError(f"Variable with valueReference={vr} is not of type String!")
        return var

    # -- FMU state ---------------------------------------------------------------------------------
    def _get_fmu_state(self) -> bytes:
        """The whole state, serialized at once (a later step cannot change it)."""
        state = {k: v for k, v in self.__dict__.items()
                 if k not in NOT_STATE and not isinstance(v, (types.FunctionType, types.MethodType))}
        header = json.dumps(state_header(type(self)), sort_keys=True).encode()
        return (STATE_MAGIC + len(header).to_bytes(4, "little") + header
                + pickle.dumps(state, protocol=STATE_PROTOCOL))

    def _set_fmu_state(self, state: bytes) -> None:
        """Take a state of this class and build; anything else is refused before a value changes."""
        restored = self._state_payload(state)
        keep = {k: v for k, v in self.__dict__.items() if k in NOT_STATE}
        functions = {k: v for k, v in self.__dict__.items()
                     if isinstance(v, (types.FunctionType, types.MethodType))}
        self.__dict__.clear()
        self.__dict__.update(restored)
        self.__dict__.update(functions)
        self.__dict__.update(keep)
        self._homes = None  # the routes now lead to the restored objects: rebuild the tables

    @classmethod
    def _state_pickle(cls, state) -> bytes:
        """The pickle of a serialized state, after checking it is one of this class and build."""
        data = bytes(state)
        what = f"FMU state for {cls.__qualname__}"
        at = len(STATE_MAGIC) + 4
        if not data.startswith(STATE_MAGIC) or len(data) < at:
            raise StateError(f"{what}: not a state of a drifters block")
        size = int.from_bytes(data[len(STATE_MAGIC):at], "little")
        try:
            header = json.loads(data[at:at + size])
        except ValueError:
            raise StateError(f"{what}: damaged header") from None
        expected = state_header(cls)
        if not isinstance(header, dict) or header != expected:
            got = header if isinstance(header, dict) else {}
            raise StateError(f"{what}: made by {got.get('class')} build {got.get('build')} "
                             f"(format {got.get('format')}), this is {expected['class']} build "
                             f"{expected['build']} (format {expected['format']}): refused")
        return data[at + size:]

    def _state_payload(self, state) -> dict:
        try:
            restored = pickle.loads(self._state_pickle(state))
        except StateError:
            raise
        except Exception as exc:  # noqa: BLE001 - truncated or damaged bytes of any kind
            raise StateError(f"FMU state for {type(self).__qualname__}: damaged "
                             f"({type(exc).__name__}: {exc})") from None
        if not isinstance(restored, dict):
            raise StateError(f"FMU state for {type(self).__qualname__}: damaged (not a state)")
        return restored

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return bytes(state)

    @classmethod
    def _fmu_state_from_bytes(cls, state: bytes) -> bytes:
        cls._state_pickle(state)  # another class's or build's state: refused here already
        return bytes(state)

    # -- description -----------------------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        # the slave's whole state can be taken, restored and serialized (_get_fmu_state)
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True, **model_options}
        root = super().to_xml(options)
        used = sorted({v.unit for v in self.vars.values() if getattr(v, "unit", None)})
        if used:
            defs = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(defs, "Unit", name=name)
                SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
            root.insert(1, defs)  # after CoSimulation, before LogCategories (schema order)
        return root


#: the methods fmus/native/direct.c does in C for a class that keeps the base's own (bit k of
#: the class's ``_native_direct``; a method a class overrides is always called); the last,
#: advance, does nothing in the base: a class keeping it is stepped without calling it
DIRECT_METHODS = ("set_real", "get_real", "set_integer", "get_integer", "set_boolean",
                  "get_boolean", "do_step", "advance")


def _direct_mask(cls) -> int:
    return sum(1 << k for k, name in enumerate(DIRECT_METHODS)
               if getattr(cls, name) is getattr(Slave, name))


Slave._native_direct = _direct_mask(Slave)


class OceanSlave(Slave):
    """An ocean block: its ``OCEAN``'s parameters and the ocean probe signals, bound to one
    fmus/model/ocean.py object built from the parameters at start()."""

    OCEAN = None  #: the block's Ocean class (ocean.OCEANS[block name])

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for p in self.OCEAN.PARAMETERS:
            self.parameter(*p)
        self.ocean_probe_signals()
        for p in currents.Current.PARAMETERS:  # any wave, any current; declared last, so the
            self.parameter(*p)  # wave's and the probe's value references stay what they were
        self.start()  # a get before initialisation ends sees the start values

    def start(self):
        self._ocean = currents.ocean_with_current(self.OCEAN, self)

    def refresh(self):
        t, x, z = self._time, self.x, self.z
        # the flow outputs are at the block's time and its position inputs: the stamps say so
        self.t_sample, self.x_sample, self.z_sample = t, x, z
        (self.fx, self.fz, self.dfx_dx, self.dfx_dz, self.dfx_dt, self.dfz_dx, self.dfz_dz,
         self.dfz_dt) = self._ocean.flow_and_gradient(x, z, t)
