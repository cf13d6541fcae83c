"""The vehicle: one object per drifter model, every model with the same shape.

A vehicle answers, for its own dynamics, what every consumer asks: the state (x, z, v) after a
step given the water (``step``, exact), the horizontal speed and its rate (``velocity``,
``acceleration``), the water velocity its own sensors imply (``water_velocity``, what the estimator
inverts), the signal a rendezvous law drives to agreement (``agreement``), where a neighbour heard
``age`` s ago is now (``dead_reckoning``) and the rate the theorems' bound on dw/dt uses
(``bound_rate``).  Its buoyancy engine (``Engine``: the largest speed u_max, the response time tau)
is part of it.  The models: ``Lagrangian`` (3), ``LinearDrag`` (2), ``QuadraticDrag``.

The model is chosen once, here: ``from_code`` decodes the FMU integer parameter ``model`` (the
controller's Settings, the drifter block), ``from_block`` a vehicle block by name and parameters
(the monolithic reference), ``by_name`` a mission's ``drifter.model``.  Nothing else compares a
model code.  Every method takes Python floats or numpy arrays alike (numerics.math_for).
"""
from __future__ import annotations

import math

import numpy as np

from .numerics import clip, math_for, sgn

LAGRANGIAN = 0  #: FMU encoding of the first-order model (3): the drifter moves with the water
DRAG = 1  #: FMU encoding of the second-order model (2): linear (Stokes) drag
MODELS = {"lagrangian": LAGRANGIAN, "drag": DRAG}  #: a mission's drifter.model -> its encoding

NO_LIMIT = 0.0  #: u_max encoding of "no speed limit" (an FMU parameter cannot be infinite)


P_ATM = 101325.0  #: [Pa] the atmosphere on the sea surface (the pump works against it too)
RHO_SEA = 1025.0  #: [kg/m^3] sea water density the pump's pressure is taken with
G = 9.81  #: [m/s^2]


class Engine:
    """The buoyancy engine (docs/sea.md, "The buoyancy engine"): largest vertical speed through
    the water u_max (<= 0, ``NO_LIMIT``: none), the pump's rate limit and the hull's
    first-order response time tau (<= 0: at once).

    The engine's displaced volume V sets the speed it drives the hull to, the set point
    s = u_max V / volume (``volume`` [m^3]: the volume change from neutral that gives u_max;
    linear in V, see docs/sea.md for where that leaves a real float).  The pump moves V at most
    at ``pump_rate`` [m^3/s], so s moves towards the command u_c = command(u) at most at
    ``slew`` = pump_rate u_max / volume [m/s^2] (0: no rate limit, s = u_c at once).  The speed
    through the water u_w follows s with the lag: du_w/dt = (s - u_w) / tau.  Pumping oil out
    (dV > 0, buoyancy up) costs (p_atm + rho g (-z)) dV / ``efficiency`` [J]; letting it back
    in through the valve is free."""

    __slots__ = ("u_max", "tau", "pump_rate", "volume", "efficiency", "slew", "pumped")

    def __init__(self, u_max=NO_LIMIT, tau=0.0, pump_rate=0.0, volume=0.0, efficiency=0.0):
        self.u_max = NO_LIMIT if u_max is None else float(u_max)
        self.tau = float(tau)
        self.pump_rate, self.volume = float(pump_rate), float(volume)
        self.efficiency = float(efficiency)
        limited = self.pump_rate > 0.0 and self.volume > 0.0 and self.u_max > 0.0
        self.slew = self.pump_rate * self.u_max / self.volume if limited else 0.0
        #: True if the engine has a pump model (a rate limit or an energy budget): its set
        #: point is then a state of its own (an attribute: a vehicle FMU reads it every step)
        self.pumped = self.slew > 0.0 or (self.efficiency > 0.0 and self.volume > 0.0
                                          and self.u_max > 0.0)

    def command(self, u):
        """The vertical speed through the water the engine can be asked for: u clipped to
        [-u_max, u_max]; no limit leaves u as it is."""
        u_max = self.u_max
        if u_max <= 0.0:
            return u
        return clip(u, -u_max, u_max)

    def step(self, u_state, u, dt, _exp=math.exp):
        """(speed at the end of the step, mean speed over it) [m/s] holding the command u over
        dt, exactly: du_w/dt = (u_c - u_w) / tau with u_c = command(u), so
        u_w(s) = u_c + (u_state - u_c) e^(-s/tau) and its mean over dt is
        u_c + (u_state - u_c) tau (1 - e^(-dt/tau)) / dt.  tau <= 0: u_w = u_c at once.  Both
        stay within [-u_max, u_max] when u_state does (convex combinations).  Floats.
        (Without a pump model; with one: ``pump_step``.)"""
        u_c = self.command(u)
        tau = self.tau
        if tau <= 0.0:
            return u_c, u_c
        decay = _exp(-dt / tau)
        gap = u_state - u_c
        return u_c + gap * decay, u_c + gap * tau * (1.0 - decay) / dt

    def set_point(self, s_state, u, elapsed):
        """The set point ``elapsed`` s after a step began at s_state with the command u held:
        s moves towards u_c = command(u) at the slew rate and stops there (closed form)."""
        u_c = self.command(u)
        if self.slew <= 0.0:
            return u_c
        reach = self.slew * elapsed
        return s_state + min(max(u_c - s_state, -reach), reach)

    def pump_step(self, s_state, u_state, u, dt, _exp=math.exp):
        """(set point, speed at the end of the step, mean speed over it) [m/s] with the pump's
        rate limit, exactly: s ramps at the slew rate for T1 = min(dt, |u_c - s| / slew) and is
        held after; u_w follows the ramp s0 + q t as s0 + q t - q tau + (u0 - s0 + q tau) e^(-t/tau)
        (the lag's response to a ramp), then the held s as in ``step``."""
        u_c = self.command(u)
        gap = u_c - s_state
        slew, tau = self.slew, self.tau
        if slew > 0.0 and gap != 0.0:
            q = slew if gap > 0.0 else -slew
            reach = abs(gap) / slew
            t1, s1 = (reach, u_c) if reach <= dt else (dt, s_state + q * dt)
        else:  # no rate limit: the set point is the command at once
            t1, q, s_state, s1 = 0.0, 0.0, u_c, u_c
        if tau <= 0.0:  # u_w = s
            mean = ((s_state + 0.5 * q * t1) * t1 + s1 * (dt - t1)) / dt
            return s1, s1, mean
        area = 0.0
        u0 = u_state
        if t1 > 0.0:
            decay = _exp(-t1 / tau)
            c = u0 - s_state + q * tau
            area += (s_state - q * tau) * t1 + 0.5 * q * t1 * t1 + c * tau * (1.0 - decay)
            u0 = s_state + q * t1 - q * tau + c * decay
        rest = dt - t1
        if rest > 0.0:
            decay = _exp(-rest / tau)
            g = u0 - s1
            area += s1 * rest + g * tau * (1.0 - decay)
            u0 = s1 + g * decay
        return s1, u0, area / dt

    def rate(self, u_state, u):
        """du_w/dt = (command(u) - u_state) / tau [m/s^2] (tau > 0), for integrators."""
        return (self.command(u) - u_state) / self.tau

    def pumped_volume(self, s_from, s_to):
        """The volume [m^3] the pump pushes out moving the set point from s_from to s_to
        (only dV > 0 counts: the valve lets the oil back for free)."""
        if self.u_max <= 0.0 or self.volume <= 0.0:
            return 0.0
        return max(s_to - s_from, 0.0) * self.volume / self.u_max

    def spent(self, s_from, s_to, z_from, z_to):
        """(energy [J], volume [m^3]) of one step whose set point went from s_from to s_to
        (monotone: the command is held) while the height went from z_from to z_to; the
        pressure is taken at the step's mean height."""
        dv = self.pumped_volume(s_from, s_to)
        if dv == 0.0:
            return 0.0, 0.0
        return dv * self.energy_per_volume(0.5 * (z_from + z_to)), dv

    def energy_per_volume(self, z):
        """[J/m^3] the pump spends per m^3 pushed out at height z: (p_atm + rho g (-z)) /
        efficiency (no energy model: 0)."""
        if self.efficiency <= 0.0:
            return 0.0
        return (P_ATM + RHO_SEA * G * max(-z, 0.0)) / self.efficiency


def path_rates(gradient, vx, vz):
    """(rx, rz): d/dt of (fx, fz) along a path moving at (vx, vz) [m/s^2], from the flow's
    partial derivatives ``gradient`` = (dfx/dx, dfx/dz, dfx/dt, dfz/dx, dfz/dz, dfz/dt)."""
    gxx, gxz, gxt, gzx, gzz, gzt = gradient
    return gxt + vx * gxx + vz * gxz, gzt + vx * gzx + vz * gzz


def _zero_like(q):
    return np.zeros_like(q) if isinstance(q, np.ndarray) else 0.0


class Vehicle:
    """The shape every drifter model has (see the module docstring); z: dz/dt = fz + u, held
    in the water column [-H, 0], for every model.

    Attributes: ``name`` (a mission's drifter.model, or the block's), ``code`` (its FMU
    encoding, None for a block-only model), ``order`` (1: the state is the position, the
    horizontal speed is the water's; 2: the vehicle has its own horizontal speed), ``c`` (the
    linear drag rate [1/s] the laws and the navigation filter use; 0 without drag),
    ``theorem`` (the paper's theorem whose gain conditions hold for its law; None: none),
    ``engine``."""

    name: str = ""
    code: int | None = None
    order: int = 1
    c: float = 0.0
    theorem: str | None = None

    def __init__(self, engine: Engine | None = None):
        self.engine = Engine() if engine is None else engine

    def step(self, x, z, v, fx, fz, u, dt, H, rx=0.0, rz=0.0):
        """(x, z, v) after dt, the water seen as fx + rx s, fz + rz s over the step (rx, rz:
        the flow's rates along the path, ``path_rates``; 0: the zero-order hold) and u held."""
        raise NotImplementedError

    def velocity(self, v_state, fx):
        """The horizontal speed [m/s] given the velocity state and the water's fx."""
        raise NotImplementedError

    def acceleration(self, v_state, fx, fx_before=None, dt=0.0):
        """d(velocity)/dt [m/s^2]; ``fx_before``, ``dt``: the water at the start of the last
        step, for a model whose speed is the water's (its rate along the path)."""
        raise NotImplementedError

    def water_velocity(self, v, a):
        """The water velocity fx a vehicle moving at v with acceleration a is in [m/s]."""
        raise NotImplementedError

    def agreement(self, x, v, a):
        """(y, dy/dt): the vehicle's quantity a rendezvous law drives to agreement."""
        raise NotImplementedError(f"no rendezvous law for the {self.name} model")

    def dead_reckoning(self, x, v, a, age):
        """(x, v) of a vehicle heard ``age`` s ago with (x, v, a), carried forward."""
        raise NotImplementedError

    def bound_rate(self, k):
        """The factor of (alpha pi / H) A^2 in the theorems' bound h(A) on |dw/dt|."""
        raise NotImplementedError(f"no gain theorem for the {self.name} model")

    def decay_rate(self, lag):
        """The rate [1/s] at which the speed relaxes to the water's when it lags it by ``lag``
        [m/s] (the stiffness an explicit integrator must resolve; 0: no own speed)."""
        return 0.0

    def validate(self) -> None:
        """ValueError if the parameters leave the model undefined."""

    @staticmethod
    def _z(z, fz, u, dt, H, rz, half):
        return clip(z + (fz + u) * dt + rz * half, -H, 0.0)


class Lagrangian(Vehicle):
    """First-order model (3): dx/dt = fx, the drifter moves with the water; law (9)."""

    name, code, order, theorem = "lagrangian", LAGRANGIAN, 1, "5.4"

    def step(self, x, z, v, fx, fz, u, dt, H, rx=0.0, rz=0.0):
        """x gains fx dt + rx dt^2/2 (exact for the linearly extrapolated water)."""
        half = 0.5 * dt * dt
        return x + fx * dt + rx * half, self._z(z, fz, u, dt, H, rz, half), fx + rx * dt

    def velocity(self, v_state, fx):
        return fx

    def acceleration(self, v_state, fx, fx_before=None, dt=0.0):
        """The water's change along the path over the last step (0 without one): the laws
        never read it."""
        if fx_before is not None and dt > 0:
            return (fx - fx_before) / dt
        return _zero_like(fx)

    def water_velocity(self, v, a):
        return v

    def agreement(self, x, v, a):
        """Law (9): y = x."""
        return x, v

    def dead_reckoning(self, x, v, a, age):
        return x + v * age, v

    def bound_rate(self, k):
        """Theorem 5.4: h(A) = (4 + k) (alpha pi/H) A^2 + omega A."""
        return 4.0 + k


class LinearDrag(Vehicle):
    """Second-order model (2): dv/dt = -c (v - fx), dx/dt = v; law (14) y = c x + v."""

    name, code, order, theorem = "drag", DRAG, 2, "6.4"

    def __init__(self, c, engine: Engine | None = None):
        super().__init__(engine)
        self.c = float(c)

    def step(self, x, z, v, fx, fz, u, dt, H, rx=0.0, rz=0.0):
        """With q = v - fx + rx/c: v(dt) = fx + rx dt - rx/c + q e^(-c dt), and x gains
        fx dt + rx dt^2/2 - rx dt/c + q (1 - e^(-c dt))/c."""
        m = math_for(x, z, v)
        c = self.c
        half = 0.5 * dt * dt
        decay = m.exp(-c * dt)
        lag = rx / c
        q = v - fx + lag
        x_new = x + fx * dt + rx * half - lag * dt + q * (1.0 - decay) / c
        return x_new, self._z(z, fz, u, dt, H, rz, half), fx + rx * dt - lag + q * decay

    def velocity(self, v_state, fx):
        return v_state

    def acceleration(self, v_state, fx, fx_before=None, dt=0.0):
        """(2b): -c (v - fx)."""
        return -self.c * (v_state - fx)

    def water_velocity(self, v, a):
        """Invert (2b): fx = v + a / c."""
        return v + a / self.c

    def agreement(self, x, v, a):
        """Law (14): y = c x + v, dy/dt = c v + a."""
        c = self.c
        return c * x + v, c * v + a

    def dead_reckoning(self, x, v, a, age):
        return x + (v + 0.5 * a * age) * age, v + a * age

    def bound_rate(self, k):
        """Theorem 6.4: h(A) = (4 c + k) (alpha pi/H) A^2 + omega A."""
        return 4.0 * self.c + k

    def decay_rate(self, lag):
        return self.c

    def validate(self) -> None:
        if not self.c > 0.0:
            raise ValueError("the drag model needs cd_over_m > 0")


class QuadraticDrag(Vehicle):
    """dv/dt = -c (v - fx)|v - fx| (the paper's nonlinear second order), c = cq_over_m [1/m].

    No law of the paper is written for it (a controller takes the linear-drag law (14) with a
    linearised c); its step holds the water over the step (rx, rz unused: the block reads no
    gradient)."""

    name, order = "quadratic_drag", 2

    def __init__(self, cq_over_m, engine: Engine | None = None):
        super().__init__(engine)
        self.cq = float(cq_over_m)

    def step(self, x, z, v, fx, fz, u, dt, H, rx=0.0, rz=0.0):
        """With r = v - fx: r(t) = r0 / (1 + c |r0| t), and x gains
        fx t + sgn(r0) ln(1 + c |r0| t) / c."""
        m = math_for(x, z, v)
        c = self.cq
        r0 = v - fx
        grow = 1.0 + c * abs(r0) * dt
        x_new = x + fx * dt + sgn(r0) * m.log(grow) / c
        return x_new, m.clip(z + (fz + u) * dt, -H, 0.0), fx + r0 / grow

    def velocity(self, v_state, fx):
        return v_state

    def acceleration(self, v_state, fx, fx_before=None, dt=0.0):
        r = v_state - fx
        return -self.cq * r * abs(r)

    def water_velocity(self, v, a):
        """fx = v + sgn(a) sqrt(|a| / c)."""
        return v + sgn(a) * math_for(a).sqrt(abs(a) / self.cq)

    def dead_reckoning(self, x, v, a, age):
        return x + (v + 0.5 * a * age) * age, v + a * age

    def decay_rate(self, lag):
        """d(-c r|r|)/dr = -2 c |r|."""
        return 2.0 * self.cq * abs(lag)

    def validate(self) -> None:
        if not self.cq > 0.0:
            raise ValueError("the quadratic drag model needs cq_over_m > 0")


def from_code(code, cd_over_m=0.0, engine: Engine | None = None) -> Vehicle:
    """The vehicle an FMU's integer ``model`` parameter encodes (LAGRANGIAN, DRAG)."""
    if code == DRAG:
        return LinearDrag(cd_over_m, engine)
    if code == LAGRANGIAN:
        return Lagrangian(engine)
    raise ValueError(f"unknown drifter model {code!r}")


def by_name(name: str, cd_over_m=0.0, engine: Engine | None = None) -> Vehicle:
    """The vehicle of a mission's ``drifter.model`` (a key of MODELS)."""
    return from_code(MODELS[name], cd_over_m, engine)


QUADRATIC_DEFAULT = 40.0  #: the quadratic_drifter block's default cq_over_m [1/m]

#: the project's vehicle blocks: block name -> the vehicle its parameters make
BLOCKS = {
    "drifter": lambda p, engine: from_code(int(p.get("model", LAGRANGIAN)),
                                           float(p.get("cd_over_m", 0.0)), engine),
    "quadratic_drifter": lambda p, engine: QuadraticDrag(
        float(p.get("cq_over_m", QUADRATIC_DEFAULT)), engine),
}


def from_block(block: str, parameters, engine: Engine | None = None) -> Vehicle:
    """The vehicle of project block ``block`` with parameters ``parameters`` (a mapping);
    KeyError for a block this model has no vehicle of."""
    return BLOCKS[block](parameters, engine)
