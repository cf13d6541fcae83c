"""`--animate`: the drifters moving through the moving flowfield, their phase shown (mission.gif)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fmus.model import wave
from fmus.model.autonomy import PHASES
from ..results import Results

PHASE_COLORS = {-1: "black", 0: "tab:orange", 1: "tab:purple", 2: "tab:green", 3: "tab:blue",
                4: "white"}


def animate(results: Results, path: Path, frames: int = 60, fps: int = 8) -> Path:
    """A small GIF (about 60 frames): fx at each frame's time behind the drifters' positions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    m, w = results.mission, results.mission.wave
    x, z, phase = results["x"], results["z"], results["phase"]
    rows = np.unique(np.linspace(0, results.rows - 1, min(frames, results.rows)).astype(int))
    lo, hi = np.nanmin(x) - 10.0, np.nanmax(x) + 10.0
    X, Z = np.meshgrid(np.linspace(lo, hi, 60), np.linspace(-w.H, 0, 24))
    fig, ax = plt.subplots(figsize=(5, 3), dpi=60)
    vmax = w.alpha * np.pi / w.H
    # few flat colours keep the GIF small (its palette compresses frame to frame)
    mesh = ax.imshow(np.zeros_like(X), cmap=plt.get_cmap("RdBu_r", 8), vmin=-vmax, vmax=vmax,
                     origin="lower", extent=(lo, hi, -w.H, 0), aspect="auto",
                     interpolation="nearest")
    dots = ax.scatter(x[0], z[0], s=40, edgecolors="k", zorder=3)
    title = ax.set_title("")
    ax.set_xlim(lo, hi)
    ax.set_ylim(-w.H, 0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    handles = [plt.Line2D([], [], marker="o", ls="", mfc=c, mec="k", label=PHASES[p])
               for p, c in PHASE_COLORS.items() if p >= 0]
    ax.legend(handles=handles, fontsize=6, loc="lower right", ncol=3)
    fig.tight_layout()

    def draw(r):
        t = results.times[r]
        fx, _ = wave.flow(X, Z, t, w.H, w.alpha, w.k, w.omega, w.phi)
        mesh.set_data(fx)
        dots.set_offsets(np.column_stack([x[r], z[r]]))
        dots.set_facecolors([PHASE_COLORS.get(int(p), "grey") if np.isfinite(p) else "grey"
                             for p in phase[r]])
        title.set_text(f"{m.name}  t = {t:7.0f} s")
        return mesh, dots, title

    FuncAnimation(fig, draw, frames=rows, blit=False).save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
