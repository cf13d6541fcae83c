"""`make bench`: the Fig. 2 mission on the FMUs and on the monolithic reference, timed in one run.

Prints microseconds per FMU step (wall time of the stepping loop / doStep calls) and the
co-simulation / reference wall-time ratio, medians of several runs. Never run by the tests.
"""
from __future__ import annotations

import json
import pathlib
import platform
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator import build, cosim, mission, reference  # noqa: E402

REPEATS = 3


def main() -> None:
    fmus = build.ensure_built()
    m = mission.load(ROOT / "examples" / "fig2.toml")
    cos, ref = [], []
    for _ in range(REPEATS):  # interleaved, so machine noise hits both alike
        started = time.perf_counter()
        run = cosim.simulate(m, fmus)
        cos.append((time.perf_counter() - started, run.wall_s, run.fmu_steps))
        started = time.perf_counter()
        reference.simulate(m)
        ref.append(time.perf_counter() - started)
    us = statistics.median(w / n * 1e6 for _, w, n in cos)
    whole = statistics.median(c for c, _, _ in cos)
    ratio = statistics.median(c / r for (c, _, _), r in zip(cos, ref))
    result = {"machine": f"{platform.machine()} {platform.processor() or ''} "
                         f"python {platform.python_version()}",
              "fig2_us_per_fmu_step": us, "fig2_cosim_wall_s": whole,
              "fig2_reference_wall_s": statistics.median(ref),
              "cosim_over_reference": ratio, "fmu_steps": cos[0][2], "repeats": REPEATS}
    print(f"Fig. 2 co-simulation: {us:.2f} us per FMU step ({cos[0][2]} doStep calls, "
          f"{whole:.2f} s with set-up)")
    print(f"Fig. 2 reference (RK4, {m.simulation.reference_substeps} substeps): "
          f"{statistics.median(ref):.2f} s; co-simulation / reference wall time = {ratio:.2f}")
    (ROOT / "benchmarks" / "results.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
