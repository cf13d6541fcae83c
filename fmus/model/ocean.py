"""The ocean role: one shape (``Ocean``) for every model of the water, its implementations (the
paper's mode-1 wave (1), the two-layer wave behind (4), a superposition of mode-1 waves, mode 1
of a stratified column; a gridded flow lives in gridded.py), and the registry of the project's ocean blocks (``OCEANS``).

Every ocean answers at (x, z, t), floats or numpy arrays alike (numerics.math_for): the FMUs call
``flow_and_gradient`` with floats at every step, the reference ``flow`` over the fleet's arrays,
the plots over a grid; one implementation serves them all.  Convention (docs/math.md): x along
wave propagation, z is height, surface z = 0, bottom z = -H.
"""
from __future__ import annotations

import math
import operator

import numpy as np

from . import modes, stratification
from .numerics import ArrayMath, math_for
from .ocean_base import DEPTH_MAX, DEPTH_MIN, Ocean, Parameter  # noqa: F401 - the shape, here too
from . import gridded
from .gridded import GriddedOcean

_sin, _cos = math.sin, math.cos


def wave_phase(x, t, k, omega, phi):
    """theta = k x - omega t + phi [rad]."""
    return k * x - omega * t + phi


_H = Parameter("H", 100.0, "water depth", "m", DEPTH_MIN, DEPTH_MAX)
_K0 = 2 * math.pi / 50  #: the paper's wavenumber [rad/m] and frequency [rad/s], the start values


class Mode1Wave(Ocean):
    """The mode-1 internal wave (1): stream function psi = alpha sin(pi z/H) sin(theta) with
    theta = k x - omega t + phi.

    fx = dpsi/dz = alpha pi/H cos(pi z/H) sin(theta), fz = -dpsi/dx = -alpha k sin(pi z/H)
    cos(theta): divergence free, fz = 0 at the surface and the bottom.  With q = pi z/H and
    p = pi/H its gradient is dfx/dx = alpha p k cos q cos theta, dfx/dz = -alpha p^2 sin q
    sin theta, dfx/dt = -alpha p omega cos q cos theta, dfz/dx = alpha k^2 sin q sin theta,
    dfz/dz = -alpha k p cos q cos theta (= -dfx/dx), dfz/dt = -alpha k omega sin q sin theta.
    """
    LABEL = "the mode-1 wave (1)"
    PARAMETERS = (
        _H,
        Parameter("alpha", 10.0, "ordering parameter, proportional to the wave amplitude", "m2/s",
                  0.0),
        Parameter("k", _K0, "horizontal wavenumber", "rad/m", 0.0),
        Parameter("omega", _K0, "wave frequency", "rad/s", 0.0),
        Parameter("phi", 0.0, "initial phase", "rad"),
    )

    def __init__(self, H, alpha, k, omega, phi=0.0):
        self.H, self.alpha, self.k, self.omega, self.phi = H, alpha, k, omega, phi
        p = self._p = math.pi / H
        # each formula's leading product of parameters, once (the same rounding as written out)
        self._fx, self._fz = alpha * math.pi / H, -alpha * k
        self._g = (alpha * p * k, -alpha * p * p, -alpha * p * omega, alpha * k * k,
                   -alpha * k * p, -alpha * k * omega)

    def __repr__(self):
        return (f"Mode1Wave(H={self.H!r}, alpha={self.alpha!r}, k={self.k!r}, "
                f"omega={self.omega!r}, phi={self.phi!r})")

    def _trig(self, x, z, t):
        """(cos q, sin q, cos theta, sin theta) at (x, z, t)."""
        th = self.k * x - self.omega * t + self.phi
        q = self._p * z
        if type(th) is float and type(q) is float:  # the FMUs' per-step path: no lookup
            return _cos(q), _sin(q), _cos(th), _sin(th)
        m = math_for(th, q)
        return m.cos(q), m.sin(q), m.cos(th), m.sin(th)

    def _flow(self, cq, sq, ct, st):
        return self._fx * cq * st, self._fz * sq * ct

    def _gradient(self, cq, sq, ct, st):
        a, b, c, d, e, f = self._g
        return a * cq * ct, b * sq * st, c * cq * ct, d * sq * st, e * cq * ct, f * sq * st

    def flow(self, x, z, t):
        return self._flow(*self._trig(x, z, t))

    def gradient(self, x, z, t):
        return self._gradient(*self._trig(x, z, t))

    def flow_and_gradient(self, x, z, t):
        """The FMU's per-step call: one _trig, _flow's and _gradient's products written out in
        one tuple (the same operations, in the same order: tests/test_oceans.py holds them bit
        for bit)."""
        cq, sq, ct, st = self._trig(x, z, t)
        a, b, c, d, e, f = self._g
        return (self._fx * cq * st, self._fz * sq * ct, a * cq * ct, b * sq * st, c * cq * ct,
                d * sq * st, e * cq * ct, f * sq * st)


class TwoLayerWave(Ocean):
    """The linear two-layer interfacial wave behind (4).

    The upper layer (thickness z_u, -z_u < z <= 0) moves uniformly at (a omega/(z_u k)) sin(theta),
    the lower one (thickness H - z_u) at -(a omega/((H - z_u) k)) sin(theta), so the column carries
    no net flux; the interface sits at -z_u - a sin(theta).  fz is linear in depth in each layer,
    0 at the surface and the bottom, a omega cos(theta) at the interface (continuity holds in each
    layer).  fx jumps at the interface, which no linearisation bridges: the gradient is each
    layer's own.
    """
    LABEL = "the two-layer wave"
    PARAMETERS = (
        _H,
        Parameter("a", 5.0, "interface displacement amplitude", "m", 0.0),
        Parameter("z_u", 30.0, "upper-layer thickness (interface at rest at z = -z_u)", "m", 0.0,
                  DEPTH_MAX),
        Parameter("k", _K0, "horizontal wavenumber", "rad/m", 0.0),
        Parameter("omega", _K0, "wave frequency", "rad/s", 0.0),
        Parameter("phi", 0.0, "initial phase", "rad"),
    )

    def __init__(self, H, a, z_u, k, omega, phi=0.0):
        if not 0.0 < z_u < H or k == 0.0:
            raise ValueError(f"a two-layer wave needs 0 < z_u < H and k != 0, got z_u = {z_u!r}, "
                             f"H = {H!r}, k = {k!r}")
        self.H, self.a, self.z_u, self.k, self.omega, self.phi = H, a, z_u, k, omega, phi

    def __repr__(self):
        return (f"TwoLayerWave(H={self.H!r}, a={self.a!r}, z_u={self.z_u!r}, k={self.k!r}, "
                f"omega={self.omega!r}, phi={self.phi!r})")

    def _layers(self, x, z, t):
        """(math, upper-layer mask, sin theta, cos theta) at (x, z, t)."""
        m = math_for(x, z, t)
        th = self.k * x - self.omega * t + self.phi
        return m, z > -self.z_u, m.sin(th), m.cos(th)

    @staticmethod
    def _pick(m, upper, up, lo):
        """Each output from the layer (x, z) is in."""
        if m is ArrayMath:
            return tuple(np.where(upper, u, v) for u, v in zip(up, lo))
        return up if upper else lo

    def flow(self, x, z, t):
        m, upper, s, c = self._layers(x, z, t)
        H, a, z_u, k, omega = self.H, self.a, self.z_u, self.k, self.omega
        z_l = H - z_u
        return self._pick(m, upper, (a * omega / (z_u * k) * s, -z / z_u * a * omega * c),
                          (-a * omega / (z_l * k) * s, (z + H) / z_l * a * omega * c))

    def gradient(self, x, z, t):
        m, upper, s, c = self._layers(x, z, t)
        H, a, z_u, k, omega = self.H, self.a, self.z_u, self.k, self.omega
        z_l = H - z_u
        au, al = a * omega / z_u, a * omega / z_l
        up = (au * c, 0.0 * s, -au * omega / k * c, z / z_u * a * omega * k * s, -au * c,
              -z / z_u * a * omega * omega * s)
        lo = (-al * c, 0.0 * s, al * omega / k * c, -(z + H) / z_l * a * omega * k * s, al * c,
              (z + H) / z_l * a * omega * omega * s)
        return self._pick(m, upper, up, lo)


class WaveSuperposition(Ocean):
    """The sum of any number of mode-1 waves (1) in one depth H (the paper's future work).

    As an FMU it has ``WAVES`` of them, parameters alpha1, k1, omega1, phi1, alpha2, ...; a wave
    with alpha = 0 is left out of the sums.
    """
    WAVES = 4  #: the FMU's waves
    LABEL = "superposed mode-1 waves (1)"
    PARAMETERS = (_H, *(p for i in range(1, WAVES + 1) for p in (
        Parameter(f"alpha{i}", 10.0 if i == 1 else 0.0, f"wave {i}: ordering parameter", "m2/s",
                  0.0),
        Parameter(f"k{i}", _K0, f"wave {i}: wavenumber", "rad/m", 0.0),
        Parameter(f"omega{i}", _K0, f"wave {i}: frequency", "rad/s", 0.0),
        Parameter(f"phi{i}", 0.0, f"wave {i}: initial phase", "rad"))))

    def __init__(self, H, waves):
        """``waves``: Mode1Wave objects or (alpha, k, omega, phi) tuples, all in depth H."""
        self.H = H
        self.waves = tuple(w if isinstance(w, Mode1Wave) else Mode1Wave(H, *w) for w in waves)
        if any(w.H != H for w in self.waves):
            raise ValueError("every wave of a superposition has the superposition's depth H")
        self._active = tuple(w for w in self.waves if w.alpha != 0.0)

    @classmethod
    def from_parameters(cls, values) -> "WaveSuperposition":
        v = cls.parameter_values(values)
        return cls(v["H"], [tuple(v[f"{name}{i}"] for name in ("alpha", "k", "omega", "phi"))
                            for i in range(1, cls.WAVES + 1)])

    def __repr__(self):
        return f"WaveSuperposition(H={self.H!r}, waves={self.waves!r})"

    @staticmethod
    def _sum(parts, n):
        total = (0.0,) * n
        for part in parts:
            total = tuple(map(operator.add, total, part))  # total + part, term by term
        return total

    def flow(self, x, z, t):
        return self._sum((w.flow(x, z, t) for w in self._active), 2)

    def gradient(self, x, z, t):
        return self._sum((w.gradient(x, z, t) for w in self._active), 6)

    def flow_and_gradient(self, x, z, t):
        return self._sum((w.flow_and_gradient(x, z, t) for w in self._active), 8)


class StratifiedWave(Ocean):
    """Mode 1 of any buoyancy profile N(z) (docs/stratification.md): stream function
    psi = alpha W(z) sin(theta), W the mode's structure (fmus/model/modes.py, max |W| = 1, W <= 0
    in the column), omega from the mode's dispersion relation at k (and f).

    fx = dpsi/dz = alpha W'(z) sin(theta), fz = -dpsi/dx = -alpha k W(z) cos(theta): divergence
    free, fz = 0 at the surface and the bottom (W = 0 there).  Its gradient: dfx/dx = alpha k W'
    cos theta, dfx/dz = alpha W'' sin theta, dfx/dt = -alpha omega W' cos theta, dfz/dx =
    alpha k^2 W sin theta, dfz/dz = -alpha k W' cos theta, dfz/dt = -alpha k omega W sin theta.
    Uniform N gives W = sin(pi z/H): the wave (1) of that (k, omega).
    """
    LABEL = "mode 1 of a stratified column"
    PARAMETERS = (
        _H,
        Parameter("alpha", 10.0, "ordering parameter (stream function amplitude)", "m2/s", 0.0),
        Parameter("k", 2 * math.pi / 300, "horizontal wavenumber (omega follows from the "
                  "profile's dispersion relation)", "rad/m", 0.0),
        Parameter("phi", 0.0, "initial phase", "rad"),
        Parameter("coriolis_f", 0.0, "Coriolis parameter 2 Omega sin(latitude)", "rad/s",
                  -1.5e-4, 1.5e-4),
        *(Parameter(*row) for row in stratification.parameters()),
    )

    def __init__(self, H, alpha, k, phi=0.0, coriolis_f=0.0, profile=None, **table):
        """``profile``: a stratification.Profile, or the table's parameters in ``table``."""
        if profile is None:
            profile = stratification.Profile.from_parameters(table, H)
        if profile.H != H:
            raise ValueError(f"the profile's depth {profile.H!r} is not the wave's H = {H!r}")
        if not k > 0.0:
            raise ValueError(f"a stratified wave needs k > 0, got k = {k!r}")
        self.H, self.alpha, self.k, self.phi, self.coriolis_f = H, alpha, k, phi, coriolis_f
        self.profile = profile
        self.mode = modes.Mode(profile, k, coriolis_f)
        self.omega = self.mode.omega
        self._structure = self.mode.structure

    @classmethod
    def of_mode(cls, mode, alpha, k, omega, phi=0.0) -> "StratifiedWave":
        """The wave (alpha, k, omega, phi) on an already solved ``mode`` (its k): a drifter's
        model of the water, whose omega is its estimate's and may differ from the mode's own by
        the fit's error (the navigation filter, fmus/model/navigation.py)."""
        self = cls.__new__(cls)
        self.H, self.alpha, self.k, self.phi, self.coriolis_f = mode.H, alpha, k, phi, mode.f
        self.profile, self.mode, self.omega = mode.profile, mode, omega
        self._structure = mode.structure
        return self

    def __repr__(self):
        return (f"StratifiedWave(H={self.H!r}, alpha={self.alpha!r}, k={self.k!r}, "
                f"omega={self.omega!r}, phi={self.phi!r}, coriolis_f={self.coriolis_f!r}, "
                f"profile={self.profile!r})")

    def _parts(self, x, z, t):
        th = self.k * x - self.omega * t + self.phi
        if type(th) is float and type(z) is float:
            return (*self._structure(z), _cos(th), _sin(th))
        m = math_for(th, z)
        W, dW, d2W = self._structure(z if m is not ArrayMath else np.asarray(z, float))
        return W, dW, d2W, m.cos(th), m.sin(th)

    def _flow(self, W, dW, d2W, ct, st):
        a = self.alpha
        return a * dW * st, -a * self.k * W * ct

    def _gradient(self, W, dW, d2W, ct, st):
        a, k, om = self.alpha, self.k, self.omega
        return (a * k * dW * ct, a * d2W * st, -a * om * dW * ct, a * k * k * W * st,
                -a * k * dW * ct, -a * k * om * W * st)

    def flow(self, x, z, t):
        return self._flow(*self._parts(x, z, t))

    def gradient(self, x, z, t):
        return self._gradient(*self._parts(x, z, t))

    def flow_and_gradient(self, x, z, t):
        parts = self._parts(x, z, t)
        return self._flow(*parts) + self._gradient(*parts)


def example_grid() -> GriddedOcean:
    """Fig. 2's wave (Mode1Wave's start values) on gridded.EXAMPLE_AXES, wrapped in time: the
    gridded_ocean block's grid when it is given none (what examples/gridded/make_grid.py
    writes)."""
    a = gridded.EXAMPLE_AXES
    return gridded.sampled(Mode1Wave.from_parameters({}), a["x"], a["z"], a["t"],
                           gridded.EXAMPLE_PERIOD)


class GriddedBlockOcean(GriddedOcean):
    """The gridded_ocean block's ocean: the grid it is given, else ``example_grid()``."""

    @classmethod
    def from_parameters(cls, values) -> GriddedOcean:
        grid = values.get("grid") if isinstance(values, dict) else getattr(values, "grid", None)
        return example_grid() if grid is None else GriddedOcean.from_parameters({"grid": grid})


#: project ocean block name -> its Ocean (the block's FMU parameters are the class's PARAMETERS)
OCEANS: dict[str, type[Ocean]] = {"wave_field": Mode1Wave, "two_layer_wave": TwoLayerWave,
                                  "wave_superposition": WaveSuperposition,
                                  "stratified_wave": StratifiedWave,
                                  "gridded_ocean": GriddedBlockOcean}
