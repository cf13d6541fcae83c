"""Does a mission give the same answer whoever runs it?  Our master, fmpy.ssp, ecos, one FMU.

    python benchmarks/tool_agreement.py [MISSION] [--step H] [--stop T] [--tools fmpy,ecos,fmu]

Exports MISSION (default examples/fig2.toml, the whole mission with estimation) as SSP and as one
FMU (export --fmu), runs it in our master (until every drifter has surfaced) and in each tool
(fmpy.ssp and ecos on the SSP, fmpy.simulate_fmu on the one FMU) to the mission's stop time, and
prints per tool: the worst estimate errors against the true wave (alpha, k, omega relative; phi
in rad), the meeting point (mean final x) and its gap to ours, the final spread, and max |z|.
Not a test (the tests hold CI-sized versions of it: tests/test_ssp_export.py); docs/ssp.md
records its numbers.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys
import tempfile
from dataclasses import replace

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator import build, cosim, fmu_export, mission, ssp, ssp_tools  # noqa: E402


def errors(w, alpha, k, omega, phi) -> dict:
    return {"alpha": float(np.max(np.abs(np.asarray(alpha) / w.alpha - 1))),
            "k": float(np.max(np.abs(np.asarray(k) / w.k - 1))),
            "omega": float(np.max(np.abs(np.asarray(omega) / w.omega - 1))),
            "phi": float(max(abs(math.remainder(p - w.phi, 2 * math.pi)) for p in phi))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission", nargs="?", default=str(ROOT / "examples" / "fig2.toml"))
    ap.add_argument("--step", type=float)
    ap.add_argument("--stop", type=float)
    ap.add_argument("--tools", default="fmpy,ecos,fmu",
                    help="fmpy (fmpy.ssp), ecos (ecospy), fmu (the one-FMU export in fmpy)")
    args = ap.parse_args(argv)
    m = mission.load(args.mission)
    sim = m.simulation
    m = replace(m, simulation=replace(sim, step=args.step or sim.step,
                                      stop_time=args.stop or sim.stop_time))
    h, stop = m.simulation.step, m.simulation.stop_time
    fmus = build.ensure_built()
    ours = cosim.simulate(m, fmus)
    s = ours.summary()
    w = m.wave
    est = s["estimates"]
    rows = [("ours", ours.times[-1], ours["x"][-1], ours["z"][-1],
             errors(w, *([e[p] for e in est] for p in ("alpha", "k", "omega", "phi"))))]
    with tempfile.TemporaryDirectory() as out:
        archive = ssp.export(m, out, fmus)
        for tool in args.tools.split(","):
            if tool == "fmu":
                one = fmu_export.export_fmu(m, out, fmus)
                run = ssp_tools.run_one_fmu(one, h, stop)
            else:
                run = {"fmpy": ssp_tools.run_fmpy, "ecos": ssp_tools.run_ecos}[tool](archive, h,
                                                                                    stop)
            c = run.controllers
            rows.append((run.tool, run.t, run.x, run.z,
                         errors(w, c["alpha_hat"], c["k_hat"], c["omega_hat"], c["phi_hat"])))
    ref = rows[0][2].mean()
    print(f"{m.name}: h = {h} s, stop = {stop} s; ours ended at {ours.times[-1]} s "
          f"({'all surfaced' if s.get('surfaced') else 'not surfaced'})")
    print("tool      t_end    alpha_err  k_err      omega_err  phi_err    meet_x      gap       "
          "spread    max|z|")
    for name, t, x, z, e in rows:
        print(f"{name:9s} {t:7.1f}  {e['alpha']:.3e}  {e['k']:.3e}  {e['omega']:.3e}  "
              f"{e['phi']:.3e}  {x.mean():10.5f}  {x.mean() - ref:+.5f}  {np.ptp(x):.5f}  "
              f"{np.max(np.abs(z)):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
