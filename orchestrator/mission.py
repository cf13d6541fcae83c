"""Mission files (TOML) -> a validated, immutable Mission; one clear error per bad key.

Every number a run uses comes from here; nothing downstream re-reads the file.  ``--set
section.key=value`` overrides are applied to the parsed table before validation, so they are
checked exactly like the file.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from fmus.model import ascent, dispersion, link, relative, vehicle
from fmus.model.ocean import WaveSuperposition

from . import fleet as fleet_mod
from .site import Site, SiteError, parse_metadata, parse_site
from .values import finite_number, show as _show


class MissionError(ValueError):
    """A mission that cannot run; the message names the key (``section.key: what is wrong``)."""


@dataclass(frozen=True)
class Wave:
    H: float = 100.0  #: water depth [m]
    alpha: float = 10.0  #: ordering parameter, proportional to the wave amplitude [m^2/s]
    k: float = 2 * math.pi / 50  #: wavenumber [rad/m]
    omega: float = 2 * math.pi / 50  #: frequency [rad/s]
    phi: float = 0.0  #: initial phase [rad]
    #: buoyancy frequency [rad/s] of the (uniformly stratified) column; without omega it gives
    #: omega by mode-1 dispersion (fmus/model/dispersion.py), with omega it checks omega < N
    N: float | None = None
    #: vertical displacement amplitude at mid-depth [m], an alternative to alpha:
    #: alpha = amplitude omega / k (docs/sea.md)
    amplitude: float | None = None


@dataclass(frozen=True)
class DrifterModel:
    model: str = "lagrangian"  #: "lagrangian" (3) or "drag" (2)
    cd_over_m: float = 0.0  #: drag parameter over mass [1/s], drag model only
    #: the buoyancy engine's largest vertical speed through the water [m/s] (None: no limit);
    #: the controller's M is capped by it and no command exceeds it
    u_max: float | None = None
    tau: float = 0.0  #: first-order response time of the vertical speed [s] (0: at once)
    #: the buoyancy pump (docs/sea.md, "The buoyancy engine"): its largest volume rate [m^3/s]
    #: (0: no rate limit), the displaced volume change from neutral that gives u_max [m^3] and
    #: the fraction of its energy that becomes work against the sea (0: no energy budget)
    pump_rate: float = 0.0
    volume: float = 0.0
    pump_efficiency: float = 0.0

    @property
    def model_id(self) -> int:
        return vehicle.MODELS[self.model]


@dataclass(frozen=True)
class Controller:
    A: float = 0.5  #: virtual-law magnitude, < 1/(1 + epsilon)
    C: float = 0.45  #: depth-law convergence rate [1/s]
    M: float = 20.0  #: bound on the depth-rate command [m/s]
    epsilon: float = 0.1  #: margin of the theorems' conditions
    #: the rendezvous law: "paper" ((9)/(14) on absolute positions), "relative" (ranges and the
    #: wave phase read from the water, no position), "switching" (ranges only; docs/relative_law.md)
    #: or "layered" (the two-layer wave, [layers] given or estimated; docs/layered.md)
    law: str = "paper"


REFERENCE_CONTROL = ("sampled", "continuous")
COUPLING = ("extrapolated", "held")
CHANNELS = ("fixed", "tdma")


@dataclass(frozen=True)
class Simulation:
    step: float = 0.1  #: communication step [s]
    stop_time: float = 1500.0  #: when the run ends [s]
    record_interval: float = 1.0  #: [s], rounded to a whole number of steps
    tolerance: float = 0.05  #: spread [m] below which the drifters count as met
    reference_substeps: int = 1  #: RK4 steps of the monolithic reference per communication step
    #: how the reference closes the loop: "sampled" holds each drifter's commands over the
    #: communication step (as the controller FMU does), "continuous" re-evaluates them at every
    #: RK4 stage (the paper's continuous-time loop); docs/math.md
    reference_control: str = "sampled"
    #: how each vehicle sees the water over a step: "extrapolated" along its path with the flow's
    #: gradient (second order, when both blocks have it) or "held" (zero-order hold, first order)
    coupling: str = "extrapolated"

    @property
    def n_steps(self) -> int:
        return int(round(self.stop_time / self.step))

    @property
    def record_every(self) -> int:
        return max(1, int(round(self.record_interval / self.step)))


@dataclass(frozen=True)
class Plan:
    """``[mission]``: which phases run, and how the drifters estimate and surface."""
    estimate: bool = True  #: estimate the wave first (False: the controllers are given the truth)
    surface: bool = True  #: surface together once met (False: rendezvous until stop_time)
    dwell_time: float = 60.0  #: a drifter is ready once met for this long [s]
    noise: float = 0.0  #: measurement noise, a fraction of each signal's scale (docs/estimation.md)
    seed: int = 0  #: seed of the noise
    z1: float | None = None  #: first estimation depth [m] (default: the estimator chooses)
    z2: float | None = None  #: second estimation depth [m]
    #: waves the controllers estimate and model (docs/multiwave.md): 1 the paper's one wave,
    #: 2..4 that many superposed waves, 0 as many as the data show
    waves: int = 1
    record_time: float = 600.0  #: several waves: recording at each estimation depth [s]
    #: how the fleet rises once met: "direct" (each at M from the depth the law left it at) or
    #: "together" (to the law's centre depth, then all on one line at 0.9 M; docs/mission.md)
    ascent: str = "direct"
    #: with a [current], the estimator fits the current that carries it with the wave and checks
    #: the Doppler-shifted periods (docs/estimation.md, "Estimation in a current"); false: the
    #: estimator of still water (its period check refuses a current above 5 % of c)
    current_aware: bool = True


@dataclass(frozen=True)
class Link:
    """``[link]``: every neighbour signal travels through an acoustic link block (fmus/model/link.py,
    docs/links.md); without the table the neighbours' signals are wired directly, as in the paper."""
    #: time from sending a message to its arrival [s] (fixed channel; 2 s when not given)
    delay: float | None = None
    #: one message per period from each drifter to each neighbour [s] (fixed channel; 4 s)
    period: float | None = None
    loss: float = 0.0  #: probability that a message is lost
    seed: int = 0  #: seed of the losses and the range errors (per link: its own stream)
    range_sigma: float = 0.0  #: standard deviation of the range measured with each message [m]
    #: "fixed": every link sends on its own, the delay given; "tdma": one shared half-duplex
    #: channel, a slot per drifter, the delay packet_time + range / sound_speed
    channel: str = "fixed"
    packet_time: float | None = None  #: tdma: one message's time on the air [s]
    guard_time: float | None = None  #: tdma: silence after each packet in its slot [s]
    sound_speed: float | None = None  #: tdma: the sound speed of the travel time [m/s] (1500)
    #: relative error of the sound speed ranges are computed with: range (1 + error)
    sound_speed_error: float | None = None
    #: Gilbert-Elliott bursty loss (in place of ``loss``): per message slot, the chance to go
    #: good -> bad and bad -> good, and the loss in each state (0 and 1 when not given)
    p_good_bad: float | None = None
    p_bad_good: float | None = None
    loss_good: float | None = None
    loss_bad: float | None = None

    @property
    def tdma(self) -> bool:
        return self.channel == "tdma"

    @property
    def slot(self) -> float:
        """tdma: one drifter's slot, its packet and the guard after it [s]."""
        return self.packet_time + self.guard_time

    @property
    def speed_of_sound(self) -> float:
        return DEFAULT_SOUND_SPEED if self.sound_speed is None else self.sound_speed

    @property
    def burst(self) -> link.GilbertElliott | None:
        """The Gilbert-Elliott chain of every link (None: independent losses)."""
        if self.p_good_bad is None:
            return None
        return link.GilbertElliott(self.p_good_bad, self.p_bad_good,
                                   0.0 if self.loss_good is None else self.loss_good,
                                   1.0 if self.loss_bad is None else self.loss_bad)

    def frame(self, n: int) -> float:
        """Time between two messages of one sender with n drifters [s] (tdma: n slots)."""
        return n * self.slot if self.tdma else self.period

    def longest_delay(self) -> float:
        """The largest delay a message that arrives can have [s] (tdma: a packet and a guard,
        a message travelling longer being lost)."""
        return self.slot if self.tdma else self.delay


DEFAULT_SOUND_SPEED = 1500.0  #: [m/s] sea water, within 3 % almost everywhere (docs/links.md)
LINK_DEFAULTS = {"delay": 2.0, "period": 4.0}  #: the fixed channel's, when not given


@dataclass(frozen=True)
class Sensing:
    """``[sensors]``: what a drifter measures of itself (docs/sensing.md).  Without the table
    the controllers know their state exactly (the paper's ideal world)."""
    position_sigma: float = 0.0  #: error of an acoustic position fix [m]
    #: one fix per period [s], a Kalman filter between fixes (None: the exact position)
    position_period: float | None = None
    depth_sigma: float = 0.0  #: error of the pressure sensor's depth [m]
    seed: int = 0  #: seed of the fixes' and depths' errors
    #: how much of the water velocity the filter's wave model may miss, a fraction of the
    #: flow's scale over a wave period (sets the filter's process noise, docs/sensing.md)
    model_error: float = 0.01
    fz_sigma: float = 0.0  #: error of the measured vertical water speed fz, per sample [m/s]
    fz_bias: float = 0.0  #: constant error of the measured fz [m/s]
    depth_bias: float = 0.0  #: constant error of the pressure sensor's depth [m]
    #: the surfacing test reads the pressure sensor: surfaced once the measured depth is within
    #: this of the surface [m] (None: the antenna's GPS fix, i.e. the true z >= 0)
    surface_depth: float | None = None
    #: where a controller's neighbours' positions come from: "exact" (their true x, as the
    #: paper's communication gives it) or "navigated" (what each sends: its filter's x, v, a)
    neighbours: str = "exact"

    @property
    def active(self) -> bool:
        return (self.position_period is not None or self.depth_sigma > 0.0
                or self.fz_sigma > 0.0 or self.fz_bias != 0.0 or self.depth_bias != 0.0
                or self.surface_depth is not None)


@dataclass(frozen=True)
class Layers:
    """``[layers]``: the two-layer water the layered law is given (docs/layered.md): the
    interface and the layers' speeds; the phase theta = k x - omega t + phi comes from [wave].
    With mission.estimate the fleet measures all of them and reads only margin and band.
    Without the table no law knows of layers."""
    #: height of the interface at rest [m] (-z_u of the two-layer wave; not read when estimated)
    interface: float = -50.0
    #: the upper layer's speed amplitude U_u [m/s]: fx = U_u sin(theta) above the interface
    #: (the two-layer wave: a omega / (z_u k)); required unless mission.estimate (then measured)
    upper_speed: float | None = None
    #: the lower layer's U_l [m/s]: fx = -U_l sin(theta) below (None: no net flux through the
    #: column, U_u z_u / (H - z_u))
    lower_speed: float | None = None
    margin: float = 10.0  #: each layer's depth target is this far from the interface [m]
    band: float = 0.005  #: dead band of (L x)_i [m]: within it a drifter holds its layer


MAX_BEACONS = 4  #: pingers a [navigation] array may have (FMU parameters: a fixed number)
MAX_OUTAGES = 4  #: outage intervals a [navigation] table may list


@dataclass(frozen=True)
class Navigation:
    """``[navigation]``: where the position fixes come from (fmus/model/positioning.py,
    docs/sensing.md "Acoustic positioning"): an array of pingers whose one-way travel times give
    ranges, turned into x at the measured depth.  Without the table the fixes are the true x
    plus sensors.position_sigma noise; with it and no beacons there is no array (no fixes after
    deployment)."""
    beacons: tuple = ()  #: ((x, z), ...) the pingers' positions [m] (): no array
    sound_speed: float = 1500.0  #: the true sound speed [m/s]
    #: relative error of the sound speed the drifter assumes (c_assumed = (1 + e) c): every
    #: range is (1 + e) times too long
    sound_speed_error: float = 0.0
    timing_sigma: float = 0.0  #: error of a travel time [s] (range error sound_speed * it)
    max_range: float | None = None  #: pingers beyond this are not heard [m] (None: all heard)
    outages: tuple = ()  #: ((t_start, t_end), ...) periods without fixes [s]


@dataclass(frozen=True)
class Current:
    """``[current]``: moving water besides the wave (fmus/model/currents.py, docs/currents.md):
    a steady current, the M2 and S2 tidal currents (uniform in depth) and a vertical shear
    (linear, tabulated, steady or turning).  Directions are the current's, counter-clockwise
    from +x (the wave's direction); only the component along x enters the 2-D model.  Without
    the table the water moves with the wave only."""
    speed: float = 0.0  #: steady current speed [m/s]
    direction: float = 0.0  #: its direction from +x [deg]
    m2_amplitude: float = 0.0  #: M2 tidal current amplitude [m/s]
    m2_phase: float = 0.0  #: M2 phase lag [deg] (u ~ cos(w_M2 t - phase))
    m2_direction: float = 0.0  #: direction of the M2 current's major axis from +x [deg]
    s2_amplitude: float = 0.0  #: S2 tidal current amplitude [m/s]
    s2_phase: float = 0.0  #: S2 phase lag [deg]
    s2_direction: float = 0.0  #: direction of the S2 current from +x [deg]
    shear: float = 0.0  #: du/dz of the current along x [1/s], no shear current at mid-depth
    shear_period: float = 0.0  #: the shear turns as cos(2 pi t / period - phase) [s] (0: steady)
    shear_phase: float = 0.0  #: phase lag of the shear's turning [deg]
    #: a tabulated profile of the current along x, ((z, u), ...), heights increasing, piecewise
    #: linear between the nodes, constant beyond them (turns with the shear's factor)
    profile: tuple = ()

    def along_x(self) -> dict[str, float]:
        """The current's FMU parameters (fmus/model/currents.py): what the 2-D model sees."""
        c = math.cos
        r = math.radians
        out = {"current_u": self.speed * c(r(self.direction)),
               "m2_u": self.m2_amplitude * c(r(self.m2_direction)), "m2_phase": r(self.m2_phase),
               "s2_u": self.s2_amplitude * c(r(self.s2_direction)), "s2_phase": r(self.s2_phase),
               "shear": self.shear, "shear_period": self.shear_period,
               "shear_phase": r(self.shear_phase), "current_nodes": float(len(self.profile))}
        for i, (z, u) in enumerate(self.profile, 1):
            out[f"current_z{i}"], out[f"current_u{i}"] = z, u
        return out


@dataclass(frozen=True)
class Start:
    x: float
    z: float
    v: float = 0.0


@dataclass(frozen=True)
class BlockSpec:
    """A swapped-in FMU for one role (``[blocks.ocean]``, ``[blocks.vehicle]``, ``[blocks.controller]``)."""
    fmu: Path
    map: tuple[tuple[str, str], ...] = ()  #: (FMU variable name, contract name)
    parameters: tuple[tuple[str, object], ...] = ()  #: (FMU parameter name, start value)


BLOCK_ROLES = ("ocean", "vehicle", "controller", "link")


@dataclass(frozen=True)
class Stratification:
    """``[stratification]``: the water's buoyancy profile (docs/stratification.md), as the table
    both the ocean block and the controllers get: ((z, N), ...) heights [m] and N [rad/s]."""
    pairs: tuple[tuple[float, float], ...]
    #: how the mission gave it ("table", "tanh" or "ctd"): not part of what runs
    form: str = field(default="table", compare=False)

    def profile(self, H: float):
        from fmus.model.stratification import Profile

        return Profile([p[0] for p in self.pairs], [p[1] ** 2 for p in self.pairs], H)


@dataclass(frozen=True)
class Grid:
    """``[grid]``: the water's flow from a CF NetCDF vertical slice (docs/gridded.md), the
    gridded_ocean block's; ``ocean`` is the file's grid as read and checked at load."""
    file: str  #: the file, as resolved from the mission file's folder
    period: float = 0.0  #: [s] time wraps with this period (0: not periodic)
    ocean: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Mission:
    wave: Wave = field(default_factory=Wave)
    drifter: DrifterModel = field(default_factory=DrifterModel)
    controller: Controller = field(default_factory=Controller)
    simulation: Simulation = field(default_factory=Simulation)
    plan: Plan = field(default_factory=Plan)
    sensors: Sensing = field(default_factory=Sensing)
    drifters: tuple[Start, ...] = ()
    name: str = "mission"
    blocks: tuple[tuple[str, BlockSpec], ...] = ()  #: (role, spec) for swapped-in FMUs
    site: Site | None = None  #: ``[site]``: where x = 0 is and when t = 0 is (orchestrator/site.py)
    metadata: tuple[tuple[str, str], ...] = ()  #: ``[metadata]``: ACDD attributes of the NetCDF file
    link: Link | None = None  #: ``[link]``: neighbour signals over acoustic links (None: direct)
    navigation: Navigation | None = None  #: ``[navigation]``: the fixes' positioning model
    #: ``[stratification]``: a buoyancy profile N(z) and its mode 1 (None: uniform N, wave (1))
    stratification: Stratification | None = None
    layers: Layers | None = None  #: ``[layers]``: the two-layer water the layered law is given
    current: Current | None = None  #: ``[current]``: moving water besides the wave (None: none)
    grid: Grid | None = None  #: ``[grid]``: a gridded flow is the ocean (None: an analytic one)

    @property
    def coriolis_f(self) -> float:
        """f [rad/s] of the site's latitude (0 without [site])."""
        from fmus.model.modes import coriolis

        return 0.0 if self.site is None else coriolis(self.site.latitude)

    @property
    def order(self) -> list[int]:
        """Drifter indices sorted by initial x: the line graph's order (ERRATA 8)."""
        return sorted(range(len(self.drifters)), key=lambda i: (self.drifters[i].x, i))


@dataclass(frozen=True)
class Range:
    """An admissible interval: ``lo``/``hi`` (None: unbounded), open or closed at each end."""
    lo: float | None
    hi: float | None
    unit: str = ""
    why: str = ""
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, value) -> bool:
        if self.lo is not None and not (value > self.lo if self.lo_open else value >= self.lo):
            return False
        return self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)

    def text(self) -> str:
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}" \
               f"{')' if self.hi_open or self.hi is None else ']'}"


#: The admissible range of every number a mission holds, checked before anything starts;
#: docs/mission_ranges.md is generated from this table (``python -m orchestrator.mission_ranges``; a test
#: keeps it current).  Physically meaningful, not just finite; the paper's examples sit inside
#: (where they leave the real ocean, ``why`` says so).  Cross-checks between keys are in ``_validate``.
RANGES: dict[str, Range] = {
    "wave.H": Range(1.0, 11000.0, "m", "water depth: from a metre to the deepest trench"),
    "wave.alpha": Range(1e-6, 1e4, "m^2/s", "at least 1e-6: below it the flow alpha*max(pi/H, k) "
                        "is under 10 um/s for every k and H in range, no wave to ride or measure; "
                        f"the flow must also stay <= {10:g} m/s (no ocean current is faster)"),
    "wave.k": Range(1e-6, 10.0, "rad/m", "wavelength 2 pi/k from 0.63 m to 6300 km"),
    "wave.omega": Range(1e-6, 1.0, "rad/s", "internal waves oscillate below the buoyancy "
                        "frequency N, at most ~0.05 rad/s at sea; the paper's examples use "
                        "0.126 rad/s (50 s period) and leave the real ocean there"),
    "wave.phi": Range(-1e4, 1e4, "rad", "a phase; large values only lose precision"),
    "wave.N": Range(1e-5, 1.0, "rad/s", "buoyancy frequency of the column (ocean: ~1e-3 to "
                    "0.05 rad/s); omega must stay below it", lo_open=False),
    "wave.amplitude": Range(1e-3, 5000.0, "m", "mid-depth displacement, an alternative to alpha: "
                            "from a millimetre (less moves nothing) to below H/pi"),
    "stratification.z": Range(-11000.0, 0.0, "m", "profile heights in the water column [-H, 0], "
                              "strictly monotone"),
    "stratification.N": Range(0.0, 1.0, "rad/s", "buoyancy frequency (ocean: ~1e-3 to 0.05 "
                              "rad/s; thermoclines up to ~0.1)"),
    "stratification.delta_rho": Range(0.0, 50.0, "kg/m^3", "density jump across the tanh "
                                      "pycnocline (sea water spans ~30 kg/m^3 at most; shelf "
                                      "thermoclines 1-5)", lo_open=True),
    "stratification.z_pycnocline": Range(-11000.0, 0.0, "m", "height of the pycnocline's centre, "
                                         "inside the column (-H, 0)", lo_open=True,
                                         hi_open=True),
    "stratification.thickness": Range(0.0, 5000.0, "m", "pycnocline thickness d of "
                                      "sech^2((z - z_p)/d) (shelf thermoclines: 2-20 m)",
                                      lo_open=True),
    "stratification.N_background": Range(0.0, 0.1, "rad/s", "buoyancy frequency outside the "
                                         "pycnocline (0: mixed above and below)"),
    "drifter.u_max": Range(1e-3, 100.0, "m/s", "the buoyancy engine's largest vertical speed "
                           "(buoyancy engines: 0.05-0.3 m/s; below 1 mm/s, 3.6 m an hour, no "
                           "vehicle changes depth in a mission's time)"),
    "drifter.tau": Range(0.0, 1e5, "s", "response time of the vertical speed (0: at once)"),
    "drifter.cd_over_m": Range(0.0, 100.0, "1/s", "drag over mass; > 0 for the drag model"),
    "drifter.pump_rate": Range(0.0, 1e-3, "m^3/s", "the buoyancy pump's largest volume rate "
                               "(0: no rate limit; floats' pumps: ~1-25 cm^3/s, docs/sea.md); "
                               "needs u_max and volume"),
    "drifter.volume": Range(0.0, 0.1, "m^3", "displaced volume change from neutral that gives "
                            "u_max (0: no pump model; floats: ~100-500 cm^3, a few per mille "
                            "of the hull)"),
    "drifter.pump_efficiency": Range(0.0, 1.0, "1", "fraction of the pump's energy that becomes "
                                     "work against the sea pressure (0: no energy budget; "
                                     "hydraulic pumps at depth: ~0.2-0.5); needs u_max and "
                                     "volume"),
    "controller.A": Range(1e-3, 1.0, "1", "magnitude of the virtual law w, dimensionless: at "
                          "least 1e-3 (the fleet closes up at ~A alpha pi/(2H), a thousandth of the "
                          "surface current there) and A < 1/(1 + epsilon), so that w stays inside "
                          "(-1, 1) (ERRATA 7)", hi_open=True),
    "controller.C": Range(1e-6, 100.0, "1/s", "depth-law convergence rate: its time constant 1/C "
                          "at most ~12 days (slower follows no wave: omega >= 1e-6 rad/s)"),
    "controller.M": Range(1e-3, 100.0, "m/s", "depth-rate bound: at least 1 mm/s (3.6 m an hour); "
                          "buoyancy-driven vehicles move 0.05-0.3 m/s, the paper's Fig. 2 uses "
                          "10-20 m/s"),
    "controller.epsilon": Range(1e-3, 10.0, "1", "margin of the theorems' conditions: at least "
                                "0.1 % (a smaller margin is none: the gains met only to their "
                                "rounding)"),
    "simulation.step": Range(1e-4, 3600.0, "s", "communication step; also <= stop_time and at "
                             "most a quarter of the wave period 2 pi/omega"),
    "simulation.stop_time": Range(0.0, 1e7, "s", "up to 116 days", lo_open=True),
    "simulation.record_interval": Range(0.0, 1e7, "s", "rounded to a whole number of steps "
                                        "(at least one)", lo_open=True),
    "simulation.tolerance": Range(1e-6, 1e4, "m", "spread below which the drifters have met: at "
                                  "least a micrometre (no vehicle knows its position better)"),
    "simulation.reference_substeps": Range(1, 1000, "1", "RK4 steps of the reference per "
                                           "communication step"),
    "mission.dwell_time": Range(0.0, 1e6, "s", "time met before a drifter is ready",
                                lo_open=True),
    "mission.noise": Range(0.0, 1.0, "1", "a fraction of each signal's scale (1: noise as "
                           "large as the signal)"),
    "mission.seed": Range(0, 2**31 - 1, "1", "a 32-bit seed: the controllers get it as an "
                          "FMI Integer (seed * 100003 + drifter index, wrapped)"),
    "mission.z1": Range(-11000.0, 0.0, "m", "inside the water column (-H, 0), not mid-depth",
                        lo_open=True, hi_open=True),
    "mission.z2": Range(-11000.0, 0.0, "m", "inside the water column (-H, 0), away from z1 and "
                        "its mirror -H - z1", lo_open=True, hi_open=True),
    "mission.waves": Range(0, 4, "1", "waves the controllers estimate and model (0: as many as "
                           "the data show, up to 4)"),
    "mission.record_time": Range(0.0, 1e6, "s", "several waves: a few beat periods "
                                 "2 pi/|omega_i - omega_j| (docs/multiwave.md)", lo_open=True),
    "link.delay": Range(0.0, 1e4, "s", "from sending a message to its arrival (acoustic modems: "
                        "~1 s per 1.5 km of range, plus the modem's own latency)"),
    "link.period": Range(0.0, 1e4, "s", "one message per period from each drifter to each "
                         "neighbour (acoustic modems: one every few seconds); at least "
                         "simulation.step", lo_open=True),
    "link.loss": Range(0.0, 1.0, "1", "probability that a message is lost (1: nothing ever "
                       "arrives)", hi_open=True),
    "link.seed": Range(0, 2**31 - 1, "1", "a 32-bit seed of the losses and range errors (each "
                       "link draws its own stream from it)"),
    "link.range_sigma": Range(0.0, 1e3, "m", "standard deviation of the measured range (acoustic "
                              "ranging: ~0.1-1 m)"),
    "link.packet_time": Range(0.0, 60.0, "s", "one message's time on the air (acoustic modems: "
                              "packets of 0.1-1 s, WHOI Micro-Modem); tdma only", lo_open=True),
    "link.guard_time": Range(0.0, 60.0, "s", "silence after each packet, so it reaches every "
                             "drifter within its slot: at least the fleet's span / sound_speed "
                             "(0.1 s per 150 m); tdma only"),
    "link.sound_speed": Range(1400.0, 1600.0, "m/s", "sea water: 1450-1550 m/s from polar to "
                              "tropical waters (Mackenzie 1981); tdma only"),
    "link.sound_speed_error": Range(-0.1, 0.1, "1", "relative error of the assumed sound speed "
                                    "(without a profile ~0.003: 1 C of temperature is ~3-4.6 "
                                    "m/s, Medwin 1975)"),
    "link.p_good_bad": Range(0.0, 1.0, "1", "Gilbert-Elliott: chance per message slot of going "
                             "from the good to the bad state"),
    "link.p_bad_good": Range(0.0, 1.0, "1", "Gilbert-Elliott: chance per slot of leaving the "
                             "bad state (1 / the mean bad spell in messages)", lo_open=True),
    "link.loss_good": Range(0.0, 1.0, "1", "Gilbert-Elliott: loss in the good state",
                            hi_open=True),
    "link.loss_bad": Range(0.0, 1.0, "1", "Gilbert-Elliott: loss in the bad state"),
    "sensors.position_sigma": Range(0.0, 1000.0, "m", "acoustic fix error (long-baseline "
                                    "navigation: ~0.1-10 m)"),
    "sensors.position_period": Range(0.0, 86400.0, "s", "one fix per period (acoustic pingers: "
                                     "every 1-60 s); at least the communication step",
                                     lo_open=True),
    "sensors.depth_sigma": Range(0.0, 100.0, "m", "pressure-sensor depth error (~0.01-0.1 % of "
                                 "full scale: 0.01-1 m)"),
    "sensors.seed": Range(0, 2**31 - 1, "1", "a 32-bit seed (seed * 100003 + drifter index, "
                          "wrapped, per controller)"),
    "sensors.model_error": Range(0.0, 1.0, "1", "fraction of the flow the filter's wave model may "
                                 "miss"),
    "sensors.fz_sigma": Range(0.0, 1.0, "m/s", "error of each fz sample (dz/dt from the pressure "
                              "less the own speed through the water: ~1e-3-1e-2 m/s)"),
    "sensors.fz_bias": Range(-1.0, 1.0, "m/s", "constant error of fz (an error of the own speed "
                             "through the water, e.g. a ballasting error)"),
    "sensors.depth_bias": Range(-100.0, 100.0, "m", "constant error of the measured depth "
                                "(pressure-sensor offset: ~0.1 % of full scale)"),
    "sensors.surface_depth": Range(0.0, 100.0, "m", "the pressure-sensor surfacing test: "
                                   "surfaced once the measured depth is within this of 0 (floats: "
                                   "a few dbar); must exceed -depth_bias", lo_open=True),
    "current.speed": Range(0.0, 5.0, "m/s", "steady currents: ~0.1-0.3 m/s on shelves, ~1 m/s in "
                           "straits; 5 m/s is faster than the fastest tidal races"),
    "current.direction": Range(-360.0, 360.0, "deg", "counter-clockwise from +x"),
    "current.m2_amplitude": Range(0.0, 5.0, "m/s", "M2 tidal currents: 0.1-0.3 m/s on shelves, "
                                  "~1 m/s in fjords and straits, a few m/s in the fastest races"),
    "current.m2_phase": Range(-360.0, 360.0, "deg", "a phase lag"),
    "current.m2_direction": Range(-360.0, 360.0, "deg", "counter-clockwise from +x"),
    "current.s2_amplitude": Range(0.0, 5.0, "m/s", "S2 is typically a third to a half of M2"),
    "current.s2_phase": Range(-360.0, 360.0, "deg", "a phase lag"),
    "current.s2_direction": Range(-360.0, 360.0, "deg", "counter-clockwise from +x"),
    "current.shear": Range(-0.1, 0.1, "1/s", "tidal and wind-driven shears: 1e-3 to 1e-2 1/s; "
                           "0.1 1/s is a shear layer's, beyond any column-wide profile"),
    "current.shear_period": Range(0.0, 1e7, "s", "0: steady; 44714 s is M2's"),
    "current.shear_phase": Range(-360.0, 360.0, "deg", "a phase lag"),
    "current.profile": Range(0, 6, "nodes", "nodes of the tabulated profile (FMU parameters: a "
                             "fixed number)"),
    "current.profile[i].z": Range(-11000.0, 0.0, "m", "a node's height: in the water column"),
    "current.profile[i].u": Range(-5.0, 5.0, "m/s", "the current along x at the node, as "
                                  "current.speed"),
    "navigation.beacons": Range(0, MAX_BEACONS, "beacons", "pingers of the positioning array "
                                "(0: no array; a long-baseline array: 2-4)"),
    "navigation.beacons[i].x": Range(-1e6, 1e6, "m", "a pinger's position along x"),
    "navigation.beacons[i].z": Range(-11000.0, 0.0, "m", "a pinger's height: in the water "
                                     "column [-H, 0] (moored or at the surface)"),
    "navigation.sound_speed": Range(1400.0, 1600.0, "m/s", "sea water: ~1450-1550 m/s"),
    "navigation.sound_speed_error": Range(-0.1, 0.1, "1", "relative error of the assumed sound "
                                          "speed (without a profile ~0.003): ranges (1 + e) "
                                          "times too long"),
    "navigation.timing_sigma": Range(0.0, 1.0, "s", "error of a one-way travel time (LBL: "
                                     "~1e-4 s, 0.15 m)"),
    "navigation.max_range": Range(0.0, 1e5, "m", "pingers farther than this are not heard "
                                  "(high-frequency LBL: a few km)", lo_open=True),
    "navigation.outages": Range(0, MAX_OUTAGES, "outages", "periods [t_start, t_end] without "
                                "fixes"),
    "navigation.outages[i]": Range(0.0, 1e7, "s", "an outage's start and end, start < end"),
    "layers.interface": Range(-11000.0, 0.0, "m", "the interface's height at rest: inside the "
                              "water column (-H, 0)", lo_open=True, hi_open=True),
    "layers.upper_speed": Range(1e-6, 10.0, "m/s", "the upper layer's speed amplitude: above "
                                "10 um/s (less moves nothing in a mission) and <= 10 m/s (no "
                                "ocean current is faster); k U must stay below omega; "
                                "not given when mission.estimate (the fleet measures it)"),
    "layers.lower_speed": Range(1e-6, 10.0, "m/s", "the lower layer's, as layers.upper_speed"),
    "layers.margin": Range(0.0, 11000.0, "m", "each depth target's distance from the interface: "
                           "> 0 (a drifter resting on the interface sits on the jump of fx) and "
                           "inside its layer; at sea more than the interface's amplitude a",
                           lo_open=True),
    "layers.band": Range(1e-6, 1e4, "m", "dead band of (L x)_i: at least a micrometre, and above "
                         "the smallest excursion's displacement over A (else every excursion "
                         "overshoots: docs/layered.md)"),
    "grid.period": Range(0.0, 1e8, "s", "time wraps with this period (0: the grid's time axis "
                         "must cover the whole mission); the axis then spans exactly one period, "
                         "its last sample the first's", lo_open=False),
    "drifters": Range(2, 4096, "drifters", "a rendezvous needs two; memory and set-up bound "
                      "the fleet"),
    "drifters[i].x": Range(-1e6, 1e6, "m", "start within 1000 km of the origin"),
    "drifters[i].z": Range(-11000.0, 0.0, "m", "in the water column [-H, 0]"),
    "drifters[i].v": Range(-10.0, 10.0, "m/s", "initial horizontal velocity"),
    # the parameters of the project's other blocks ([blocks.*] parameters = {...}; docs/blocks.md)
    "wave_superposition.alpha<i>": Range(0.0, 1e4, "m^2/s", "wave i's ordering parameter "
                                         "(0 switches it off), as wave.alpha"),
    "wave_superposition.k<i>": Range(1e-6, 10.0, "rad/m", "wave i's wavenumber, as wave.k "
                                     "(0 is no wave: an infinite wavelength)"),
    "wave_superposition.omega<i>": Range(1e-6, 1.0, "rad/s", "wave i's frequency, as wave.omega"),
    "wave_superposition.phi<i>": Range(-1e4, 1e4, "rad", "wave i's initial phase, as wave.phi"),
    "quadratic_drifter.cq_over_m": Range(1e-3, 1e4, "1/m", "quadratic drag over mass, rho Cd "
                                         "A/(2 m): a 50 kg float of 0.1 m^2 has ~1 1/m, Fig. 3's "
                                         "example 40 1/m; below 1e-3 the drag does nothing in a "
                                         "mission, above 1e4 no vehicle is that light for its size"),
}
MAX_FLOW_SPEED = 10.0  #: [m/s] the fastest flow a wave may have (alpha * max(pi/H, k))
NEIGHBOUR_POSITIONS = ("exact", "navigated")  #: sensors.neighbours: whose x a controller hears
#: The keys that take one of a few names, checked before anything starts like RANGES (and listed
#: with them in docs/mission_ranges.md): key -> (choices, what they mean)
CHOICES: dict[str, tuple[tuple[str, ...], str]] = {
    "drifter.model": (tuple(vehicle.MODELS), "first-order Lagrangian (3) or linear drag (2)"),
    "controller.law": (tuple(relative.LAWS), "the paper's (9)/(14) on absolute positions; "
                       "relative: ranges and the wave phase read from the water, no position; "
                       "switching: ranges only (docs/relative_law.md); layered: the two-layer "
                       "wave, a layer chosen at the zeros of sin(theta) (docs/layered.md)"),
    "mission.ascent": (tuple(ascent.ASCENTS), "each drifter rises at M from where the law left "
                       "it, or the fleet levels at the law's centre depth and rises on one "
                       "schedule (docs/mission.md, the ascent)"),
    "simulation.reference_control": (REFERENCE_CONTROL, "the reference's commands held over "
                                     "the step or re-evaluated at every RK4 stage"),
    "simulation.coupling": (COUPLING, "the flow extrapolated along the path over a step, or held"),
    "sensors.neighbours": (NEIGHBOUR_POSITIONS, "the neighbours' true positions, or what each "
                           "sends: its navigated x, v, a (docs/sensing.md, Neighbours)"),
    "link.channel": (CHANNELS, "every link on its own with a given delay and period, or one "
                     "shared half-duplex channel in slots (docs/links.md)"),
}


def check_range(key: str, value, where: str | None = None) -> None:
    """MissionError naming ``where`` (default ``key``), the value and RANGES[key]."""
    r = RANGES[key]
    if value not in r:
        unit = f" {r.unit}" if r.unit and r.unit != "1" else ""
        raise MissionError(f"{where or key}: {_show(value)} is outside {r.text()}{unit} "
                           f"({r.why})")


SECTIONS = {"wave": Wave, "drifter": DrifterModel, "controller": Controller,
             "simulation": Simulation, "mission": Plan, "sensors": Sensing, "link": Link,
             "navigation": Navigation, "layers": Layers, "current": Current}
OPTIONAL_SECTIONS = {"sensors"}  #: sections written out only when they differ from their defaults
SECTION_FIELDS = {"mission": "plan"}  # section name -> Mission field, where they differ
_TOP_LEVEL = set(SECTIONS) | {"drifters", "fleet", "name", "blocks", "site", "metadata",
                              "stratification", "grid"}
FREE_SECTIONS = ("site", "metadata", "fleet", "stratification", "grid")  #: parsed elsewhere (site.py, fleet.py), overridable too


def _number(section: str, key: str, value) -> float:
    return finite_number(f"{section}.{key}", value, MissionError)


def _section(name: str, table) -> object:
    cls = SECTIONS[name]
    if not isinstance(table, dict):
        raise MissionError(f"{name}: expected a table [{name}], got {_show(table)}")
    fields = cls.__dataclass_fields__  # only fields: properties such as n_steps are not keys
    defaults = cls()
    values = {}
    for key, value in table.items():
        if key not in fields:
            known = ", ".join(fields)
            raise MissionError(f"{name}.{_show(key)[1:-1]}: unknown key (known: {known})")
        default = getattr(defaults, key)
        if isinstance(default, tuple):  # a list of pairs ([navigation] beacons, outages)
            values[key] = _pairs(name, key, value)
            continue
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise MissionError(f"{name}.{key}: expected true or false, got {_show(value)}")
            values[key] = value
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise MissionError(f"{name}.{key}: expected a string, got {_show(value)}")
            values[key] = value
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise MissionError(f"{name}.{key}: expected an integer, got {_show(value)}")
            values[key] = value
        else:
            values[key] = _number(name, key, value)
        if f"{name}.{key}" in RANGES:
            check_range(f"{name}.{key}", values[key])
    return cls(**values)


def _pairs(section: str, key: str, value) -> tuple:
    """A list of [a, b] number pairs, each number checked against RANGES."""
    where = f"{section}.{key}"
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2
                                              for p in value):
        raise MissionError(f"{where}: expected a list of pairs [[a, b], ...], got {_show(value)}")
    check_range(where, len(value), f"{where} (count)")
    out = []
    for i, pair in enumerate(value):
        a, b = (_number(section, f"{key}[{i}]", q) for q in pair)
        if key == "profile":
            check_range(f"{where}[i].z", a, f"{where}[{i}].z")
            check_range(f"{where}[i].u", b, f"{where}[{i}].u")
        elif key == "beacons":
            check_range(f"{where}[i].x", a, f"{where}[{i}].x")
            check_range(f"{where}[i].z", b, f"{where}[{i}].z")
        else:
            for q in (a, b):
                check_range(f"{where}[i]", q, f"{where}[{i}]")
        out.append((a, b))
    return tuple(out)


def _positive(section: str, obj, *keys: str) -> None:
    for key in keys:
        if not getattr(obj, key) > 0:
            raise MissionError(f"{section}.{key}: must be > 0, got {getattr(obj, key)!r}")


def _wave_table(table, f: float = 0.0) -> dict:
    """``[wave]`` with omega from N (mode-1 dispersion, Coriolis f of the site) and alpha from
    amplitude where they are not given; both given: checked against each other
    (``_validate_wave``)."""
    if not isinstance(table, dict):
        return table
    table = dict(table)
    defaults = Wave()

    def given(key):
        return _number("wave", key, table[key]) if key in table else getattr(defaults, key)

    for key in ("H", "k", "N", "amplitude"):
        if key in table and not given(key) > 0:
            raise MissionError(f"wave.{key}: must be > 0, got {table[key]!r}")
    for key in ("N", "amplitude"):  # they make omega and alpha: their own range first
        if key in table:
            check_range(f"wave.{key}", given(key))
    if "N" in table and "omega" not in table:
        table["omega"] = dispersion.mode1_omega(given("N"), given("k"), given("H"), f)
    if "amplitude" in table:
        alpha = dispersion.alpha_from_amplitude(given("amplitude"), given("k"), given("omega"))
        if "alpha" in table and not math.isclose(given("alpha"), alpha, rel_tol=1e-9):
            raise MissionError(f"wave.alpha: {table['alpha']!r} contradicts wave.amplitude = "
                               f"{table['amplitude']!r} m (which means alpha = {alpha:.6g} "
                               f"m^2/s); give one of them")
        table["alpha"] = alpha
    return table


def _validate_wave(w: Wave, f: float = 0.0) -> None:
    _positive("wave", w, "H", "k", "omega")
    if w.N is not None and not w.omega < w.N:
        raise MissionError(f"wave.omega: {w.omega:.6g} rad/s is not below the buoyancy frequency "
                           f"N = {w.N:.6g} rad/s: no internal wave oscillates that fast")
    if f != 0.0 and not w.omega > abs(f):
        raise MissionError(f"wave.omega: {w.omega:.6g} rad/s is not above the site's Coriolis "
                           f"|f| = {abs(f):.6g} rad/s: no internal wave oscillates that slowly")
    if w.N is not None:  # the (k, omega) wave needs at least this N (mode 1, rotation f)
        needed = dispersion.required_N(w.k, w.omega, w.H, f)
        if w.N < needed * (1.0 - 1e-9):
            raise MissionError(f"wave.omega: {w.omega:.6g} rad/s at k = {w.k:.6g} rad/m in "
                               f"H = {w.H:g} m needs N >= {needed:.6g} rad/s (mode 1, f = "
                               f"{f:.3g} rad/s), got N = {w.N:.6g} rad/s: with that N the "
                               f"wave is {dispersion.mode1_omega(w.N, w.k, w.H, f):.6g} rad/s")
    if w.amplitude is not None and not w.amplitude < w.H / math.pi:
        raise MissionError(f"wave.amplitude: {w.amplitude!r} m is not below H/pi = "
                           f"{w.H / math.pi:.4g} m: the surface current would outrun the wave "
                           f"(U/c = pi amplitude/H >= 1), far outside linear theory")


def _check_in_column(where: str, z: float, H: float, inside: bool = False, what: str = "") -> None:
    """A height in the water column: [-H, 0], or strictly inside it (-H, 0) (one line if not)."""
    if inside and not -H < z < 0.0:
        raise MissionError(f"{where}: {what}must lie inside the water column (-H, 0) = "
                           f"({-H:g}, 0), got {z!r}")
    if not inside and not -H <= z <= 0.0:
        raise MissionError(f"{where}: {what}{z!r} m is outside the water column [-H, 0] = "
                           f"[{-H:g}, 0]")


def _validate(m: Mission) -> None:
    _validate_wave(m.wave, m.coriolis_f)
    w = m.wave
    if m.drifter.model not in vehicle.MODELS:
        raise MissionError(f"drifter.model: expected one of {sorted(vehicle.MODELS)}, "
                           f"got {_show(m.drifter.model)}")
    try:
        vehicle.by_name(m.drifter.model, m.drifter.cd_over_m).validate()
    except ValueError as exc:
        raise MissionError(f"drifter.cd_over_m: {exc}, got {m.drifter.cd_over_m!r}") from None
    speed = w.alpha * max(math.pi / w.H, w.k)
    if speed > MAX_FLOW_SPEED:
        raise MissionError(f"wave.alpha: {w.alpha!r} gives a flow of {speed:.3g} m/s "
                           f"(alpha * max(pi/H, k) with H = {w.H:g} m, k = {w.k:g} rad/m); "
                           f"must be <= {MAX_FLOW_SPEED:g} m/s")
    if m.controller.A * (1 + m.controller.epsilon) >= 1:
        raise MissionError(f"controller.A: must be < 1/(1 + epsilon) = "
                           f"{1 / (1 + m.controller.epsilon):.4g} so |w| < 1 (why: `drifters guide "
                           f"mission`, controller), "
                           f"got {m.controller.A!r}")
    if m.controller.law not in CHOICES["controller.law"][0]:
        raise MissionError(f"controller.law: expected one of {list(CHOICES['controller.law'][0])}, "
                           f"got {_show(m.controller.law)}")
    if m.plan.ascent not in CHOICES["mission.ascent"][0]:
        raise MissionError(f"mission.ascent: expected one of {list(CHOICES['mission.ascent'][0])}, "
                           f"got {_show(m.plan.ascent)}")
    s = m.simulation
    if s.reference_control not in REFERENCE_CONTROL:
        raise MissionError(f"simulation.reference_control: expected one of "
                           f"{list(REFERENCE_CONTROL)}, got {_show(s.reference_control)}")
    if s.coupling not in COUPLING:
        raise MissionError(f"simulation.coupling: expected one of {list(COUPLING)}, "
                           f"got {_show(s.coupling)}")
    if s.step > s.stop_time:
        raise MissionError(f"simulation.step: larger than stop_time ({s.step} > {s.stop_time})")
    period = 2 * math.pi / w.omega
    if s.step > period / 4:
        raise MissionError(f"simulation.step: {s.step!r} s does not resolve the wave period "
                           f"2 pi/omega = {period:.4g} s (at most a quarter of it)")
    if m.link is None and any(role == "link" for role, _ in m.blocks):
        raise MissionError("blocks.link: the mission has no [link] table (without it the "
                           "neighbours' signals are wired directly and no link is used)")
    if m.link is not None:
        _validate_link(m)
    p = m.plan
    if m.stratification is not None and p.waves != 1:
        raise MissionError(f"mission.waves: with [stratification] the controllers model one "
                           f"mode-1 wave of the profile (several waves need uniform N), got "
                           f"{p.waves!r}")
    if m.stratification is not None:  # the mode's own checks (StructuredEstimator) apply
        p = Plan()
    # the estimation depths on cos(pi z / H); the layered law's (a depth per layer) are
    # _validate_layers' to check
    d = Plan() if m.controller.law == "layered" else p
    for key in ("z1", "z2"):
        z = getattr(d, key)
        if z is not None:
            _check_in_column(f"mission.{key}", z, w.H, inside=True, what="estimation depth ")
        if z is not None and abs(math.cos(math.pi * z / w.H)) < 1e-9:
            raise MissionError(f"mission.{key}: mid-depth has no horizontal flow to time, got {z!r}")
    if d.z1 is not None and d.z2 is not None and \
            abs(math.cos(math.pi * d.z1 / w.H) ** 2 - math.cos(math.pi * d.z2 / w.H) ** 2) < 1e-6:
        raise MissionError(f"mission.z2: must differ from z1 (and from its mirror image about "
                           f"mid-depth, -H - z1), got z1 = {d.z1!r}, z2 = {d.z2!r}")
    if p.waves != 1 and not p.estimate:
        _validate_given_waves(m)
    if p.waves != 1 and m.controller.law not in ("paper", "switching", "relative"):
        raise MissionError(f"mission.waves: several waves work with controller.law = "
                           f"\"paper\", \"relative\" or \"switching\", not "
                           f"{m.controller.law!r}")
    if p.waves != 1 and p.estimate and m.current is not None and p.current_aware:
        raise MissionError("current: the several-waves estimator models still water (its period "
                           "check refuses a Doppler-shifted wave); with a [current] estimate one "
                           "wave (mission.waves = 1), give the waves (mission.estimate = false) "
                           "or set mission.current_aware = false")
    if p.waves != 1 and m.controller.law == "relative" and not p.estimate:
        raise MissionError("mission.waves: the relative law reads several waves' phases from "
                           "fz starting from its position at the end of its estimation; given "
                           "the waves (estimate = false) it never knows one: estimate them")
    if m.stratification is not None:
        _validate_mode(m)
    if m.stratification is not None and m.controller.law != "paper":
        raise MissionError(f"controller.law: {m.controller.law!r} reads the phase of the wave "
                           "(1) from the water; with [stratification] only \"paper\" knows the "
                           "mode's structure")
    sn = m.sensors
    if sn.position_sigma > 0.0 and sn.position_period is None:
        raise MissionError(f"sensors.position_sigma: {sn.position_sigma!r} m needs "
                           f"sensors.position_period (s, one fix per period)")
    if sn.position_period is not None and sn.position_period < s.step:
        raise MissionError(f"sensors.position_period: {sn.position_period!r} s is shorter than "
                           f"the communication step simulation.step = {s.step!r} s (at most one "
                           f"fix per step)")
    _validate_neighbours(m)
    _validate_engine(m)
    if sn.surface_depth is not None and not sn.surface_depth > -sn.depth_bias:
        raise MissionError(f"sensors.surface_depth: {sn.surface_depth!r} m must exceed "
                           f"-depth_bias = {-sn.depth_bias!r} m (at the surface the sensor reads "
                           f"depth_bias: the surfacing test would never pass)")
    _validate_navigation(m)
    _validate_layers(m)
    _validate_current(m)
    if len(m.drifters) < 2:
        raise MissionError(f"[[drifters]]: a rendezvous needs at least 2 drifters "
                           f"([[drifters]] tables or a [fleet]; `drifters guide mission`), "
                           f"got {len(m.drifters)}")
    for i, d in enumerate(m.drifters):
        _check_in_column(f"drifters[{i}].z", d.z, w.H)
    if m.grid is not None:
        _validate_grid(m)


def _validate_neighbours(m: Mission) -> None:
    """sensors.neighbours: one of its names; "navigated" needs a navigation filter and a law that
    reads positions."""
    sn = m.sensors
    if sn.neighbours not in NEIGHBOUR_POSITIONS:
        raise MissionError(f"sensors.neighbours: expected one of {list(NEIGHBOUR_POSITIONS)}, "
                           f"got {_show(sn.neighbours)}")
    if sn.neighbours != "navigated":
        return
    if sn.position_period is None:
        raise MissionError('sensors.neighbours: "navigated" needs the navigation filter '
                           '(sensors.position_period, s: the own position from fixes)')
    if m.controller.law in relative.RANGE_LAWS:
        raise MissionError(f'sensors.neighbours: "navigated" gives positions; controller.law '
                           f'{_show(m.controller.law)} reads ranges, no position')


def _validate_engine(m: Mission) -> None:
    """The pump model needs the speed it drives (u_max) and the volume that gives it."""
    d = m.drifter
    for key in ("pump_rate", "pump_efficiency"):
        if getattr(d, key) > 0.0 and (d.u_max is None or not d.volume > 0.0):
            raise MissionError(f"drifter.{key}: {getattr(d, key)!r} needs drifter.u_max and "
                               f"drifter.volume (the displaced volume that gives u_max, m^3)")


def _validate_current(m: Mission) -> None:
    cur = m.current
    if cur is None:
        return
    zs = [z for z, _ in cur.profile]
    for i, z in enumerate(zs):
        _check_in_column(f"current.profile[{i}].z", z, m.wave.H)
    for i in range(1, len(zs)):
        if not zs[i] > zs[i - 1]:
            raise MissionError(f"current.profile[{i}].z: {zs[i]!r} m is not above the node before "
                               f"it ({zs[i - 1]!r} m): the heights must increase")


def _validate_navigation(m: Mission) -> None:
    nav = m.navigation
    if nav is None:
        return
    if m.sensors.position_period is None:
        raise MissionError("navigation: needs sensors.position_period (s, one fix attempt per "
                           "period)")
    for i, (_, z) in enumerate(nav.beacons):
        _check_in_column(f"navigation.beacons[{i}].z", z, m.wave.H)
    for i, (t0, t1) in enumerate(nav.outages):
        if not t0 < t1:
            raise MissionError(f"navigation.outages[{i}]: start {t0!r} s must be before end "
                               f"{t1!r} s")
    if not nav.beacons:  # no array: no absolute position after deployment
        if m.controller.law == "paper":
            raise MissionError("controller.law: 'paper' needs absolute positions, but "
                               "[navigation] has no beacons (no array: no fixes after "
                               "deployment); use law = 'relative' or 'switching', which read "
                               "only ranges (docs/sensing.md)")
        if m.plan.estimate:
            raise MissionError("mission.estimate: the estimator times displacements (Lemma 4.2) "
                               "and needs position fixes, but [navigation] has no beacons; give "
                               "the wave (estimate = false) or an array")


_TDMA_ONLY = ("packet_time", "guard_time", "sound_speed")
_BURST_KEYS = ("p_good_bad", "p_bad_good", "loss_good", "loss_bad")


def _resolve_link(lk: Link) -> Link:
    """The fixed channel's delay and period where they are not given."""
    if lk.channel != "fixed":
        return lk
    return replace(lk, **{k: v for k, v in LINK_DEFAULTS.items() if getattr(lk, k) is None})


def _validate_given_waves(m: Mission) -> None:
    """Several waves given (estimate = false): the controllers get the waves of the
    superposition ocean (orchestrator/system.py given_waves), so there must be one, with as
    many waves as mission.waves says (0: all it has)."""
    spec = dict(m.blocks).get("ocean")
    if spec is None or Path(spec.fmu).stem != "wave_superposition":
        raise MissionError("mission.waves: controllers given several waves (estimate = false) "
                           "are given those of a wave_superposition ocean ([blocks.ocean]); "
                           "this mission has none")
    renamed = dict(spec.map)
    values = WaveSuperposition.parameter_values(
        {renamed.get(name, name): value for name, value in spec.parameters})
    count = sum(1 for i in range(1, WaveSuperposition.WAVES + 1) if values[f"alpha{i}"] > 0.0)
    if m.plan.waves not in (0, count):
        raise MissionError(f"mission.waves: {m.plan.waves} waves given (estimate = false), but "
                           f"the wave_superposition ocean has {count}")


def _validate_link(m: Mission) -> None:
    """``[link]``'s keys against each other, the step and the fleet (one line each)."""
    lk, step = m.link, m.simulation.step
    if lk.channel not in CHANNELS:
        raise MissionError(f"link.channel: expected one of {list(CHANNELS)}, "
                           f"got {_show(lk.channel)}")
    if lk.tdma:
        for key, why in (("delay", "packet_time + range / sound_speed"),
                         ("period", "the number of drifters times packet_time + guard_time")):
            if getattr(lk, key) is not None:
                raise MissionError(f"link.{key}: with channel = \"tdma\" it is {why}; drop "
                                   f"link.{key}")
        for key in ("packet_time", "guard_time"):
            if getattr(lk, key) is None:
                raise MissionError(f"link.{key}: channel = \"tdma\" needs it (s; "
                                   f"docs/links.md)")
        slots = lk.slot / step
        if abs(slots - round(slots)) > 1e-6 * max(1.0, slots) or round(slots) < 1:
            raise MissionError(f"link.packet_time: packet_time + guard_time = {lk.slot:g} s must "
                               f"be a whole number of simulation.step = {step!r} s (every slot "
                               f"starts on the communication grid)")
        xs = [d.x for d in m.drifters]
        span = max(xs) - min(xs) if xs else 0.0
        if span / lk.speed_of_sound > lk.guard_time * (1 + 1e-9):
            raise MissionError(f"link.guard_time: {lk.guard_time!r} s is shorter than the "
                               f"fleet's span over sound_speed ({span:g} m / "
                               f"{lk.speed_of_sound:g} m/s = {span / lk.speed_of_sound:.3g} s): "
                               f"a packet would reach a drifter in the next one's slot")
    else:
        for key in _TDMA_ONLY:
            if getattr(lk, key) is not None:
                raise MissionError(f"link.{key}: only with channel = \"tdma\"")
        if lk.period < step * (1 - 1e-9):
            raise MissionError(f"link.period: {lk.period!r} s is shorter than simulation.step = "
                               f"{step!r} s (a link sends at most one message per step)")
    given = [k for k in _BURST_KEYS if getattr(lk, k) is not None]
    if given:
        for key in ("p_good_bad", "p_bad_good"):
            if getattr(lk, key) is None:
                raise MissionError(f"link.{key}: the Gilbert-Elliott loss ({', '.join(given)} "
                                   f"given) needs p_good_bad and p_bad_good")
        if lk.loss > 0.0:
            raise MissionError(f"link.loss: {lk.loss!r} with the Gilbert-Elliott loss "
                               f"(link.p_good_bad): its states give the losses; drop link.loss")
        try:
            link.hop_time(0.0, 1.0, 0.0, burst=lk.burst)
        except ValueError as exc:
            raise MissionError(f"link.p_bad_good: {exc}") from None


def _validate_mode(m: Mission) -> None:
    """The law tracks |w| <= A with the mode's d, which spans [d_bot, 1] (modes.Structure): A
    (1 + epsilon) must stay inside it, as ERRATA 7 asks of cos(pi z/H)'s [-1, 1]."""
    from fmus.model import modes

    s = modes.Structure(modes.Mode(m.stratification.profile(m.wave.H), m.wave.k, m.coriolis_f))
    reach = min(1.0, abs(s.d_bot))
    c = m.controller
    if c.A * (1 + c.epsilon) >= reach:
        raise MissionError(f"controller.A: must be < |d_bot| / (1 + epsilon) = "
                           f"{reach / (1 + c.epsilon):.4g}: the mode's horizontal flow below "
                           f"its zero reaches only {abs(s.d_bot):.3g} of the flow above "
                           f"(docs/stratification.md), got {c.A!r}")
    p, d = m.plan, {}
    for key in ("z1", "z2"):  # the estimation depths on the long wave's structure
        z = getattr(p, key)
        if z is None:
            continue
        _check_in_column(f"mission.{key}", z, m.wave.H, inside=True, what="estimation depth ")
        d[key] = modes.Structure(modes.Mode(m.stratification.profile(m.wave.H), 0.0)).d(z)[0]
        if abs(d[key]) < 1e-9:
            raise MissionError(f"mission.{key}: the mode's horizontal flow vanishes at "
                               f"{z!r} m: nothing to time there")
    if len(d) == 2 and abs(d["z1"] ** 2 - d["z2"] ** 2) < 1e-6:
        raise MissionError(f"mission.z2: the mode's flow has the same magnitude at z1 = "
                           f"{p.z1!r} and z2 = {p.z2!r} m (Lemma 4.2 needs two)")


def lower_speed(m: Mission) -> float:
    """U_l of [layers]: given, or from no net flux (U_u z_u = U_l (H - z_u))."""
    ly = m.layers
    if ly.lower_speed is not None:
        return ly.lower_speed
    z_u = -ly.interface
    return ly.upper_speed * z_u / (m.wave.H - z_u)


def _validate_layers(m: Mission) -> None:
    """The layered law needs [layers] (and [layers] the law), the phase and the layers given or
    estimated (mission.estimate), absolute positions wired directly and first-order drifters;
    the layer targets inside their layers and a phase that keeps running (docs/layered.md,
    "When it converges")."""
    ly, law = m.layers, m.controller.law
    if ly is None:
        if law == "layered":
            raise MissionError("controller.law: 'layered' needs a [layers] table (interface, "
                               "upper_speed: the two-layer water it is given; docs/layered.md)")
        return
    if law != "layered":
        raise MissionError(f"layers: only controller.law = 'layered' reads [layers], the law is "
                           f"{_show(law)}")
    H = m.wave.H
    if m.plan.estimate:
        _validate_layer_estimation(m)
        return
    if ly.upper_speed is None:
        raise MissionError("layers.upper_speed: missing (the upper layer's speed amplitude U_u, "
                           "m/s)")
    _check_in_column("layers.interface", ly.interface, H, inside=True)
    room = min(-ly.interface, H + ly.interface)
    if not ly.margin < room:
        raise MissionError(f"layers.margin: {ly.margin!r} m puts a depth target outside its "
                           f"layer (at most {room:.6g} m: the thinner layer's thickness)")
    fastest = max(ly.upper_speed, lower_speed(m))
    if not m.wave.k * fastest < m.wave.omega:
        raise MissionError(f"layers.upper_speed: k U = {m.wave.k * fastest:.4g} rad/s is not "
                           f"below omega = {m.wave.omega:.4g} rad/s (a drifter would ride the "
                           f"wave and sin(theta) stop changing sign: no layer decisions)")
    _validate_layered_fleet(m)


def _validate_layered_fleet(m: Mission) -> None:
    """What the layered law needs whether it is given the layers or estimates them."""
    if m.controller.A > 0.5:
        raise MissionError(f"controller.A: the layered law moves A |(L x)_i| per excursion and "
                           f"needs A <= 1/2 (each step a convex combination of the neighbours), "
                           f"got {m.controller.A!r}")
    if m.link is not None:
        raise MissionError("link: the layered law reads its neighbours' positions directly; it "
                           "has no model of delayed messages (remove [link])")
    if vehicle.by_name(m.drifter.model, m.drifter.cd_over_m).order != 1:
        raise MissionError(f"drifter.model: the layered law is written for first-order "
                           f"drifters (3), got {_show(m.drifter.model)}")


def _validate_layer_estimation(m: Mission) -> None:
    """The layered law that estimates the two-layer wave (twolayer.TwoLayerEstimator): the
    layers' speeds and the interface are measured, not given; the estimation depths (one in each
    layer: mission.z1, z2, default 0.1 H from the surface and from the bottom) inside the column
    and apart; the margin inside the column's half (the layers are only known at run time)."""
    if m.current is not None and m.plan.current_aware:
        raise MissionError("current: the two-layer estimator models still water (its period "
                           "check refuses a Doppler-shifted wave); with a [current] give the "
                           "layers and the phase (mission.estimate = false) or remove [current]")
    ly, H, p = m.layers, m.wave.H, m.plan
    for key in ("upper_speed", "lower_speed"):
        if getattr(ly, key) is not None:
            raise MissionError(f"layers.{key}: the fleet estimates it (mission.estimate = true); "
                               "remove it, or set estimate = false to give the layers")
    if m.sensors.active:
        raise MissionError("sensors: the navigation filter models the mode-1 wave (1), not the "
                           "two-layer wave the layered law estimates; remove [sensors] or set "
                           "mission.estimate = false")
    for key in ("z1", "z2"):
        z = getattr(p, key)
        if z is not None:
            _check_in_column(f"mission.{key}", z, H, inside=True, what="estimation depth ")
    if p.z1 is not None and p.z2 is not None and p.z1 == p.z2:
        raise MissionError(f"mission.z2: must differ from z1 (one depth in each layer), got "
                           f"z1 = z2 = {p.z1!r}")
    if not 0.0 < ly.margin < 0.5 * H:
        raise MissionError(f"layers.margin: {ly.margin!r} m must lie in (0, H/2) = "
                           f"(0, {0.5 * H:g}) m (each target inside its layer)")
    _validate_layered_fleet(m)


def _drifters(rows) -> tuple[Start, ...]:
    if not isinstance(rows, list):
        raise MissionError("[[drifters]]: expected an array of tables [[drifters]]")
    r = RANGES["drifters"]
    if len(rows) > r.hi:
        raise MissionError(f"[[drifters]]: {len(rows)} drifters is outside {r.text()} ({r.why})")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise MissionError(f"drifters[{i}]: expected a table with x, z (and v), "
                               f"got {_show(row)}")
        for key in row:
            if key not in ("x", "z", "v"):
                raise MissionError(f"drifters[{i}].{_show(key)[1:-1]}: unknown key "
                                   f"(known: x, z, v)")
        for key in ("x", "z"):
            if key not in row:
                raise MissionError(f"drifters[{i}].{key}: missing")
        values = {k: _number(f"drifters[{i}]", k, v) for k, v in row.items()}
        for k, v in values.items():
            check_range(f"drifters[i].{k}", v, f"drifters[{i}].{k}")
        out.append(Start(**values))
    return tuple(out)


def _block_fmu(where: str, name: str, base: Path) -> Path:
    """A path to an FMU file (relative to the mission), or one of this project's block names (its
    path in build/fmus; parsing builds nothing: the run builds it if needed, cosim.blocks_for)."""
    from . import build

    if not name.endswith(".fmu") and name in build.ALL_BLOCKS:
        return build.fmu_path(name)
    try:
        fmu = (base / name).resolve()
        found = fmu.is_file()
    except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, a NUL byte, ...
        raise MissionError(f"{where}.fmu: {_show(name)}: not a usable path ({exc})") from None
    if not found:
        raise MissionError(f"{where}.fmu: no such file {_show(str(fmu), 200)} (project blocks: "
                           f"{', '.join(build.ALL_BLOCKS)})")
    return fmu


def _blocks(table, base: Path) -> tuple[tuple[str, BlockSpec], ...]:
    if not isinstance(table, dict):
        raise MissionError("blocks: expected tables [blocks.ocean], [blocks.vehicle], ...")
    out = []
    for role, spec in table.items():
        where = f"blocks.{_show(role)[1:-1]}"
        if role not in BLOCK_ROLES:
            raise MissionError(f"{where}: unknown role (known: {', '.join(BLOCK_ROLES)})")
        if not isinstance(spec, dict):
            raise MissionError(f"{where}: expected a table")
        for key in spec:
            if key not in ("fmu", "map", "parameters"):
                raise MissionError(f"{where}.{_show(key)[1:-1]}: unknown key "
                                   f"(known: fmu, map, parameters)")
        if not isinstance(spec.get("fmu"), str):
            raise MissionError(f"{where}.fmu: expected the path of an FMU file or a project "
                               f"block name")
        mapping = spec.get("map", {})
        if not isinstance(mapping, dict) or not all(isinstance(v, str) for v in mapping.values()):
            raise MissionError(f"{where}.map: expected {{ fmu_name = \"contract_name\", ... }}")
        seen = {}
        for fmu_name, contract in mapping.items():
            if contract in seen:
                raise MissionError(f"{where}.map: {_show(seen[contract])} and {_show(fmu_name)} "
                                   f"both map to {_show(contract)}; a map must be one-to-one")
            seen[contract] = fmu_name
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            raise MissionError(f"{where}.parameters: expected {{ name = value, ... }}")
        for name, value in params.items():
            if not isinstance(value, (bool, int, float)):
                raise MissionError(f"{where}.parameters.{_show(name)[1:-1]}: expected a number "
                                   f"or boolean, got {_show(value)}")
        fmu = _block_fmu(where, spec["fmu"], base)
        out.append((role, BlockSpec(fmu, tuple(mapping.items()), tuple(params.items()))))
    return tuple(out)


TANH_KEYS = ("delta_rho", "z_pycnocline", "thickness", "N_background")
STRATIFICATION_KEYS = ("z", "N", *TANH_KEYS, "ctd")


def _stratification(table, H: float, base: Path) -> Stratification:
    """``[stratification]``: a table (z, N), the tanh pycnocline (delta_rho, z_pycnocline,
    thickness, N_background) or a CTD file (ctd); one of them."""
    from fmus.model import stratification as strat
    from . import ctd

    if not isinstance(table, dict):
        raise MissionError("stratification: expected a table [stratification]")
    for key in table:
        if key not in STRATIFICATION_KEYS:
            raise MissionError(f"stratification.{_show(key)[1:-1]}: unknown key (known: "
                               f"{', '.join(STRATIFICATION_KEYS)})")
    forms = [f for f, keys in (("table", ("z", "N")), ("tanh", TANH_KEYS), ("ctd", ("ctd",)))
             if any(k in table for k in keys)]
    if len(forms) != 1:
        raise MissionError("stratification: give exactly one of a table (z, N), a tanh "
                           "pycnocline (delta_rho, z_pycnocline, thickness) or a CTD file (ctd), "
                           f"got {' and '.join(forms) or 'none'}")
    form = forms[0]
    try:
        if form == "table":
            arrays = {}
            for key in ("z", "N"):
                values = table.get(key)
                if not isinstance(values, list):
                    raise MissionError(f"stratification.{key}: expected an array of numbers")
                arrays[key] = [_number("stratification", key, v) for v in values]
                for v in arrays[key]:
                    check_range(f"stratification.{key}", v)
            profile = strat.Profile(arrays["z"], [n * n for n in arrays["N"]], H,
                                    "stratification")
        elif form == "tanh":
            for key in TANH_KEYS[:3]:
                if key not in table:
                    raise MissionError(f"stratification.{key}: missing (the tanh pycnocline "
                                       f"needs {', '.join(TANH_KEYS[:3])})")
            v = {k: _number("stratification", k, table[k]) for k in TANH_KEYS if k in table}
            for k, x in v.items():
                check_range(f"stratification.{k}", x)
            profile = strat.tanh_profile(H, v["delta_rho"], v["z_pycnocline"], v["thickness"],
                                         v.get("N_background", 0.0))
        else:
            if not isinstance(table["ctd"], str):
                raise MissionError("stratification.ctd: expected the path of a CSV or CF "
                                   "NetCDF file")
            profile = ctd.read(base / table["ctd"], H)
    except (strat.ProfileError, ctd.CTDError) as exc:
        raise MissionError(f"stratification: {exc}") from None
    if profile.z.size > strat.TABLE:
        raise MissionError(f"stratification: {profile.z.size} points; a table holds at most "
                           f"{strat.TABLE} (a CTD file is resampled, a table is not)")
    pairs = tuple((float(z), float(n2) ** 0.5) for z, n2 in zip(profile.z, profile.N2))
    return Stratification(pairs, form)


def _stratified_omega(sections: dict, strat_spec: Stratification, f: float) -> None:
    """[wave] omega of mode 1 at k (fmus/model/modes.py): computed, or a given one checked."""
    from fmus.model import modes

    wave = sections.get("wave", {})
    if not isinstance(wave, dict):
        return
    H, k = (_number("wave", key, wave[key]) if key in wave else getattr(Wave(), key)
            for key in ("H", "k"))
    check_range("wave.k", k)
    try:
        omega = modes.Mode(strat_spec.profile(H), k, f).omega
    except (modes.ModeError, ValueError) as exc:
        raise MissionError(f"stratification: {exc}") from None
    if "omega" in wave and not math.isclose(_number("wave", "omega", wave["omega"]), omega,
                                            rel_tol=1e-6):
        raise MissionError(f"wave.omega: {wave['omega']!r} rad/s is not mode 1 of the "
                           f"stratification at k = {k:g} rad/m (omega = {omega:.10g}); "
                           "leave it out to take the mode's")
    sections["wave"] = {**wave, "omega": omega}


def parse_override(text: str) -> tuple[str, object]:
    """'section.key=value' -> ('section.key', value); value is TOML, else a plain string."""
    if "=" not in text:
        raise MissionError(f"--set {_show(text)[1:-1]}: expected section.key=value")
    path, raw = text.split("=", 1)
    if len(raw) > 1000:
        raise MissionError(f"--set {_show(path.strip())[1:-1]}: a value of {len(raw)} "
                           f"characters (at most 1000)")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except (tomllib.TOMLDecodeError, ValueError, RecursionError, KeyError):
        value = raw.strip()
    return path.strip(), value


_DRIFTER_KEY = re.compile(r"drifters\[(\d{1,6})\]\.(\w+)")


def apply_override(table: dict, key: str, value, what: str | None = None) -> None:
    """Set ``section.key`` or ``drifters[i].key`` in a parsed mission table, in place.

    Only the shape is checked here (known section, existing drifter); the value and an unknown key
    are checked by ``from_table`` like any value of the file.  ``what`` names the source in errors.
    """
    what = _show(what or key, 80).strip("'\"")
    match = _DRIFTER_KEY.fullmatch(key)
    if match:
        index, name = int(match.group(1)), match.group(2)
        rows = table.get("drifters", [])
        if not isinstance(rows, list) or index >= len(rows):
            count = len(rows) if isinstance(rows, list) else 0
            raise MissionError(f"{what}: no drifters[{index}] (the mission has {count} drifters)")
        if not isinstance(rows[index], dict):
            raise MissionError(f"{what}: drifters[{index}] is not a table "
                               f"(got {_show(rows[index])})")
        rows[index][name] = value
        return
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise MissionError(f"{what}: expected section.key or drifters[i].key")
    section, name = parts
    if section not in SECTIONS and section not in FREE_SECTIONS:
        raise MissionError(f"{what}: unknown section {_show(section)} (known: "
                           f"{', '.join(sorted([*SECTIONS, *FREE_SECTIONS]))}, drifters[i])")
    sub = table.setdefault(section, {})
    if not isinstance(sub, dict):
        raise MissionError(f"{what}: {section} is not a table")
    sub[name] = value


def from_table(table: dict, name: str = "mission", base: Path | None = None) -> Mission:
    """Validate a parsed TOML table into a Mission; relative FMU paths are taken from ``base``."""
    if not isinstance(table, dict):
        raise MissionError(f"expected a mission table, got {_show(table)}")
    for key in table:
        if key not in _TOP_LEVEL:
            raise MissionError(f"{_show(key)[1:-1]}: unknown section "
                               f"(known: {', '.join(sorted(_TOP_LEVEL))})")
    title = table.get("name", name)
    if not isinstance(title, str) or not 0 < len(title) <= 200 or not title.isprintable():
        raise MissionError(f"name: expected a printable string of 1 to 200 characters, "
                           f"got {_show(title)}")
    sections = dict(table)
    try:
        site = parse_site(table["site"]) if "site" in table else None
        metadata = parse_metadata(table.get("metadata", {}))
    except SiteError as exc:
        raise MissionError(str(exc)) from None
    strat_spec = None
    if "stratification" in table:  # omega of the profile's mode 1 (before alpha from amplitude)
        raw = sections.get("wave", {})
        H = _number("wave", "H", raw["H"]) if isinstance(raw, dict) and "H" in raw else Wave().H
        check_range("wave.H", H)
        strat_spec = _stratification(table["stratification"], H, base or Path.cwd())
        f = 0.0 if site is None else Mission(site=site).coriolis_f
        _stratified_omega(sections, strat_spec, f)
    if "wave" in sections:  # omega from N, alpha from amplitude (fmus/model/dispersion.py)
        sections["wave"] = _wave_table(sections["wave"],
                                       0.0 if site is None else Mission(site=site).coriolis_f)
    parts = {SECTION_FIELDS.get(key, key): _section(key, sections[key]) for key in SECTIONS
             if key in sections}
    drifters = _drifters(table.get("drifters", []))
    if "fleet" in table:  # [fleet]: a line or a random box of drifters, after any [[drifters]]
        try:
            rows = fleet_mod.expand(table["fleet"], parts.get("wave", Wave()).H)
        except fleet_mod.FleetError as exc:
            raise MissionError(str(exc)) from None
        drifters += tuple(Start(**row) for row in rows)
    if "link" in parts:
        parts["link"] = _resolve_link(parts["link"])
    blocks = _blocks(table.get("blocks", {}), base or Path.cwd())
    if strat_spec is not None:  # its ocean block, unless one is given
        from . import build

        if "ocean" not in dict(blocks):
            blocks = (("ocean", BlockSpec(build.fmu_path("stratified_wave"))), *blocks)
    grid = None
    if "grid" in table:
        if strat_spec is not None:
            raise MissionError("grid: a gridded flow is the whole ocean; leave [stratification] "
                               "out")
        grid, blocks = _grid(table["grid"], base or Path.cwd(), blocks)
    mission = Mission(**parts, drifters=drifters, name=title, blocks=blocks,
                      site=site, metadata=metadata, stratification=strat_spec, grid=grid)
    _validate(mission)
    return mission


GRID_KEYS = ("file", "period")


def _grid(table, base: Path, blocks) -> tuple[Grid, tuple]:
    """``[grid]``: the file read and checked (orchestrator/grid_input.py), and the mission's blocks
    with the gridded_ocean block as the ocean."""
    from . import build, grid_input

    if not isinstance(table, dict):
        raise MissionError("grid: expected a table [grid] with file = \"flow.nc\"")
    for key in table:
        if key not in GRID_KEYS:
            raise MissionError(f"grid.{_show(key)[1:-1]}: unknown key (known: "
                               f"{', '.join(GRID_KEYS)})")
    if not isinstance(table.get("file"), str) or not table["file"]:
        raise MissionError("grid.file: expected the path of a CF NetCDF file, relative to the "
                           "mission file")
    period = _number("grid", "period", table.get("period", 0.0))
    check_range("grid.period", period)
    path = (base / table["file"]).resolve()
    try:
        ocean = grid_input.read(path, period)
    except grid_input.GridError as exc:
        raise MissionError(f"grid.file: {exc}") from None
    gridded = build.fmu_path("gridded_ocean")
    spec = dict(blocks).get("ocean")
    if spec is None:
        blocks = (("ocean", BlockSpec(gridded)), *blocks)
    elif Path(spec.fmu).stem != "gridded_ocean":
        raise MissionError(f"blocks.ocean: {Path(spec.fmu).name} with [grid]: the grid is the "
                           f"gridded_ocean block's ocean (leave [blocks.ocean] out)")
    return Grid(str(path), period, ocean), blocks


def _validate_grid(m: Mission) -> None:
    """The grid's depth is the mission's, the fleet starts inside it, and it covers the
    mission's time unless periodic."""
    g = m.grid.ocean
    if abs(g.H - m.wave.H) > 1e-9 * m.wave.H:
        raise MissionError(f"grid.file: the grid's lowest level is at {-g.H:g} m, the mission's "
                           f"bottom at -H = {-m.wave.H:g} m (set [wave] H = {g.H:g})")
    for i, d in enumerate(m.drifters):
        if not g.x[0] <= d.x <= g.x[-1]:
            raise MissionError(f"drifters[{i}].x: {d.x!r} m lies outside the grid's x range "
                               f"[{g.x[0]:g}, {g.x[-1]:g}] m")
    if not g.period and not (g.t[0] <= 0.0 and g.t[-1] >= m.simulation.stop_time):
        raise MissionError(f"grid.file: its time axis [{g.t[0]:g}, {g.t[-1]:g}] s does not "
                           f"cover the mission's [0, {m.simulation.stop_time:g}] s (set "
                           f"simulation.stop_time, or grid.period for a periodic flow)")


MAX_FILE_BYTES = 10 * 2**20  #: a mission or sweep file larger than this is not a mission


def read_table(path: str | Path, what: str = "mission") -> dict:
    """Parse a TOML file; one clear error if it is missing, unreadable, not UTF-8 or not TOML."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise MissionError(f"{path}: {path.stat().st_size} bytes, too large for a {what} "
                               f"file (at most {MAX_FILE_BYTES})")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MissionError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise MissionError(f"{path}: a directory, not a {what} file") from None
    except (OSError, ValueError) as exc:  # permissions, a symlink loop, a NUL in the name
        raise MissionError(f"{path}: cannot read the {what} file "
                           f"({getattr(exc, 'strerror', None) or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise MissionError(f"{path}: not a {what}: tables or arrays nested too deeply") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise MissionError(f"{path}: not valid TOML ({_show(str(exc), 80)})") from None


def load(path: str | Path, overrides: list[str] = ()) -> Mission:
    """Read, override and validate a mission file."""
    table = read_table(path)
    for text in overrides:
        key, value = parse_override(text)
        apply_override(table, key, value, what=f"--set {text}")
    return from_table(table, name=Path(path).stem, base=Path(path).resolve().parent)
