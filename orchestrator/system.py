"""A mission as a graph: block instances, their parameters, named connections and the call order.

Knows the roles (ocean probe, vehicle, controller) and the line graph; knows nothing of FMI calls.
The master executes ``System.schedule`` phase by phase; each phase is one kind of call on a list of
instances, and each ``set`` first copies its connected values.

Call order per communication step t_n -> t_n + h (all values at t_n are fresh, none is stale):

1. ocean_i   set x, z;            get fx, fz, grad (flow and its partial derivatives at t_n)
2. vehicle_i set fx, fz, grad;    get v, a         (feedthrough: Lagrangian v = fx, drag a)
3. ctrl_i    set own and neighbours' signals; get u, w, e and its broadcast (phase, estimates, ...)
   -- the master records t_n here --
4. vehicle_i set u; doStep;       get x, z         (state at t_n + h; u held, the flow
                                                    extrapolated along the path with grad)
5. ocean_i, ctrl_i doStep                          (advance their clocks / internal state)
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import autonomy, estimation, physics
from .mission import Mission

OCEAN, VEHICLE, CONTROLLER = "wave_field", "drifter", "controller"
ROLES = (OCEAN, VEHICLE, CONTROLLER)
ESTIMATES = ("alpha_hat", "k_hat", "omega_hat", "phi_hat")
BLOCK_ROLE = {"ocean": OCEAN, "vehicle": VEHICLE, "controller": CONTROLLER}  # mission name -> role


@dataclass
class Instance:
    name: str
    role: str
    parameters: dict  # variable name -> float | int | bool


@dataclass(frozen=True)
class Connection:
    src: tuple[str, str]  # (instance, output)
    dst: tuple[str, str]  # (instance, input)


@dataclass(frozen=True)
class Phase:
    kind: str  # "set", "get" or "step"
    calls: tuple[tuple[str, tuple[str, ...]], ...]  # (instance, variables); no variables for step


@dataclass
class System:
    instances: list[Instance]
    connections: list[Connection]
    prologue: list[Phase]  # once, after initialisation
    schedule: list[Phase]  # every step, in order
    record_after: int  # index in schedule after which the step's start time is recorded
    records: dict[str, list[tuple[str, str]]] = field(default_factory=dict)  # signal -> per drifter
    order: list[int] = field(default_factory=list)  # drifter indices along the line
    # a shard's sub-system (``cut``): instances of other shards it reads or feeds -> their role,
    # and the schedule index before which the neighbours' values must be in the buffer
    external: dict[str, str] = field(default_factory=dict)
    exchange_at: int | None = None


def names(i: int) -> tuple[str, str, str]:
    return f"ocean{i}", f"vehicle{i}", f"ctrl{i}"


def build(mission: Mission) -> System:
    """Instances and wiring for the mission's drifters, neighbours along the initial-x line."""
    w, dm, c = mission.wave, mission.drifter, mission.controller
    order = mission.order
    n = len(order)
    plan = mission.plan
    # the truth sizes the simulated sensor noise only (docs/estimation.md)
    scales = {f"scale_{k}": v for k, v in
              estimation.signal_scales(w.H, w.alpha, w.k, w.omega).items()}
    flow = ("fx", "fz", *(physics.GRADIENT if mission.simulation.coupling == "extrapolated" else ()))
    instances, connections = [], []
    for pos, i in enumerate(order):
        start = mission.drifters[i]
        ocean, vehicle, ctrl = names(i)
        instances += [
            Instance(ocean, OCEAN, dict(H=w.H, alpha=w.alpha, k=w.k, omega=w.omega, phi=w.phi)),
            Instance(vehicle, VEHICLE, dict(model=dm.model_id, cd_over_m=dm.cd_over_m, H=w.H,
                                           x0=start.x, z0=start.z, v0=start.v)),
            Instance(ctrl, CONTROLLER, dict(
                model=dm.model_id, A=c.A, C=c.C, M=c.M, H=w.H, alpha=w.alpha, k=w.k,
                omega=w.omega, phi=w.phi, cd_over_m=dm.cd_over_m, has_left=pos > 0,
                has_right=pos < n - 1, estimate=plan.estimate, surface=plan.surface,
                tolerance=mission.simulation.tolerance, dwell_time=plan.dwell_time,
                z1=plan.z1 or 0.0, z2=plan.z2 or 0.0, noise=plan.noise,
                seed=plan.seed * 100003 + i, **scales)),
        ]
        wire = lambda s, d: connections.append(Connection(s, d))  # noqa: E731
        wire((vehicle, "x"), (ocean, "x"))
        wire((vehicle, "z"), (ocean, "z"))
        for var in flow:  # the gradient if both sides have it
            wire((ocean, var), (vehicle, var))
        for var in ("x", "z", "v", "a"):
            wire((vehicle, var), (ctrl, var))
        wire((ocean, "fz"), (ctrl, "fz"))
        for side, npos in (("left", pos - 1), ("right", pos + 1)):
            if 0 <= npos < n:
                neighbour = names(order[npos])[1]
                for var in ("x", "v", "a"):
                    wire((neighbour, var), (ctrl, f"{var}_{side}"))
                heard = autonomy.FROM_LEFT if side == "left" else autonomy.FROM_RIGHT
                for var in heard:
                    wire((names(order[npos])[2], var), (ctrl, f"{var}_{side}"))
        wire((ctrl, "u"), (vehicle, "u"))

    line = [names(i) for i in order]
    inputs_of = {}
    for conn in connections:
        inputs_of.setdefault(conn.dst[0], []).append(conn.dst[1])
    ctrl_inputs = lambda name: tuple(inputs_of[name])  # noqa: E731

    schedule = [
        Phase("set", tuple((o, ("x", "z")) for o, _, _ in line)),
        Phase("get", tuple((o, flow) for o, _, _ in line)),
        Phase("set", tuple((v, flow) for _, v, _ in line)),
        Phase("get", tuple((v, ("v", "a")) for _, v, _ in line)),
        Phase("set", tuple((c, ctrl_inputs(c)) for _, _, c in line)),
        Phase("get", tuple((c, ("u", "w", "e", *autonomy.BROADCAST)) for _, _, c in line)),
        Phase("set", tuple((v, ("u",)) for _, v, _ in line)),
        Phase("step", tuple((v, ()) for _, v, _ in line)),
        Phase("get", tuple((v, ("x", "z")) for _, v, _ in line)),
        Phase("step", tuple((name, ()) for o, _, c in line for name in (o, c))),
    ]
    # after initialisation, read every output another block reads before its producer's first get
    prologue = [Phase("get", tuple((v, ("x", "z")) for _, v, _ in line)),
                Phase("get", tuple((c, ("u", "w", "e", *autonomy.BROADCAST)) for _, _, c in line))]
    records = {}
    for signal, role in (("x", 1), ("z", 1), ("v", 1), ("u", 2), ("w", 2), ("e", 2),
                         ("phase", 2), *((p, 2) for p in ESTIMATES)):
        records[signal] = [(names(i)[role], signal) for i in range(len(mission.drifters))]
    return System(instances, connections, prologue, schedule, record_after=5, records=records,
                  order=list(order))


def cut(system: System, lo: int, hi: int) -> System:
    """The shard of line positions lo..hi-1: its instances, every call on them in the same
    order (phases kept, empty or not, so indices match), its drifters' records, and as
    ``external`` the other shards' instances it reads from or feeds (orchestrator/shards.py).

    ``exchange_at`` is the first phase that reads a value produced in another shard; every
    such value is read there (checked), so one exchange per step, just before it, suffices.
    """
    keep = {name for i in system.order[lo:hi] for name in names(i)}
    roles = {inst.name: inst.role for inst in system.instances}
    connections = [c for c in system.connections if c.src[0] in keep or c.dst[0] in keep]
    external = {name: roles[name] for c in connections for name in (c.src[0], c.dst[0])
                if name not in keep}
    only = lambda phases: [Phase(p.kind, tuple(c for c in p.calls if c[0] in keep))  # noqa: E731
                           for p in phases]
    schedule = only(system.schedule)
    fed = {c.dst: c.src for c in connections if c.dst[0] in keep and c.src[0] not in keep}
    reading = [k for k, p in enumerate(schedule) if p.kind == "set"
               and any((inst, v) in fed for inst, vs in p.calls for v in vs)]
    exchange_at = reading[0] if reading else None
    for k in reading[1:]:  # a later read of a value its producer fetched again meanwhile: stale
        sources = {fed[(inst, v)] for inst, vs in schedule[k].calls for v in vs if (inst, v) in fed}
        refetched = [key for p in system.schedule[exchange_at:k] if p.kind == "get"
                     for inst, vs in p.calls for key in ((inst, v) for v in vs) if key in sources]
        if refetched:
            raise ValueError(f"internal: {refetched[0]} is read by another shard after the "
                             f"exchange point and produced again before that")
    if exchange_at is not None and exchange_at > system.record_after:
        raise ValueError("internal: shards exchange after the record point")
    records = {sig: [key for key in keys if key[0] in keep] for sig, keys in system.records.items()}
    return System([inst for inst in system.instances if inst.name in keep], connections,
                  only(system.prologue), schedule, system.record_after, records,
                  order=list(system.order[lo:hi]), external=external, exchange_at=exchange_at)
