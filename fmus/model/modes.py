"""Mode 1 of a stratified column (docs/stratification.md): the vertical Sturm-Liouville problem
for the vertical-velocity structure W(z) with a rigid lid, W(0) = W(-H) = 0,

    W'' + k^2 (N^2(z) - omega^2) / (omega^2 - f^2) W = 0        (f: Coriolis parameter)

solved for given k on a uniform grid with Numerov's fourth-order scheme as the symmetric-definite
eigenproblem omega^2 (L + k^2) W = (f^2 L + k^2 N^2) W, L = A^-1 (-D2) (D2 the three-point second
difference, A the (1, 10, 1)/12 average); mode 1 is the largest omega^2.  k = 0 gives the
long-wave (hydrostatic) structure W'' + (N^2 / c^2) W = 0: c^2 the largest mu of N^2 W = mu L W.

W is normalised to max |W| = 1 with W <= 0 in the column (W'(0) > 0), so uniform N gives
W = sin(pi z / H) of the paper's wave (1).  Between the nodes W is the cubic Hermite interpolant
of the nodal W and W' (W' by fourth-order differences): W, W' and W'' of one piecewise cubic, so
a flow built on them is exactly divergence free and its gradient is exactly its derivative.
Numpy and the standard library only (it runs inside the FMUs).
"""
from __future__ import annotations

import math

import numpy as np

OMEGA_EARTH = 7.2921159e-5  #: Earth's rotation rate [rad/s]
GRID = 200  #: default number of grid intervals over the column
_floor = math.floor


def coriolis(latitude: float) -> float:
    """f = 2 Omega sin(latitude) [rad/s] (latitude in degrees north)."""
    return 2.0 * OMEGA_EARTH * math.sin(math.radians(latitude))


class ModeError(ValueError):
    """No mode-1 wave for these numbers (one line)."""


def _numerov_operator(n, h):
    """L = A^-1 (-D2) on the n - 1 interior nodes (rigid lid: W = 0 at both ends), A the
    (1, 10, 1)/12 average: Numerov's W'' + q W = 0 reads -D2 W = A (q W), i.e. L W = q W.  A and -D2
    are both polynomials of the shift, so they commute and L is symmetric positive definite."""
    m = n - 1
    D = np.zeros((m, m))
    A = np.zeros((m, m))
    i = np.arange(m)
    D[i, i], A[i, i] = 2.0 / (h * h), 10.0 / 12.0
    D[i[:-1], i[:-1] + 1] = D[i[:-1] + 1, i[:-1]] = -1.0 / (h * h)
    A[i[:-1], i[:-1] + 1] = A[i[:-1] + 1, i[:-1]] = 1.0 / 12.0
    L = np.linalg.solve(A, D)
    return 0.5 * (L + L.T)


def _largest(A, B):
    """(eigenvalue, eigenvector) of the symmetric-definite A v = mu B v with the largest mu
    (B = R R^T by Cholesky, then the symmetric R^-1 A R^-T)."""
    R = np.linalg.cholesky(B)
    Ri = np.linalg.solve(R, np.eye(R.shape[0]))
    C = Ri @ A @ Ri.T
    vals, vecs = np.linalg.eigh(0.5 * (C + C.T))
    return float(vals[-1]), Ri.T @ vecs[:, -1]


def _nodal_derivative(W, h):
    """W' at every node, fourth order: central five-point inside, one-sided five-point at the two
    nodes next to each end (the end's stencil reversed, with the sign of the reversal)."""
    d = np.empty_like(W)
    d[2:-2] = (W[:-4] - 8.0 * W[1:-3] + 8.0 * W[3:-1] - W[4:]) / (12.0 * h)
    end = np.array(((-25.0, 48.0, -36.0, 16.0, -3.0), (-3.0, -10.0, 18.0, -6.0, 1.0)))
    d[0:2] = end @ W[:5] / (12.0 * h)
    d[-1:-3:-1] = -(end @ W[-1:-6:-1]) / (12.0 * h)
    return d


def _largest_inner(p0, p1, p2, p3) -> float:
    """The largest |p0 + p1 t + p2 t^2 + p3 t^3| at the critical points inside 0 < t < 1 of each
    cubic (arrays: one cubic per interval), 0.0 if none has one there."""
    A, B, C = 3.0 * p3, 2.0 * p2, p1  # the derivative A t^2 + B t + C
    quadratic = A != 0.0
    disc = B * B - 4.0 * A * C
    real = quadratic & (disc >= 0.0)
    root = np.sqrt(np.where(real, disc, 0.0))
    A2 = 2.0 * np.where(quadratic, A, 1.0)
    linear = ~quadratic & (B != 0.0)
    best = 0.0
    for t, valid in (((-B + root) / A2, real), ((-B - root) / A2, real),
                     (-C / np.where(linear, B, 1.0), linear)):
        inside = valid & (t > 0.0) & (t < 1.0)
        if np.any(inside):
            ti = t[inside]
            v = p0[inside] + ti * (p1[inside] + ti * (p2[inside] + ti * p3[inside]))
            best = max(best, float(np.max(np.abs(v))))
    return best


class Mode:
    """Mode 1 of ``profile`` at wavenumber k [rad/m] and Coriolis f [rad/s]: ``omega`` [rad/s],
    the phase speed ``c`` = omega / k [m/s] (k = 0: the long-wave speed), the nodes ``z``, the
    nodal ``W`` and ``dW``, and W, W', W'' anywhere in the column (``structure``)."""

    def __init__(self, profile, k=0.0, f=0.0, n=GRID):
        H = profile.H
        n = int(n)
        if n < 8:
            raise ModeError(f"mode solver: {n} grid intervals; at least 8")
        k, f = abs(float(k)), abs(float(f))
        h = H / n
        z = np.linspace(-H, 0.0, n + 1)
        N2 = profile(z)
        L = _numerov_operator(n, h)
        Nd = np.diag(N2[1:-1])
        if k == 0.0:
            c2, v = _largest(Nd, L)  # L W = (1/c^2) N^2 W
            if not c2 > 0.0:
                raise ModeError("mode solver: no positive long-wave speed (N^2 = 0?)")
            self.omega, self.c = 0.0, math.sqrt(c2)
        else:  # omega^2 (L + k^2) W = (f^2 L + k^2 N^2) W
            om2, v = _largest(f * f * L + k * k * Nd, L + k * k * np.eye(n - 1))
            if not om2 > f * f:
                raise ModeError(f"mode solver: omega^2 = {om2:.3g} is not above f^2 = "
                                f"{f * f:.3g}: no internal wave at k = {k:g} rad/m")
            self.omega = math.sqrt(om2)
            self.c = self.omega / k
        W = np.concatenate(([0.0], v, [0.0]))
        j = int(np.argmax(np.abs(W)))
        W = W / -W[j]  # max |W| = 1, W <= 0 in the column: W'(0) > 0
        self.profile, self.H, self.k, self.f, self.n, self.h = profile, H, k, f, n, h
        self.z, self.W, self.dW = z, W, _nodal_derivative(W, h)
        # the cubic of interval j in t = (z - z_j) / h: W = a + t (b + t (c + t e))
        W0, W1, D0, D1 = W[:-1], W[1:], self.dW[:-1] * h, self.dW[1:] * h
        self._a, self._b = W0, D0
        self._c = 3.0 * (W1 - W0) - 2.0 * D0 - D1
        self._e = 2.0 * (W0 - W1) + D0 + D1
        self._coef = tuple(zip(self._a.tolist(), self._b.tolist(), self._c.tolist(),
                               self._e.tolist()))

    def __repr__(self):
        return (f"Mode(k={self.k!r}, f={self.f!r}, omega={self.omega!r}, c={self.c!r}, "
                f"n={self.n})")

    def peaks(self) -> tuple[float, float]:
        """(max |W|, max |W'|) over the column, of the piecewise cubic the flow is built on (its
        nodes and each interval's interior extrema), so that alpha |k| and alpha times them are
        the largest |fz| and |fx| a StratifiedWave makes.  max |W| is the nodal 1 plus the
        interpolant's overshoot between the nodes (of order 1e-4 at the default grid).  Uniform N:
        (1, pi / H) to the solver's accuracy."""
        a, b, c, e = self._a, self._b, self._c, self._e
        W = max(float(np.max(np.abs(self.W))), _largest_inner(a, b, c, e))
        dW = max(float(np.max(np.abs(self.dW))),
                 _largest_inner(b, 2.0 * c, 3.0 * e, np.zeros_like(e)) / self.h)
        return W, dW

    def structure(self, z):
        """(W, W', W'') at height z [m] (float or array; clamped to the column)."""
        H, h = self.H, self.h
        if type(z) is float:  # the FMUs' per-step path
            s = (min(max(z, -H), 0.0) + H) / h
            j = min(int(_floor(s)), self.n - 1)
            t = s - j
            a, b, c, e = self._coef[j]
            return (a + t * (b + t * (c + t * e)), (b + t * (2.0 * c + 3.0 * t * e)) / h,
                    (2.0 * c + 6.0 * t * e) / (h * h))
        s = (np.clip(np.asarray(z, float), -H, 0.0) + H) / h
        j = np.minimum(np.floor(s).astype(int), self.n - 1)
        t = s - j
        a, b, c, e = self._a[j], self._b[j], self._c[j], self._e[j]
        return (a + t * (b + t * (c + t * e)), (b + t * (2.0 * c + 3.0 * t * e)) / h,
                (2.0 * c + 6.0 * t * e) / (h * h))


def dispersion(profile, k, f=0.0, n=GRID) -> float:
    """omega(k) [rad/s] of mode 1."""
    return Mode(profile, k, f, n).omega


class Structure:
    """The controller's view of a mode: the normalised horizontal-flow structure d(z) = W'(z) /
    U_ref in place of cos(pi z / H), with U_ref = W' at the top of its monotone branch.

    W' of mode 1 has one zero (where |W| is largest) and increases upward from it while
    N^2 > omega^2 (W'' = -k^2 (N^2 - omega^2)/(omega^2 - f^2) W with W < 0); the branch is the
    stretch around that zero on which W' increases with z, [z_bot, z_top].  On it d runs
    monotonically from d_bot < 0 to 1 and has an inverse; outside it (a weakly stratified surface
    or bottom layer where W' turns back) the law sees the branch's end value, so the depth law
    drives a drifter back onto the branch.  Uniform N: z_top = 0, z_bot = -H, d = cos(pi z / H).
    """

    def __init__(self, mode: Mode):
        self.mode, self.H = mode, mode.H
        dW, z = mode.dW, mode.z
        tol = 1e-9 * float(np.max(np.abs(dW)))
        i0 = int(np.argmin(np.abs(mode.W - np.min(mode.W))))  # |W| largest: W' = 0 near here
        top = i0
        while top < mode.n and dW[top + 1] >= dW[top] - tol:
            top += 1
        bot = i0
        while bot > 0 and dW[bot - 1] <= dW[bot] + tol:
            bot -= 1
        self.z_top, self.z_bot = float(z[top]), float(z[bot])
        self.U_ref = float(dW[top])
        self.d_bot = float(dW[bot]) / self.U_ref
        self._zs = z[bot:top + 1]
        self._ds = dW[bot:top + 1] / self.U_ref
        self.slope_floor = 1e-12 * math.pi / self.H  # (12)'s floor, as TINY_ROOT for cos

    def flow_shape(self, z):
        """(u, w) = (W'(z) / U_ref, W(z)): the horizontal and vertical structure anywhere (the
        estimator's model), fx = alpha U_ref u sin(theta), fz = -alpha k w cos(theta)."""
        W, dW, _ = self.mode.structure(z)
        return dW / self.U_ref, W

    # -- the structure Lemma 4.2 reads (estimation/lemma42.py; CosineStructure for uniform N) --
    EQUAL_SQUARES = "the mode's u^2 is equal"
    ORDER = "the mode requires (the depth of the weaker horizontal flow has the shorter period)"
    K_FROM = ""

    def horizontal(self, z):
        """u at the scalar height z."""
        return self.flow_shape(float(z))[0]

    def ratio(self, alpha, k, omega, z):
        """r = k alpha U_ref u(z) / omega of a drifter held at z: periodic iff |r| < 1."""
        u, _ = self.flow_shape(float(z))
        return k * alpha * self.U_ref * u / omega

    def amplitudes(self, alpha, k, z):
        """(a_x, a_z) with fx = a_x sin(theta), fz = a_z cos(theta) at the heights z."""
        u, W = self.flow_shape(np.asarray(z, float))
        return alpha * self.U_ref * u, -alpha * k * W

    def alpha_of(self, K, k):
        """alpha from K = k alpha U_ref."""
        return K / (abs(k) * self.U_ref)

    def d(self, z):
        """(d, dd/dz) on the branch (z clamped to it) for the depth law; dd/dz floored > 0."""
        zc = min(max(z, self.z_bot), self.z_top)
        _, dW, d2W = self.mode.structure(float(zc))
        slope = d2W / self.U_ref if self.z_bot < z < self.z_top else 0.0
        return dW / self.U_ref, max(slope, self.slope_floor)

    def z_of(self, d):
        """The height on the branch where the structure is d (clipped to [d_bot, 1])."""
        return float(np.interp(d, self._ds, self._zs))
