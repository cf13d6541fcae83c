"""What one drifter's controller is told before t = 0, and its one encoding as FMU parameters.

``Settings`` is the only description of a controller's configuration: the master side builds it
from a mission (``orchestrator.system.controller_settings``), the controller FMU declares its
parameters from ``PARAMETERS`` and decodes them back with ``Settings.from_parameters``, and the
monolithic reference hands the same object to the same ``DrifterLogic``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .ascent import ASCENTS, DIRECT
from .ocean import DEPTH_MAX, DEPTH_MIN
from .relative import LAWS, PAPER
from .sensors import SIGNALS as SENSED
from .superposed import WAVES_MAX
from .stratification import TABLE as PROFILE_TABLE
from .vehicle import DRAG, LAGRANGIAN, NO_LIMIT

NO_DEPTH = 0.0  #: FMU encoding of "the estimator chooses the depth" (z = 0 is the surface)
_DEPTHS = ("z1", "z2", "z_start")  #: depths encoded with NO_DEPTH for None
SEED_MAX = 2**31 - 1  #: seeds travel as FMI Integers (32 bits)
MAX_BEACONS = 4  #: pingers a positioning array may have (one pair of parameters each)
MAX_OUTAGES = 4  #: outage intervals (one pair of parameters each)
#: the list-valued settings as FMU parameters: name -> (count parameter, item parameters)
_LISTS = {"beacons": ("beacon_count", ("beacon_x", "beacon_z"), MAX_BEACONS),
          "outages": ("outage_count", ("outage_start", "outage_end"), MAX_OUTAGES)}


@dataclass(frozen=True)
class Settings:
    model: int = LAGRANGIAN  #: vehicle.LAGRANGIAN (law (9)) or vehicle.DRAG (law (14))
    H: float = 100.0  #: water depth [m]
    cd_over_m: float = 0.0  #: own drag parameter over mass [1/s] (drag model)
    A: float = 0.3  #: magnitude of the virtual law, < 1/(1 + epsilon)
    C: float = 0.2  #: depth-law convergence rate [1/s]
    M: float = 10.0  #: bound on the depth-rate command after cancelling fz [m/s]
    has_left: bool = True  #: a left neighbour exists (smaller initial x)
    has_right: bool = True  #: a right neighbour exists (larger initial x)
    tolerance: float = 0.05  #: local disagreement [m] that counts as met
    dwell_time: float = 60.0  #: how long it must stay met before the drifter is ready [s]
    estimate: bool = True  #: False: the wave is given (alpha, k, omega, phi), start in rendezvous
    surface: bool = True  #: False: rendezvous until the end
    alpha: float = 10.0  #: the given wave (used when estimate is False) [m2/s]
    k: float = 2 * math.pi / 50  #: [rad/m]
    omega: float = 2 * math.pi / 50  #: [rad/s]
    phi: float = 0.0  #: [rad]
    z1: float | None = None  #: estimation depths [m] (None: the estimator chooses)
    z2: float | None = None
    #: the drifter's start height [m] (None: unknown); the estimator's first depth is on its side
    #: of mid-depth, so it does not hang on a first sample a master may fill with zeros
    z_start: float | None = None
    noise: float = 0.0  #: sensor noise on the estimator's samples, a fraction of each scale
    seed: int = 0  #: seed of the sensor noise
    #: scale of each sensed signal (sensors.SIGNALS: x, z, v, a, fz) for the noise model,
    #: sensors.signal_scales
    scales: tuple = (1.0,) * len(SENSED)
    #: the vehicle's largest vertical speed through the water [m/s]; every command is clipped to
    #: it (None: no limit; FMU encoding vehicle.NO_LIMIT = 0)
    u_max: float | None = None
    #: the neighbours' signals come over links (fmus/model/link.py): stamped with their send time,
    #: held between messages, possibly none yet; readiness latches (docs/links.md)
    links: bool = False
    #: the time news takes per hop along the line over the links [s]; the surfacing time leaves
    #: (N - 1) of them for it to reach every drifter (0: one communication step, direct wiring)
    hop_time: float = 0.0
    #: the rendezvous law (relative.LAWS): PAPER (9)/(14) on absolute positions, RELATIVE on
    #: ranges and the local wave phase, SWITCHING on ranges only (docs/relative_law.md)
    law: int = PAPER
    #: the layered law (law = LAYERED, docs/layered.md): the two-layer wave's interface height
    #: [m], the layers' speeds U_u, U_l [m/s] (fx = U_u sin(theta) above, -U_l sin(theta) below),
    #: the depth targets' distance from the interface [m] and the dead band of (L x)_i [m]
    interface: float = -50.0
    upper_speed: float = 0.0
    lower_speed: float = 0.0
    layer_margin: float = 10.0
    layer_band: float = 0.005
    #: own sensing ([sensors], docs/sensing.md): an acoustic fix of x every position_period s
    #: with error position_sigma [m] and the Kalman filter between fixes (position_period 0: the
    #: exact position, no filter); the depth read with error depth_sigma [m]
    position_sigma: float = 0.0
    position_period: float = 0.0
    depth_sigma: float = 0.0
    sensors_seed: int = 0  #: seed of the fixes' and depths' errors
    x_start: float = 0.0  #: where the drifter was deployed [m]: the filter's first fix, +- sigma
    #: intensity of the filter's velocity random walk [m^2/s^3] without / with a wave model
    nav_q_free: float = 0.0
    nav_q_model: float = 0.0
    #: the measured vertical water speed: fz + fz_bias + fz_sigma N(0, 1) per sample [m/s]; the
    #: measured depth's constant error [m] (docs/sensing.md)
    fz_sigma: float = 0.0
    fz_bias: float = 0.0
    depth_bias: float = 0.0
    #: the surfacing test on the pressure sensor: surfaced once the measured depth is within
    #: this of 0 [m] (None: the antenna's GPS fix, the true z >= 0; FMU encoding 0)
    surface_depth: float | None = None
    #: acoustic positioning (fmus/model/positioning.py): the fixes come from travel times to
    #: the pingers ``beacons`` ((x, z), ...; none: no array) instead of x + position_sigma N
    positioning: bool = False
    beacons: tuple = ()
    sound_speed: float = 1500.0
    sound_speed_error: float = 0.0
    timing_sigma: float = 0.0
    max_range: float = 0.0  #: [m] (0: every pinger heard)
    outages: tuple = ()  #: ((t_start, t_end), ...) [s] without fixes
    #: the waves the controller estimates and models (docs/multiwave.md): 1 the paper's one
    #: wave (Lemma 4.2); 2..WAVES_MAX that many superposed waves; 0 as many as the data show
    waves: int = 1
    record_time: float = 600.0  #: several waves: how long the estimator records at each depth [s]
    #: several waves given (estimate False, waves != 1): waves 2.. ((alpha, k, omega, phi), ...)
    #: besides the first (alpha, k, omega, phi) above; at most WAVES_MAX - 1 (docs/multiwave.md)
    more_waves: tuple = ()
    #: the buoyancy profile the controller is given (a CTD cast at deployment): ((z, N), ...) at
    #: most stratification.TABLE pairs; () = uniform N, d = cos(pi z / H) (docs/stratification.md)
    profile: tuple = ()
    coriolis_f: float = 0.0  #: Coriolis parameter [rad/s] of the site (the mode depends on it)
    #: how the fleet rises once met (fmus/model/ascent.py): DIRECT, each at M from where it is;
    #: TOGETHER, every drifter on one depth schedule from the agreed surfacing time
    ascent: int = DIRECT
    #: the estimator knows a current carries it (docs/estimation.md, "Estimation in a current"):
    #: it fits a steady speed per held depth and the tidal constituents of the periods below
    #: with the wave, and checks the Doppler-shifted periods
    current_aware: bool = False
    tide_period1: float = 0.0  #: a tidal constituent's period [s] the current may hold (0: none)
    tide_period2: float = 0.0
    tide_period3: float = 0.0
    keep_gain: float = 0.5  #: depth keeping: dz/dt = -keep_gain (z - z_target) [1/s] (not a parameter)

    @property
    def current_model(self):
        """The estimator's ``current`` option: None, or the tidal periods [s] it fits."""
        if not self.current_aware:
            return None
        return tuple(p for p in (self.tide_period1, self.tide_period2, self.tide_period3)
                     if p > 0.0)

    @property
    def wave(self) -> tuple:
        return self.alpha, self.k, self.omega, self.phi

    def to_parameters(self) -> dict:
        """FMU parameter name -> value (the controller's start values)."""
        out = {}
        for p in PARAMETERS:
            out[p.name] = p.encode(self)
        return out

    @classmethod
    def from_parameters(cls, values) -> "Settings":
        """The Settings encoded in ``values`` (a mapping, or an object with the parameters as
        attributes, like the controller slave)."""
        get = values.__getitem__ if isinstance(values, dict) else lambda n: getattr(values, n)
        known = {f.name for f in fields(cls)}
        kwargs, scales = {}, [1.0] * len(SENSED)
        lists = {name: [[0.0, 0.0] for _ in range(size)]
                 for name, (_, _, size) in _LISTS.items()}
        counts = {}
        table = [[0.0, 0.0] for _ in range(PROFILE_TABLE)]
        for p in PARAMETERS:
            value = get(p.name)
            if p.list is not None:
                name, index, item = p.list
                if index is None:
                    counts[name] = int(value)
                else:
                    lists[name][index][item] = float(value)
            elif p.name.startswith("profile_") and p.name != "profile_points":
                table[int(p.name[9:]) - 1][p.name[8] == "N"] = float(value)
            elif p.name.startswith("scale_"):
                scales[SENSED.index(p.name[6:])] = float(value)
            elif p.name in _DEPTHS:
                kwargs[p.name] = None if value == NO_DEPTH else float(value)
            elif p.name == "u_max":
                kwargs[p.name] = None if value <= NO_LIMIT else float(value)
            elif p.name == "surface_depth":
                kwargs[p.name] = None if value <= 0.0 else float(value)
            elif p.name in known:
                kwargs[p.name] = {"integer": int, "boolean": bool}.get(p.kind, float)(value)
        for name, count in counts.items():
            kwargs[name] = tuple(tuple(pair) for pair in lists[name][:max(0, count)])
        points = int(get("profile_points"))
        given = [[0.0] * len(_WAVE_ITEMS) for _ in range(WAVES_MAX - 1)]
        for name, (i, j) in _GIVEN.items():
            given[i][j] = float(get(name))
        return cls(**kwargs, scales=tuple(scales),
                   profile=tuple(tuple(row) for row in table[:points]),
                   more_waves=tuple(tuple(w) for w in given if w[0] > 0.0))


@dataclass(frozen=True)
class Parameter:
    name: str
    kind: str  # "real", "integer" or "boolean"
    unit: str | None
    description: str
    minimum: float | None = None  #: where physics bounds it (declared as the FMU's min/max)
    maximum: float | None = None
    #: an item of a list-valued setting: (setting, index, item) or (setting, None, None) for
    #: its count (None: a plain setting)
    list: tuple | None = None

    def encode(self, s: Settings):
        if self.list is not None:
            name, index, item = self.list
            items = getattr(s, name)
            if index is None:
                return len(items)
            return float(items[index][item]) if index < len(items) else 0.0
        if self.name == "surface_depth":
            return 0.0 if s.surface_depth is None else float(s.surface_depth)
        if self.name.startswith("scale_"):
            return float(s.scales[SENSED.index(self.name[6:])])
        if self.name == "profile_points":
            return len(s.profile)
        if self.name in _GIVEN:  # alpha2 .. phi4: waves 2.. given, unused ones 0
            i, j = _GIVEN[self.name]
            return float(s.more_waves[i][j]) if i < len(s.more_waves) else 0.0
        if self.name.startswith("profile_"):  # profile_z<i>, profile_N<i>: unused rows 0
            i = int(self.name[9:]) - 1
            return float(s.profile[i][self.name[8] == "N"]) if i < len(s.profile) else 0.0
        value = getattr(s, self.name)
        if self.name in _DEPTHS:
            return NO_DEPTH if value is None else float(value)
        if self.name == "u_max":
            return NO_LIMIT if value is None else float(value)
        return {"integer": int, "boolean": bool}.get(self.kind, float)(value)

    def default(self):
        return self.encode(_DEFAULTS)


_DEFAULTS = Settings()  #: frozen: one instance serves every parameter's default
_DEFAULT_PARAMETERS: dict = {}


def default_parameters() -> dict:
    """Parameter name -> its default (``Parameter.default``), worked out once (read only)."""
    if not _DEFAULT_PARAMETERS:
        _DEFAULT_PARAMETERS.update(_DEFAULTS.to_parameters())
    return _DEFAULT_PARAMETERS


_WAVE_ITEMS = ("alpha", "k", "omega", "phi")
#: the given waves 2..WAVES_MAX as parameters: name -> (index in more_waves, item)
_GIVEN = {f"{item}{i}": (i - 2, j) for i in range(2, WAVES_MAX + 1)
          for j, item in enumerate(_WAVE_ITEMS)}


LEADING_PARAMETERS = (
    Parameter("model", "integer", None, "0 = Lagrangian (3), law (9); 1 = drag (2), law (14)",
              LAGRANGIAN, DRAG),
    Parameter("A", "real", "1", "magnitude of the virtual law, < 1/(1 + epsilon)", 0.0, 1.0),
    Parameter("C", "real", "1/s", "depth-law convergence rate", 0.0),
    Parameter("M", "real", "m/s", "bound on the depth-rate command after cancelling fz", 0.0),
    Parameter("H", "real", "m", "water depth (known to the drifter)", DEPTH_MIN, DEPTH_MAX),
    Parameter("cd_over_m", "real", "1/s", "own drag parameter over mass (drag model)", 0.0),
    Parameter("has_left", "boolean", None, "a left neighbour exists (smaller initial x)"),
    Parameter("has_right", "boolean", None, "a right neighbour exists (larger initial x)"),
    Parameter("estimate", "boolean", None,
              "estimate the wave first (false: use alpha, k, omega, phi below)"),
    Parameter("surface", "boolean", None, "surface with the others once met"),
    Parameter("alpha", "real", "m2/s", "wave ordering parameter, used when estimate is false",
              0.0),
    Parameter("k", "real", "rad/m", "wavenumber, used when estimate is false", 0.0),
    Parameter("omega", "real", "rad/s", "wave frequency, used when estimate is false", 0.0),
    Parameter("phi", "real", "rad", "wave initial phase, used when estimate is false"),
    Parameter("tolerance", "real", "m", "distance to each neighbour that counts as met", 0.0),
    Parameter("dwell_time", "real", "s", "time met before the drifter is ready to surface", 0.0),
    Parameter("z1", "real", "m", "first estimation depth (0: the estimator chooses)",
              -DEPTH_MAX, 0.0),
    Parameter("z2", "real", "m", "second estimation depth (0: the estimator chooses)",
              -DEPTH_MAX, 0.0),
    Parameter("z_start", "real", "m", "start height of the drifter: the first estimation depth "
              "is on its side of mid-depth (0: the side of its first sample)", -DEPTH_MAX, 0.0),
    Parameter("noise", "real", "1",
              "simulated sensor noise on the estimator's samples, fraction of each scale", 0.0),
    Parameter("seed", "integer", None, "seed of the simulated sensor noise", 0, SEED_MAX),
    Parameter("u_max", "real", "m/s", "the vehicle's largest vertical speed through the water "
              "(0: no limit); every command is clipped to it", 0.0),
    Parameter("links", "boolean", None, "the neighbour signals come over links: stamped with "
              "their send time (t_sent_left, t_sent_right), held between messages"),
    Parameter("hop_time", "real", "s", "time news takes per hop along the line over the links "
              "(0: one communication step)", 0.0),
    Parameter("law", "integer", None, "rendezvous law: 0 = the paper's (9)/(14) on absolute "
              "positions; 1 = relative: ranges and the wave phase read from fz, no position "
              "(docs/relative_law.md); 2 = switching: ranges only, change layer when the gaps "
              "grow; 3 = layered: the two-layer wave, pick the layer at the zeros of "
              "sin(theta) (docs/layered.md)", min(LAWS.values()), max(LAWS.values())),
    Parameter("interface", "real", "m", "layered law: height of the two-layer wave's interface "
              "(-z_u)", -DEPTH_MAX, 0.0),
    Parameter("upper_speed", "real", "m/s", "layered law: the upper layer's speed amplitude U_u "
              "(fx = U_u sin(theta))", 0.0, 10.0),
    Parameter("lower_speed", "real", "m/s", "layered law: the lower layer's speed amplitude U_l "
              "(fx = -U_l sin(theta))", 0.0, 10.0),
    Parameter("layer_margin", "real", "m", "layered law: distance of each layer's depth target "
              "from the interface", 0.0, DEPTH_MAX),
    Parameter("layer_band", "real", "m", "layered law: dead band of the agreement signal (L x)_i "
              "(no excursion within it)", 0.0),
    Parameter("position_sigma", "real", "m", "error (standard deviation) of the acoustic fix of "
              "the own horizontal position", 0.0, 1e4),
    Parameter("position_period", "real", "s", "one position fix per period, a Kalman filter "
              "between fixes (0: the exact position, no filter)", 0.0, 1e7),
    Parameter("depth_sigma", "real", "m", "error (standard deviation) of the measured depth",
              0.0, 1e3),
    Parameter("sensors_seed", "integer", None, "seed of the position fixes' and depths' errors",
              0, SEED_MAX),
    Parameter("x_start", "real", "m", "deployment position: the navigation filter's first fix "
              "(with its error position_sigma)"),
    Parameter("nav_q_free", "real", "m2/s3", "the filter's velocity random walk intensity "
              "before the wave is known (constant-velocity model)", 0.0),
    Parameter("nav_q_model", "real", "m2/s3", "the filter's random walk intensity of the water "
              "velocity the wave model does not explain", 0.0),
    Parameter("fz_sigma", "real", "m/s", "error (standard deviation) of each measured fz sample",
              0.0, 10.0),
    Parameter("fz_bias", "real", "m/s", "constant error of the measured fz", -10.0, 10.0),
    Parameter("depth_bias", "real", "m", "constant error of the measured depth", -1e3, 1e3),
    Parameter("surface_depth", "real", "m", "surfaced once the measured depth is within this of "
              "0 (0: the antenna's GPS fix, the true depth)", 0.0, 1e3),
    Parameter("positioning", "boolean", None, "the position fixes come from travel times to the "
              "pingers beacon_x_i, beacon_z_i (false: the true x plus position_sigma noise)"),
    Parameter("sound_speed", "real", "m/s", "the true sound speed (positioning)", 1.0),
    Parameter("sound_speed_error", "real", "1", "relative error of the sound speed the drifter "
              "assumes: ranges (1 + e) times too long", -1.0, 1.0),
    Parameter("timing_sigma", "real", "s", "error of a one-way travel time", 0.0),
    Parameter("max_range", "real", "m", "pingers farther than this are not heard (0: all are)",
              0.0),
    *(q for name, (count, items, size) in _LISTS.items() for q in (
        Parameter(count, "integer", None, f"number of {name} used (at most {size})", 0, size,
                  list=(name, None, None)),
        *(Parameter(f"{item}_{i}", "real", "m" if name == "beacons" else "s",
                    f"{item.replace('_', ' ')} of item {i} of {name} (positioning)",
                    list=(name, i, j))
          for i in range(size) for j, item in enumerate(items)))),
    Parameter("waves", "integer", None, "waves the controller estimates and models: 1 = the "
              "paper's one wave (Lemma 4.2); 2..4 = that many superposed mode-1 waves; 0 = as many "
              "as the data show (docs/multiwave.md)", 0, WAVES_MAX),
    Parameter("record_time", "real", "s", "several waves: how long the estimator records at "
              "each of its two depths", 0.0),
    Parameter("coriolis_f", "real", "rad/s", "Coriolis parameter of the site (with a profile)",
              -1.5e-4, 1.5e-4),
    Parameter("ascent", "integer", None, "how the fleet rises once met: 0 = direct, each at M "
              "from its depth; 1 = together, to the law's centre depth, then all on one line "
              "rising at 0.9 M from the agreed surfacing time (docs/mission.md)",
              min(ASCENTS.values()), max(ASCENTS.values())),
    Parameter("profile_points", "integer", None, "buoyancy profile given at deployment: number "
              f"of (z, N) pairs (0: uniform N, d = cos(pi z/H); else 2 to {PROFILE_TABLE})", 0,
              PROFILE_TABLE),
    *(Parameter(f"profile_{name}{i}", "real", unit, f"profile point {i}: {what}", lo, hi)
      for i in range(1, PROFILE_TABLE + 1)
      for name, unit, what, lo, hi in (("z", "m", "height (surface 0, bottom -H)", -DEPTH_MAX, 0.0),
                                       ("N", "rad/s", "buoyancy frequency", 0.0, 1.0))),
    *(Parameter(f"scale_{name}", "real", unit,
                f"scale of the {name} signal for the noise model (docs/estimation.md)", 0.0)
      for name, unit in zip(SENSED, ("m", "m", "m/s", "m/s", "m/s2"))),
)
#: declared after every other variable of the controller FMU but its navigated x, v, a (declared
#: after them, signals.NAVIGATED_STATE), so the value references of the variables before them
#: stay what they were
APPENDED_PARAMETERS = tuple(
    Parameter(f"{item}{i}", "real", unit, f"several waves given (estimate false): wave {i}'s "
              f"{what} (alpha 0: no such wave)", lo)
    for i in range(2, WAVES_MAX + 1)
    for item, unit, what, lo in (("alpha", "m2/s", "ordering parameter", 0.0),
                                 ("k", "rad/m", "wavenumber", 0.0),
                                 ("omega", "rad/s", "frequency", 0.0),
                                 ("phi", "rad", "initial phase", None)))
APPENDED_PARAMETERS += (
    Parameter("current_aware", "boolean", None, "the estimator fits the current that carries "
              "the drifter (a steady speed per held depth, the tidal constituents tide_period1..3) "
              "with the wave and checks the Doppler-shifted periods (docs/estimation.md)"),
    *(Parameter(f"tide_period{i}", "real", "s", f"current_aware: tidal constituent {i}'s period "
                "(0: none)", 0.0) for i in (1, 2, 3)))
PARAMETERS = (*LEADING_PARAMETERS, *APPENDED_PARAMETERS)  #: every parameter, in declaration order
