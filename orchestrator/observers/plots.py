"""The three figures of a run: paths (like Fig. 2), time series, and the flowfield (like Fig. 1)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fmus.model import wave
from ..results import Results


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colors(n):
    plt = _pyplot()
    cmap = plt.get_cmap("tab10" if n <= 10 else "viridis")
    return [cmap(i if n <= 10 else i / max(1, n - 1)) for i in range(n)]


def trajectories(results: Results, path: Path) -> Path:
    plt = _pyplot()
    m = results.mission
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x, z = results["x"], results["z"]
    for i, c in enumerate(_colors(len(m.drifters))):
        ax.plot(x[:, i], z[:, i], color=c, lw=1.0, label=f"drifter {i}")
        ax.plot(x[0, i], z[0, i], "o", color=c, mfc="none", ms=8)
        ax.plot(x[-1, i], z[-1, i], "x", color=c, ms=6)
    ax.set_ylim(-m.wave.H, 0)
    ax.set_xlabel("x [m] (wave propagation)")
    ax.set_ylabel("z [m] (surface 0)")
    ax.set_title(f"{m.name}: drifter paths ('o' start, 'x' end, {m.drifter.model})")
    if len(m.drifters) <= 10:
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def timeseries(results: Results, path: Path) -> Path:
    plt = _pyplot()
    m = results.mission
    t = results.times
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, c in enumerate(_colors(len(m.drifters))):
        axes[0].plot(t, results["x"][:, i], color=c, lw=1.0, label=f"drifter {i}")
        axes[1].plot(t, results["z"][:, i], color=c, lw=1.0)
    axes[0].set_ylabel("x [m]")
    if len(m.drifters) <= 10:
        axes[0].legend(fontsize=8, ncol=min(5, len(m.drifters)))
    axes[1].set_ylabel("z [m]")
    axes[1].set_ylim(-m.wave.H, 0)
    axes[1].axhline(-m.wave.H / 2, color="0.6", lw=0.8, ls="--")
    spread = np.maximum(results.spread, 1e-12)
    axes[2].semilogy(t, spread, color="k", lw=1.0)
    axes[2].axhline(m.simulation.tolerance, color="tab:red", lw=0.8, ls="--",
                    label=f"tolerance {m.simulation.tolerance:g} m")
    axes[2].set_ylabel("spread max-min x [m]")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def flowfield(results: Results, path: Path, t: float = 0.0) -> Path:
    plt = _pyplot()
    m = results.mission
    w = m.wave
    xs = [d.x for d in m.drifters]
    wavelength = 2 * np.pi / w.k
    lo, hi = min(xs) - 0.25 * wavelength, max(xs) + 0.25 * wavelength
    X, Z = np.meshgrid(np.linspace(lo, hi, 240), np.linspace(-w.H, 0, 120))
    fx, fz = wave.flow(X, Z, t, w.H, w.alpha, w.k, w.omega, w.phi)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    speed = np.hypot(fx, fz)
    mesh = ax.pcolormesh(X, Z, fx, cmap="RdBu_r", shading="auto")
    fig.colorbar(mesh, ax=ax, label="fx [m/s]")
    ax.streamplot(X, Z, fx, fz, color="k", linewidth=0.5 + speed / speed.max(), density=1.2,
                  arrowsize=0.8)
    ax.plot(xs, [d.z for d in m.drifters], "o", color="gold", mec="k", ms=8, label="start")
    ax.set_xlim(lo, hi)
    ax.set_ylim(-w.H, 0)
    ax.set_xlabel("x [m] (wave propagation)")
    ax.set_ylabel("z [m] (surface 0)")
    ax.set_title(f"flowfield (1) at t = {t:g} s")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def all_plots(results: Results, out: Path) -> list[Path]:
    return [trajectories(results, out / "trajectories.png"),
            timeseries(results, out / "timeseries.png"),
            flowfield(results, out / "flowfield.png")]
