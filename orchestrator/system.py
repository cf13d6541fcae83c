"""A mission as a graph: block instances, their parameters, named connections and the call order.

Knows the roles (ocean probe, vehicle, controller) and the line graph; knows nothing of FMI calls.
The master executes ``System.schedule`` phase by phase; each phase is one kind of call on a list of
instances, and each ``set`` first copies its connected values.

Call order per communication step t_n -> t_n + h (all values at t_n are fresh, none is stale):

1. ocean_i   set x, z;            get fx, fz, grad, stamps (flow and its partial derivatives at
                                                    t_n, and where and when they were taken)
2. vehicle_i set fx, fz, grad, stamps; get v, a    (feedthrough: Lagrangian v = fx, drag a)
3. ctrl_i    set own and neighbours' signals, fx, fz's gradient and the stamps; get u, w, e,
             recover
   -- the master records t_n here --
4. vehicle_i set u, recover; doStep; get x, z      (state at t_n + h; u held, the flow
                                                    extrapolated along the path with grad)
5. ocean_i, ctrl_i doStep                          (advance their clocks / internal state: the
                                                    controllers decide at t_n)
6. ctrl_i    get its broadcast (phase, estimates, ...: decided at t_n, heard at t_n + h) and,
             with [sensors] neighbours = "navigated", its x_nav, v_nav, a_nav (its navigated
             x, v, a at t_n + h), which the neighbours then read in place of its vehicle's

In this order every stamp equals its reader's own instant, so the stamps change nothing here; a
master with another order (Jacobi: fmpy.ssp, ecos) hands values one step old, and the stamps let
the blocks tell (fmus/model/sampling.py, docs/ssp.md).

With ``[link]`` every neighbour signal goes through a link instance per directed pair
(``link<i>_left``: from drifter i's left neighbour to i), set and read between 2. and 3.:

2b. link_i_side set the sender's x, v, a (its vehicle) and broadcast, and x_receiver;
                get the held message, t_sent and range (fed to ctrl_i's <name>_<side> inputs)

and stepped with the ocean and the controllers in 5.  A relative law (``[controller] law``,
docs/relative_law.md) reads ranges instead of positions: its controller gets no x, v, a (own or
the neighbours'; its own only while it estimates the wave), and without ``[link]`` an ideal link
per directed pair measures the range at every step (no delay, loss or error) and carries nothing
else, the broadcasts being wired directly.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

from fmus.model import ascent, autonomy, currents, link, modes, relative, sensors, signals, superposed, \
    vehicle
from fmus.model.settings import SEED_MAX, Settings
from fmus.model.ocean import OCEANS
from .mission import Mission, lower_speed

OCEAN, VEHICLE, CONTROLLER, LINK = "wave_field", "drifter", "controller", "link"
ROLES = (OCEAN, VEHICLE, CONTROLLER)  #: every mission's roles (LINK only with [link])
BLOCK_ROLE = {"ocean": OCEAN, "vehicle": VEHICLE, "controller": CONTROLLER,
              "link": LINK}  # mission name -> role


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


def link_name(i: int, side: str) -> str:
    """The link instance bringing drifter i what its ``side`` neighbour sends: ``link2_left``."""
    return f"link{i}_{side}"


def link_stream(i: int, side: str) -> int:
    """The link's own stream of losses and range errors under the mission's link seed."""
    return 2 * i + signals.SIDES.index(side)


def link_parameters(mission: Mission, i: int, side: str) -> dict:
    """The link block's parameters (``fmus.model.link.from_parameters``) for the link into
    drifter i from its ``side`` neighbour; the shared channel's only where the mission has them.
    TDMA: drifter p along the line sends in slot p of every frame of N slots, so the link's
    period is N slots and its offset the sender's slot; its delay is the packet time, to which
    the link adds range / sound_speed."""
    lk = mission.link
    p = dict(delay=lk.delay, period=lk.period, loss=lk.loss, range_sigma=lk.range_sigma,
             seed=lk.seed, stream=link_stream(i, side))
    if lk.tdma:
        sender = mission.order.index(i) + (-1 if side == "left" else 1)
        p.update(delay=lk.packet_time, period=lk.frame(len(mission.drifters)),
                 offset=sender * lk.slot, sound_speed=lk.speed_of_sound,
                 guard_time=lk.guard_time)
    if lk.sound_speed_error is not None:
        p["sound_speed_error"] = lk.sound_speed_error
    burst = lk.burst
    if burst is not None:
        p.update(p_good_bad=burst.p_good_bad, p_bad_good=burst.p_bad_good,
                 loss_good=burst.loss_good, loss_bad=burst.loss_bad)
    return p


def link_hop_time(mission: Mission) -> float:
    """How long one hop of news along the line may take over the mission's links [s]: the
    longest delay and enough periods that all of them being lost is rarer than 1e-3
    (``link.hop_time``), and the two steps a broadcast needs to reach the next link."""
    lk = mission.link
    return (link.hop_time(lk.longest_delay(), lk.frame(len(mission.drifters)), lk.loss,
                          burst=lk.burst) + 2 * mission.simulation.step)


def uses_links(mission: Mission) -> bool:
    """Whether the system has link instances: with ``[link]``, or for a relative law's ranges
    (an ideal ranging link per directed pair when the mission has no ``[link]``)."""
    return mission.link is not None or mission.controller.law in relative.RANGE_LAWS


def ranging_parameters(mission: Mission, i: int, side: str) -> dict:
    """An ideal link: the range at every step, at once, exact (a relative law without ``[link]``;
    the reference measures the same offsets from its own state at the same instant)."""
    return dict(delay=0.0, period=mission.simulation.step, loss=0.0, range_sigma=0.0, seed=0,
                stream=link_stream(i, side))


def owned(i: int) -> tuple[str, ...]:
    """The names of every instance drifter i may have: its ocean, vehicle and controller and the
    links into it (a mission with [link] or on a relative law only)."""
    return (*names(i), *(link_name(i, side) for side in signals.SIDES))


def flow_scales(mission: Mission) -> dict:
    """The scale of each sensed signal in the mission's true water (``sensors.signal_scales``):
    the unit of ``[mission] noise``, the navigation filter's velocity prior and its process noise.
    A stratified column's are its mode 1's at [wave]'s k (whose omega is the mode's); any other
    mission's are [wave]'s uniform wave (1)."""
    w = mission.wave
    st = mission.stratification
    if st is None:
        return sensors.signal_scales(w.H, w.alpha, w.k, w.omega)
    return sensors.signal_scales(w.H, w.alpha, w.k, w.omega,
                                 column_peaks(st, w.H, w.k, mission.coriolis_f))


@functools.lru_cache(maxsize=16)
def column_peaks(stratification, H: float, k: float, f: float) -> tuple[float, float]:
    """(max |W|, max |W'|) of the column's mode 1 at k and f (``modes.Mode.peaks``), solved once
    per column: the Settings of every drifter of a fleet read it."""
    return modes.Mode(stratification.profile(H), k, f).peaks()


def controller_settings(mission: Mission, position: int, index: int) -> Settings:
    """The Settings of drifter ``index``, at ``position`` along the line (0 = smallest initial x):
    the one mapping from a mission to a controller, for the FMU and the reference alike."""
    w, c, d, plan = mission.wave, mission.controller, mission.drifter, mission.plan
    # the truth sizes the simulated sensor noise only (docs/estimation.md)
    scales = flow_scales(mission)
    # the depth law's bound cannot exceed what the vehicle can do (docs/sea.md)
    M = c.M if d.u_max is None else min(c.M, d.u_max)
    lk = mission.link
    # over links a hop takes the delay, a few periods (losses) and the two steps a broadcast
    # needs to reach the next link (docs/links.md)
    hop = 0.0 if lk is None else link_hop_time(mission)
    return Settings(model=d.model_id, H=w.H, cd_over_m=d.cd_over_m, A=c.A, C=c.C, M=M,
                    u_max=d.u_max,
                    has_left=position > 0, has_right=position < len(mission.drifters) - 1,
                    tolerance=mission.simulation.tolerance, dwell_time=plan.dwell_time,
                    estimate=plan.estimate, surface=plan.surface,
                    **{"alpha": w.alpha, "k": w.k, "omega": w.omega, "phi": w.phi,
                       **given_wave_settings(mission)}, z1=plan.z1, z2=plan.z2,
                    z_start=min(max(mission.drifters[index].z, -w.H), 0.0), noise=plan.noise,
                    seed=(plan.seed * 100003 + index) % (SEED_MAX + 1),
                    scales=tuple(scales[name] for name in sensors.SIGNALS),
                    links=lk is not None, hop_time=hop, law=relative.LAWS[c.law],
                    waves=plan.waves, record_time=plan.record_time,
                    ascent=ascent.ASCENTS[plan.ascent], **current_settings(mission),
                    **sensing_settings(mission, index), **profile_settings(mission),
                    **layer_settings(mission))


def current_settings(mission: Mission) -> dict:
    """What the estimator is told of the mission's current (docs/estimation.md, "Estimation in
    a current"): that one carries it, and the periods of the tidal constituents [current] has
    (astronomical constants; a turning current's own period). Their amplitudes and phases, and
    the steady speed, it estimates. {} without a [current] or with mission.current_aware false."""
    cur = mission.current
    if cur is None or not mission.plan.current_aware or not mission.plan.estimate:
        return {}
    x = cur.along_x()
    periods = [period for name, period in (("m2_u", currents.M2_PERIOD),
                                           ("s2_u", currents.S2_PERIOD)) if x[name] != 0.0]
    if cur.shear_period > 0.0 and (x["shear"] != 0.0 or cur.profile):
        periods.append(cur.shear_period)
    distinct = []
    for p in sorted(periods):  # a shear turning with M2 is M2 to the estimator
        if not distinct or p > 1.001 * distinct[-1]:
            distinct.append(p)
    periods = distinct[:3]
    return {"current_aware": True,
            **{f"tide_period{i}": p for i, p in enumerate(periods, 1)}}


SUPERPOSITION = "wave_superposition"  #: the ocean block whose waves a controller may be given


def given_waves(mission: Mission) -> tuple:
    """The waves of the mission's ``[blocks.ocean]`` superposition block, ((alpha, k, omega,
    phi), ...) by increasing frequency (superposed.ordered): the truth a controller given several
    waves (``estimate = false``, ``waves != 1``) models; () for any other mission.  Its values as
    the block's instances get them: the start values, [wave]'s H, the block's parameters."""
    spec = dict(mission.blocks).get("ocean")
    if mission.plan.estimate or mission.plan.waves == 1 or spec is None \
            or Path(spec.fmu).stem != SUPERPOSITION:
        return ()
    renamed = dict(spec.map)  # FMU name -> contract name
    values = {"H": mission.wave.H}
    values.update({renamed.get(name, name): value for name, value in spec.parameters})
    water = OCEANS[SUPERPOSITION].from_parameters(values)
    return superposed.ordered((w.alpha, w.k, w.omega, w.phi) for w in water.waves)


def given_wave_settings(mission: Mission) -> dict:
    """Several waves given: the first as the Settings' alpha, k, omega, phi, the others as
    ``more_waves`` (none otherwise: [wave] is the given wave)."""
    waves = given_waves(mission)
    if not waves:
        return {}
    alpha, k, omega, phi = waves[0]
    return dict(alpha=alpha, k=k, omega=omega, phi=phi, more_waves=waves[1:])


def profile_settings(mission: Mission) -> dict:
    """The buoyancy profile the controller is given ([stratification]; none: uniform N)."""
    st = mission.stratification
    if st is None:
        return {}
    return dict(profile=st.pairs, coriolis_f=mission.coriolis_f)



def layer_settings(mission: Mission) -> dict:
    """The layered law's [layers] settings (none without the table)."""
    ly = mission.layers
    if ly is None:
        return {}
    if mission.plan.estimate:  # the fleet measures the layers (twolayer.TwoLayerEstimator)
        return dict(layer_margin=ly.margin, layer_band=ly.band)
    return dict(interface=ly.interface, upper_speed=ly.upper_speed,
                lower_speed=lower_speed(mission), layer_margin=ly.margin, layer_band=ly.band)


def sensing_settings(mission: Mission, index: int) -> dict:
    """The controller's [sensors] settings (none without the table: the exact state, as before).

    The filter's process noise is sized by the site's wave (docs/sensing.md): without a model
    the velocity walk has intensity q_free = a_s U (U = alpha pi/H the flow's scale, in a
    stratified column the mode's largest alpha |W'|; a_s = omega U its rate's: a velocity of size
    U decorrelating over 1/omega); with one, q_model = model_error^2 q_free."""
    sn = mission.sensors
    if not sn.active:
        return {}
    scales = flow_scales(mission)
    q_free = scales["v"] * scales["a"]
    out = dict(position_sigma=sn.position_sigma, position_period=sn.position_period or 0.0,
               depth_sigma=sn.depth_sigma,
               sensors_seed=(sn.seed * 100003 + index) % (SEED_MAX + 1),
               x_start=mission.drifters[index].x,
               nav_q_free=q_free, nav_q_model=sn.model_error ** 2 * q_free,
               fz_sigma=sn.fz_sigma, fz_bias=sn.fz_bias, depth_bias=sn.depth_bias,
               surface_depth=sn.surface_depth)
    nav = mission.navigation
    if nav is not None:  # the fixes from the array's travel times (fmus/model/positioning.py)
        out.update(positioning=True, beacons=nav.beacons, sound_speed=nav.sound_speed,
                   sound_speed_error=nav.sound_speed_error, timing_sigma=nav.timing_sigma,
                   max_range=nav.max_range or 0.0, outages=nav.outages)
    return out


def ocean_parameters(mission: Mission) -> dict:
    """``[wave]`` as the default ocean block's parameters (H, alpha, k, omega, phi), and
    ``[current]``'s along x (fmus/model/currents.py): the start values of every ocean instance
    (a swapped-in block takes those it has; cosim.blocks_for makes it have the current's)."""
    w = mission.wave
    out = {p.name: getattr(w, p.name) for p in OCEANS[OCEAN].PARAMETERS}
    if mission.stratification is not None:  # the profile's table, for a block that has it
        out.update(mission.stratification.profile(w.H).to_parameters(),
                   coriolis_f=mission.coriolis_f)
    if mission.current is not None:  # [current]: every ocean block's current parameters
        out.update(mission.current.along_x())
    if mission.grid is not None:  # which grid the gridded_ocean block must compute
        out["grid_checksum"] = mission.grid.ocean.checksum
    return out


def engine_parameters(dm) -> dict:
    """The vehicle's engine limits as its FMU parameters, only those the mission sets (so a
    mission without them, or a swapped-in vehicle without them, runs as before)."""
    out = {}
    if dm.u_max is not None:
        out["u_max"] = dm.u_max
    if dm.tau > 0.0:
        out["tau"] = dm.tau
    for key in ("pump_rate", "volume", "pump_efficiency"):
        if getattr(dm, key) > 0.0:
            out[key] = getattr(dm, key)
    return out


def pumped(mission: Mission) -> bool:
    """Whether the mission's vehicles carry the pump model (their energy is recorded)."""
    return mission_engine(mission.drifter).pumped


def mission_engine(dm) -> vehicle.Engine:
    """The mission's [drifter] engine as the model's Engine."""
    return vehicle.Engine(dm.u_max, dm.tau, dm.pump_rate, dm.volume, dm.pump_efficiency)


@dataclass(frozen=True)
class _Signals:
    """Which signals a mission's blocks exchange: chosen once from the mission, read by every
    wiring step below."""
    position: tuple  # (x, z): vehicle -> ocean
    state: tuple  # (x, z, v, a): what a vehicle outputs
    flow: tuple  # ocean -> vehicle: fx, fz (and the gradient and the stamps, extrapolated)
    probe: tuple  # what the master reads of an ocean (the stamps for the controller too)
    own: tuple  # what a controller reads of its own vehicle and ocean
    sample: tuple  # the rest of fz's stamped sample, ocean -> controller
    fz_gradient: tuple  # fz's gradient, ocean -> controller (extrapolated only)
    neighbour: tuple  # what a controller reads of a neighbour's vehicle (none: a relative law)
    paper: bool  # the paper's law (absolute positions) rather than a relative one
    linked: bool  # the mission has [link]
    navigated: bool  # a neighbour's x, v, a are what its controller says (sensors.neighbours)


def _signals(mission: Mission) -> _Signals:
    sig = signals
    extrapolated = mission.simulation.coupling == "extrapolated"
    # the flow's gradient and its sample's stamps, if both sides have them (the vehicle brings a
    # stale sample to its own instant with them: fmus/model/sampling.py)
    flow = (*sig.names(sig.FLOW), *((*sig.GRADIENT_NAMES, *sig.SAMPLE_NAMES) if extrapolated else ()))
    probe = (*sig.names(sig.FLOW), *(sig.GRADIENT_NAMES if extrapolated else ()),
             *sig.SAMPLE_NAMES)
    # a relative law reads no absolute signal: its own x, v, a (and the flow sample's fx and
    # x_sample) and the neighbours' x, v, a stay unconnected, except its own while it estimates
    # the wave (Lemma 4.2 times displacements); its ranges come from link blocks
    paper = mission.controller.law not in relative.RANGE_LAWS  # reads absolute positions
    absolute = paper or mission.plan.estimate
    sample = ((sig.FLOW[0].name, *sig.SAMPLE_NAMES) if absolute
              else tuple(n for n in sig.SAMPLE_NAMES if n != "x_sample"))
    return _Signals(position=sig.names(sig.POSITION), state=sig.names(sig.STATE), flow=flow,
                    probe=probe, own=sig.names(sig.OWN if absolute else sig.RELATIVE_OWN),
                    sample=sample,
                    fz_gradient=tuple(sig.GRADIENT_NAMES[3:]) if extrapolated else (),
                    neighbour=sig.names(sig.NEIGHBOUR) if paper else (), paper=paper,
                    linked=mission.link is not None,
                    navigated=mission.sensors.neighbours == "navigated")


def _drifter_instances(mission: Mission, pos: int, i: int) -> list[Instance]:
    """Drifter i's ocean, vehicle and controller (at ``pos`` along the line), each its own
    parameters."""
    w, dm, start = mission.wave, mission.drifter, mission.drifters[i]
    ocean, vehicle_, ctrl = names(i)
    return [Instance(ocean, OCEAN, ocean_parameters(mission)),
            Instance(vehicle_, VEHICLE, dict(model=dm.model_id, cd_over_m=dm.cd_over_m, H=w.H,
                                             x0=start.x, z0=start.z, v0=start.v,
                                             **engine_parameters(dm))),
            Instance(ctrl, CONTROLLER, controller_settings(mission, pos, i).to_parameters())]


def _wire_plant(i: int, s: _Signals, wire) -> None:
    """Drifter i's ocean <-> vehicle, and what its controller reads of both."""
    ocean, vehicle_, ctrl = names(i)
    for var in s.position:
        wire((vehicle_, var), (ocean, var))
    for var in s.flow:  # the gradient if both sides have it
        wire((ocean, var), (vehicle_, var))
    for var in s.own:  # own state from the vehicle, fz from the ocean
        wire((vehicle_ if var in s.state else ocean, var), (ctrl, var))
    for var in (*s.sample, *s.fz_gradient):  # the rest of fz's sample, stamped; its gradient
        wire((ocean, var), (ctrl, var))


def _wire_commands(i: int, wire) -> None:
    """Drifter i's controller -> its vehicle: the depth command and the recovery flag."""
    _, vehicle_, ctrl = names(i)
    for var in (signals.COMMAND.name, signals.RECOVER.name):
        wire((ctrl, var), (vehicle_, var))


def _wire_neighbour(mission: Mission, s: _Signals, i: int, side: str, j: int, heard,
                    wire) -> Instance | None:
    """What drifter i hears of its ``side`` neighbour j: directly (the paper's ideal
    communication), or through the link instance returned (with [link], or for a relative law's
    ranges)."""
    sig = signals
    _, vehicle_, ctrl = names(i)
    _, their_vehicle, their_ctrl = names(j)
    into = lambda var: (ctrl, sig.neighbour_input(var, side))  # noqa: E731
    # their x, v, a: from their vehicle (the truth), or what their controller navigates
    said = dict(zip(sig.names(sig.NEIGHBOUR), sig.names(sig.NAVIGATED_STATE)))
    source = lambda var: ((their_ctrl, said[var]) if s.navigated and var in said  # noqa: E731
                          else (their_vehicle, var))
    if not s.linked:
        for var in s.neighbour:
            wire(source(var), into(var))
        for var in heard:
            wire((their_ctrl, var), into(var))
        if s.paper:
            return None
    lk = link_name(i, side)
    wire((vehicle_, s.position[0]), (lk, sig.RECEIVER.name))
    if not s.linked:
        # a relative law without [link]: an ideal link block (no delay, a message every step, no
        # loss, no error) that measures the range and carries nothing else
        instance = Instance(lk, LINK, ranging_parameters(mission, i, side))
        wire((their_vehicle, s.position[0]), (lk, s.position[0]))
    else:
        instance = Instance(lk, LINK, link_parameters(mission, i, side))
        # the sender's x (the range's truth), v, a (navigated: what it says of all three; the
        # paper's law reads their held copies, a relative one does not) and broadcast
        for var in sig.names(sig.NEIGHBOUR):
            wire(source(var), (lk, var))
        for var in heard:
            wire((their_ctrl, var), (lk, var))
        for var in (*s.neighbour, *heard):
            wire((lk, sig.held(var)), into(var))
    for var in sig.names(sig.MESSAGE):
        wire((lk, var), into(var))
    return instance


def consensus_slots(mission: Mission) -> int:
    """The waves' slots the consensus sums travel in: mission.waves, or two for the layered law
    that estimates (a slot per layer, autonomy.layer_waves)."""
    if mission.controller.law == "layered" and mission.plan.estimate:
        return 2
    return mission.plan.waves


def _neighbours(order, pos: int, waves: int):
    """(side, the neighbour's drifter index, what is heard from that side: the broadcast of a
    mission whose controllers model ``waves`` waves) along the line."""
    for side, npos in (("left", pos - 1), ("right", pos + 1)):
        if 0 <= npos < len(order):
            yield side, order[npos], autonomy.heard_from(side, waves)


def _link_phases(connections: list[Connection], links: list[str]) -> list[Phase]:
    """Set every link's inputs, then read what the controllers read of it (held copies, t_sent,
    range), in wiring order; none without links."""
    if not links:
        return []
    inputs, outputs = {}, {}
    for conn in connections:
        inputs.setdefault(conn.dst[0], []).append(conn.dst[1])
        if conn.src[0] in links:
            outputs.setdefault(conn.src[0], []).append(conn.src[1])
    return [Phase("set", tuple((lk, tuple(inputs[lk])) for lk in links)),
            Phase("get", tuple((lk, tuple(outputs[lk])) for lk in links))]


def _call_order(mission: Mission, s: _Signals, connections: list[Connection], links: list[str],
                into: dict) -> tuple[list[Phase], list[Phase], int]:
    """(prologue, schedule, record_after): the call order of the module docstring."""
    sig = signals
    line = [names(i) for i in mission.order]
    inputs_of = {}
    for conn in connections:
        inputs_of.setdefault(conn.dst[0], []).append(conn.dst[1])
    u, recover = sig.COMMAND.name, sig.RECOVER.name
    commands = (*sig.names(sig.CONTROL), recover)
    # (and where each says it is, when the neighbours hear that: decided with the broadcast)
    broadcast = (*sig.names(sig.BROADCAST), *(sig.names(sig.NAVIGATED_STATE) if s.navigated
                                              else ()))
    feedthrough = tuple(v for v in s.state if v not in s.position)  # v, a: the flow's images
    through_links = _link_phases(connections, links)
    # what the master reads of a vehicle after its step: its position (and the pump's budget)
    stepped = (*s.position, *(sig.ENERGY_NAMES if pumped(mission) else ()))
    schedule = [
        Phase("set", tuple((o, s.position) for o, _, _ in line)),
        Phase("get", tuple((o, s.probe) for o, _, _ in line)),
        Phase("set", tuple((v, s.flow) for _, v, _ in line)),
        Phase("get", tuple((v, feedthrough) for _, v, _ in line)),
        *through_links,
        Phase("set", tuple((c, tuple(inputs_of[c])) for _, _, c in line)),
        Phase("get", tuple((c, commands) for _, _, c in line)),
        Phase("set", tuple((v, (u, recover)) for _, v, _ in line)),
        Phase("step", tuple((v, ()) for _, v, _ in line)),
        Phase("get", tuple((v, stepped) for _, v, _ in line)),
        Phase("step", tuple((name, ()) for o, _, c in line
                            for name in (o, c, *into.get(c, ())))),
        # the broadcasts the controllers decided at t_n, heard at t_n + h: one step old, as in
        # the reference and in a Jacobi master (read before the next step, they would be two)
        Phase("get", tuple((c, broadcast) for _, _, c in line)),
    ]
    # after initialisation, read every output another block reads before its producer's first get
    prologue = [Phase("get", tuple((v, stepped) for _, v, _ in line)),
                # as the schedule reads them: two groups, each with its own revision (master.py)
                Phase("get", tuple((c, commands) for _, _, c in line)),
                Phase("get", tuple((c, broadcast) for _, _, c in line))]
    return prologue, schedule, 5 + len(through_links)


def _records(mission: Mission, s: _Signals) -> dict[str, list[tuple[str, str]]]:
    """signal -> (instance, variable) per drifter in mission order: x, z, v of the vehicles, the
    controllers' commands, phase and estimates (and the pump's energy)."""
    sig = signals
    vehicle_, ctrl = 1, 2  # index in names(i)
    recorded = (*((name, vehicle_) for name in s.state[:3]),
                *((name, ctrl) for name in sig.names(sig.CONTROL)), ("phase", ctrl),
                *((name, ctrl) for name in sig.ESTIMATES),
                *((name, vehicle_) for name in (sig.ENERGY_NAMES if pumped(mission) else ())))
    return {name: [(names(i)[role], name) for i in range(len(mission.drifters))]
            for name, role in recorded}


def build(mission: Mission) -> System:
    """Instances and wiring for the mission's drifters, neighbours along the initial-x line."""
    s = _signals(mission)
    instances, connections = [], []
    links = []  # the link instances, one per directed pair, along the line
    into = {}  # receiver's controller -> the links into it
    wire = lambda src, dst: connections.append(Connection(src, dst))  # noqa: E731
    for pos, i in enumerate(mission.order):
        instances += _drifter_instances(mission, pos, i)
        _wire_plant(i, s, wire)
        for side, j, heard in _neighbours(mission.order, pos, consensus_slots(mission)):
            link_instance = _wire_neighbour(mission, s, i, side, j, heard, wire)
            if link_instance is not None:
                instances.append(link_instance)
                links.append(link_instance.name)
                into.setdefault(names(i)[2], []).append(link_instance.name)
        _wire_commands(i, wire)
    prologue, schedule, record_after = _call_order(mission, s, connections, links, into)
    return System(instances, connections, prologue, schedule, record_after=record_after,
                  records=_records(mission, s), order=list(mission.order))


def cut(system: System, lo: int, hi: int) -> System:
    """The shard of line positions lo..hi-1: its instances, every call on them in the same
    order (phases kept, empty or not, so indices match), its drifters' records, and as
    ``external`` the other shards' instances it reads from or feeds (orchestrator/shards.py).

    ``exchange_at`` is the first phase that reads a value produced in another shard; every
    such value is read there (checked), so one exchange per step, just before it, suffices.
    """
    keep = {name for i in system.order[lo:hi] for name in owned(i)}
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
