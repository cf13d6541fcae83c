"""Every signal that crosses a block boundary: its name, unit, meaning and FMI type, written once.

The slaves declare their variables from this table (``fmus/slave_base.py``, the controller), the
system wires the blocks by these names (``orchestrator/system.py``), the contract checks foreign
FMUs against them (``orchestrator/contract.py``) and the docs are generated from it.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from .broadcast import NEVER, PHASES, Broadcast
from .superposed import WAVES_MAX

REAL, INTEGER, BOOLEAN = "Real", "Integer", "Boolean"  #: FMI 2.0 types a signal travels as


@dataclass(frozen=True)
class Signal:
    name: str
    unit: str
    description: str
    type: str = REAL  #: REAL, INTEGER (a count or a code) or BOOLEAN (a flag)
    minimum: int | None = None  #: an INTEGER's FMI min/max, where its meaning bounds it
    maximum: int | None = None


def names(signals) -> tuple[str, ...]:
    return tuple(s.name for s in signals)


# --- the ocean probe: position in, water velocity (and its partial derivatives) out -------------
POSITION = (Signal("x", "m", "position along the wave propagation direction"),
            Signal("z", "m", "height (surface 0, bottom -H)"))
FLOW = (Signal("fx", "m/s", "horizontal water velocity"),
        Signal("fz", "m/s", "vertical water velocity, positive up"))
#: the flow's partial derivatives, in wave.flow_gradient's order (optional on both sides of the
#: ocean -> vehicle connection: with them the coupling is second order, docs/math.md)
GRADIENT = (Signal("dfx_dx", "1/s", "d fx / d x"), Signal("dfx_dz", "1/s", "d fx / d z"),
            Signal("dfx_dt", "m/s2", "d fx / d t"), Signal("dfz_dx", "1/s", "d fz / d x"),
            Signal("dfz_dz", "1/s", "d fz / d z"), Signal("dfz_dt", "m/s2", "d fz / d t"))
GRADIENT_NAMES = names(GRADIENT)
#: where and when the flow was sampled: the ocean's clock and the probe position it evaluated
#: (optional on every side: with them a block reading the flow knows how old it is, whatever
#: the master's call order; the vehicle brings it to its own instant with the gradient, the
#: controller's estimator takes (t, x, z, fx, fz) as one consistent sample; docs/ssp.md)
SAMPLE = (Signal("t_sample", "s", "time at which the flow was evaluated"),
          Signal("x_sample", "m", "probe x at which the flow was evaluated"),
          Signal("z_sample", "m", "probe z at which the flow was evaluated"))
SAMPLE_NAMES = names(SAMPLE)

# --- the vehicle: water velocity and command in, state out -------------------------------------
COMMAND = Signal("u", "m/s", "commanded vertical speed through the water, positive up")
STATE = (*POSITION, Signal("v", "m/s", "horizontal velocity"),
         Signal("a", "m/s2", "horizontal acceleration"))
#: the buoyancy engine's budget (optional vehicle outputs, recorded for summary.json only)
ENERGY = (Signal("energy", "J", "energy the buoyancy pump has spent since t = 0"),
          Signal("pumped", "m3", "oil volume the buoyancy pump has pushed out since t = 0"))
ENERGY_NAMES = names(ENERGY)
INITIAL = (Signal("H", "m", "water depth"),
           Signal("x0", "m", "initial position along the wave propagation direction"),
           Signal("z0", "m", "initial height (surface 0, bottom -H)"),
           Signal("v0", "m/s", "initial horizontal velocity"))

# --- the controller: own and neighbours' measurements in, command and broadcast out ------------
OWN = (*STATE, FLOW[1])  #: what a controller measures of itself (x, z, v, a, fz)
NEIGHBOUR = STATE[:1] + STATE[2:]  #: what it hears of each neighbour's vehicle (x, v, a)
SIDES = ("left", "right")
#: controller -> vehicle (optional): the recovery model, docs/ssp.md
RECOVER = Signal("recover", "1", "true: the drifter is recovered once at the surface (it stays "
                 "where it surfaced)", BOOLEAN)
CONTROL = (COMMAND,
           Signal("w", "1", "virtual control: the transformed depth d = cos(pi z/H) to track"),
           Signal("e", "1", "tracking error d - w"))

_WAVE_SLOTS = ("", *(str(j) for j in range(2, WAVES_MAX + 1)))  #: slot 1's sums have no number
_BROADCAST_UNITS = {"alpha_hat": "m2/s", "k_hat": "rad/m", "omega_hat": "rad/s", "phi_hat": "rad",
                    "t_surface": "s", **{f"{term}{j}_{end}": unit for end in "LR"
                                         for j in _WAVE_SLOTS for term, unit in (
                        ("sum_alpha", "m2/s"), ("sum_k", "rad/m"), ("sum_omega", "rad/s"))}}
_CODES = ", ".join(f"{code} {name}" for code, name in sorted(PHASES.items()))
#: the broadcast's flags (FMI Boolean) and counts and codes (FMI Integer, with their bounds); the
#: other fields are Reals.  What each means: fmus/model/broadcast.py and autonomy.py (the chains)
_BROADCAST_TYPES = {
    "has_estimate": (BOOLEAN, None, None, "this drifter has an estimate of the wave"),
    "estimated_L": (BOOLEAN, None, None, "it and every drifter to its left have an estimate"),
    "estimated_R": (BOOLEAN, None, None, "it and every drifter to its right have an estimate"),
    "ready_L": (BOOLEAN, None, None, "it and every drifter to its left are ready to surface"),
    "ready_R": (BOOLEAN, None, None, "it and every drifter to its right are ready to surface"),
    "count_L": (INTEGER, 0, None, "number of drifters to its left (hop count from the left end)"),
    "count_R": (INTEGER, 0, None, "number of drifters to its right (hop count from the right end)"),
    "phase": (INTEGER, min(PHASES), max(PHASES), f"mission phase: {_CODES}"),
    "n_est_L": (INTEGER, 0, None, "number of estimates summed from the left end to here"),
    "n_est_R": (INTEGER, 0, None, "number of estimates summed from the right end to here"),
    **{f"n_est{j}_{end}": (INTEGER, 0, None, f"number of estimates with a wave {j}, summed from "
                                             f"the {side} end to here")
       for j in _WAVE_SLOTS[1:] for end, side in (("L", "left"), ("R", "right"))},
}

_REALS = {"alpha_hat": "estimate of alpha", "k_hat": "estimate of k", "omega_hat": "estimate of omega",
          "phi_hat": "estimate of phi", "t_surface": f"common surfacing time ({NEVER:g}: none yet)"}


def _broadcast(name: str) -> Signal:
    kind, lo, hi, meaning = _BROADCAST_TYPES.get(name, (REAL, None, None, _REALS.get(name, name)))
    return Signal(name, _BROADCAST_UNITS.get(name, "1"), f"broadcast: {meaning}", kind, lo, hi)


#: what a controller tells its neighbours: broadcast.Broadcast's fields, in order
BROADCAST = tuple(_broadcast(f.name) for f in fields(Broadcast))
#: a block's optional hint for masters: it changes whenever one of its Integer or Boolean outputs
#: changes, so a master may skip reading those while it is unchanged (a Real, so that it comes
#: with the Real outputs a master reads anyway: docs/interfaces.md, "Integer and Boolean signals")
DISCRETE_REVISION = Signal("discrete_revision", "1", "changes whenever an Integer or Boolean "
                           "output changes (a master may skip reading those while it does not)")
ESTIMATES = tuple(s.name for s in BROADCAST if s.name.endswith("_hat"))  #: recorded per drifter
#: what a controller tells its neighbours of where it is ([sensors] neighbours = "navigated",
#: docs/sensing.md): its navigation filter's x for the next communication point, which is what
#: it reads of itself there (the x it read last without position fixes)
NAVIGATED = Signal("x_nav", "m", "own position as navigated: the filter's x for the next "
                   "communication point (to the neighbours)")
#: and how it says it moves (declared after x_nav): its filter's velocity and acceleration for
#: that point, the flow taken at the depth measured at the step (the prediction's); the drag
#: filter's acceleration -c (v - f - b), the Lagrangian filter's 0 (law (9) reads none)
NAVIGATED_MOTION = (Signal("v_nav", "m/s", "own velocity as navigated: the filter's v for the "
                           "next communication point (to the neighbours)"),
                    Signal("a_nav", "m/s2", "own acceleration as navigated: the filter's dv/dt "
                           "for the next communication point (drag; 0 Lagrangian)"))
#: what the neighbours hear of a drifter with [sensors] neighbours = "navigated": x, v, a
NAVIGATED_STATE = (NAVIGATED, *NAVIGATED_MOTION)

# --- the link: one sender's signals in, the last message that arrived out (fmus/model/link.py) --
#: what a link carries: the sender vehicle's x, v, a and every field of its controller's broadcast
#: (a link wired to a receiver's left side carries what the controller reads from the left, ...)
LINKED = (*NEIGHBOUR, *BROADCAST)
RECEIVER = Signal("x_receiver", "m", "the receiver's own position along the wave propagation "
                  "direction (for the range)")
#: the link's outputs besides the held message: its send time and the measured range
T_SENT = Signal("t_sent", "s", "send time of the held message (-1e300 before the first arrived)")
RANGE = Signal("range", "m", "measured range at the send time: the signed along-wave offset "
               "x_sender - x_receiver plus the range error")
MESSAGE = (T_SENT, RANGE)
#: what a controller on a relative law reads of itself (fmus/model/relative.py): no x, v, a
RELATIVE_OWN = (POSITION[1], FLOW[1])


def held(name: str) -> str:
    """The link output holding the last message's copy of input ``name``: ``x_held``."""
    return f"{name}_held"


def neighbour_input(name: str, side: str) -> str:
    """The controller input carrying a neighbour's signal: ``x_left``, ``t_surface_right``."""
    return f"{name}_{side}"


def by_name(*groups) -> dict[str, Signal]:
    return {s.name: s for group in groups for s in group}


def typed(signals, kind: str) -> tuple[str, ...]:
    """The names of the signals of FMI type ``kind`` (REAL, INTEGER, BOOLEAN), in order."""
    return tuple(s.name for s in signals if s.type == kind)
