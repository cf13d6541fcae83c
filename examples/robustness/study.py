"""The robustness studies of docs/robustness.md, regenerated with `drifters sweep`.

    PYTHONPATH=. python examples/robustness/study.py [--parts sea] [--sea SETUP_OR_FACTOR ...]
        [--headline-seeds 20] [--sea-seeds 10] [--workers 1] [--nice 10]
        [--out results/robustness] [--no-run] [--no-doc]
    ... --parts steps combined factors [--seeds 10] [--combined-seeds 20] [--laws ...]
        [--models ...] [--only FACTOR ...] [--cases CASE ...]        # the first study

Each part is a set of sweep files written next to this script (``sweeps/``: each can be re-run
alone with `drifters sweep`) and run with `drifters sweep`; the results go to ``--out``, the
tables into docs/robustness.md between the part's generated markers (``--no-run`` rewrites them
from the results on disk without running anything).

- ``sea`` (the default): the sea's disturbances as mission options (``[current]``, the float
  pump, measured fz and depth, ``[navigation]``, the shared channel), one at a time around the
  at-sea case of Fig. 2 with levels on both sides of their go/no-go lines, then all on at once on
  Fig. 2 and on the shelf float, for both laws where the mission accepts them (the refusals are
  tabled with their one line). One sweep file per set-up, its mission inline
  (``sweeps/disturbances/``).

The first study (its section is rewritten only when its results are on disk):

- ``steps``: the step check: the same seeded baseline missions at the study's step and at the
  figures' 0.1 s (and the sea scenario at its file's step), to show the larger step changes
  nothing that the study measures.
- ``combined``: the at-sea cases of the issue's "done when" (position fixes of 1 m every 10 s,
  range error 0.1 m, links with 2 s delay and 20 % loss), ``--combined-seeds`` missions each,
  with their Wilson intervals: Fig. 2 with the paper's vehicle, Fig. 2 at the smallest engine
  that works, Fig. 2 slowed ten times to a sea wave with a real buoyancy engine, and the shelf
  (Lagrangian) or the retired fjord (drag) sea scenario with its own engine.
- ``factors``: one factor at a time around the Fig. 2 at-sea baseline (``--seeds`` per level).

Every mission is keyed by a hash of its whole table (`drifters sweep`), and the same draws are
used at every level (common random numbers), so the baseline mission of every factor's sweep is
the combined case's: before a sweep runs, the rows it shares with sweeps already run are copied
into its sweep.csv and `drifters sweep` skips them. A re-run skips everything done.

Success, per mission: the drifters met by their own judgement (every drifter's navigated gaps to
its neighbours below ``simulation.tolerance`` = 2 m, twice the fix error, for the 60 s dwell:
only then do they rise), then all surfaced within SURFACE_SPREAD_M of each other before
``stop_time``.
"""
from __future__ import annotations

import argparse
import copy
import csv
import math
import re
import resource
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
SWEEPS = HERE / "sweeps"
DOC = ROOT / "docs" / "robustness.md"
IMG = ROOT / "docs" / "img"
BEGIN, END = "<!-- begin: examples/robustness/study.py -->", "<!-- end: examples/robustness/study.py -->"

SURFACE_SPREAD_M = 5.0  #: "surfaced together": a recovery boat's reach
SUCCESS_RATE = 0.95  #: the envelope: levels where a law succeeds in at least this share
MIN_N = 10  #: a level counts for the envelope with at least this many missions
STEP = 0.5  #: the study's step for the Fig. 2 set-up (the step check: same outcomes as at 0.1 s)
STOP = 3000.0  #: Fig. 2 at sea surfaces at ~1100 s (drag: ~1800 s); a mission has 3000 s
TWO_PI = 6.283185307179586

#: the at-sea values of the done-when (Fig. 2's own vehicle and wave in the factor study)
BASELINE = {
    "sensors.position_sigma": 1.0, "link.range_sigma": 0.1, "link.delay": 2.0,
    "link.loss": 0.2, "drifter.u_max": 10.0, "wave.alpha": 10.0,
}
#: factor -> (levels, label with unit); the baseline's value is among the levels
FACTORS = {
    "sensors.position_sigma": ([0.0, 1.0, 2.0, 3.0], "position fix error [m]"),
    "link.range_sigma": ([0.1, 0.5, 2.0], "range error [m]"),
    "link.delay": ([2.0, 5.0, 20.0], "link delay [s]"),
    "link.loss": ([0.2, 0.5, 0.8], "message loss [1]"),
    "drifter.u_max": ([1.0, 1.5, 2.0, 5.0, 10.0], "largest vertical speed u_max [m/s]"),
    "wave.alpha": ([5.0, 10.0, 20.0], "wave alpha (amplitude) [m2/s]"),
}
#: factors a law does not read (the paper's law steers on positions; the range is not used)
NOT_READ = {("paper", "link.range_sigma")}
LAWS = ("paper", "relative")
MODELS = ("lagrangian", "drag")
#: what each drifter model changes in Fig. 2's tables: the drag model with Fig. 3's drag and
#: gains that satisfy Theorem 6.4 there
MODEL_TABLES = {"lagrangian": {},
                "drag": {"drifter": {"model": "drag", "cd_over_m": 4.0},
                         "controller": {"A": 0.15, "C": 0.2}}}
U_MIN = 2.0  #: the done-when's engine for Fig. 2: a fifth of the paper's M, 0.74 m/s above alpha k
SEA_STEP_SEEDS = 2  #: the shelf's step check: its missions are hours long
#: the step check's missions per model (a drag mission at 0.1 s costs ~70 s of CPU)
STEP_SEEDS = {"lagrangian": 5, "drag": 3}
SLOW = 10.0  #: "Fig. 2 at sea": the wave and the law ten times slower, the same geometry


def at_sea(table: dict, position_sigma=1.0, depth_sigma=0.05) -> dict:
    """The done-when's sensing and links on a mission table."""
    table["sensors"] = {"position_sigma": position_sigma, "position_period": 10.0,
                        "depth_sigma": depth_sigma, "seed": 1}
    table["link"] = {"delay": BASELINE["link.delay"], "period": 4.0,
                     "loss": BASELINE["link.loss"], "range_sigma": BASELINE["link.range_sigma"],
                     "seed": 1}
    return table


def fig2_table(model: str) -> dict:
    """Fig. 2's rendezvous set-up at sea, wave given, then surfacing; the drag model with
    Fig. 3's drag and gains that satisfy Theorem 6.4 there (as tests/test_full_mission.py)."""
    table = tomllib.loads((ROOT / "examples" / "fig2_rendezvous.toml").read_text())
    table["name"] = f"at_sea_{model}"
    table["mission"].update(estimate=False, surface=True, dwell_time=60.0)
    table["simulation"].update(step=STEP, stop_time=STOP, tolerance=2.0)
    at_sea(table)
    table["drifter"]["u_max"] = BASELINE["drifter.u_max"]
    for section, values in MODEL_TABLES[model].items():
        table[section].update(values)
    return table


def slow_table(model: str) -> dict:
    """Fig. 2 at sea, ten times slower: the same geometry, alpha and omega (and C, the drag
    rate) divided by 10, so the flow moves the water ten times slower and the mission is Fig. 2's
    in a time stretched ten times (exactly, without the sensors and links, whose times are not
    stretched). The wave: 500 s period, 50 m wavelength in 100 m, N = 0.013 rad/s (1.8 kg/m^3
    top to bottom), vertical water speed alpha k = 0.126 m/s; a 0.3 m/s buoyancy engine."""
    table = fig2_table(model)
    table["name"] = f"fig2_slow_{model}"
    w = table["wave"]
    w["alpha"] /= SLOW
    w["omega"] /= SLOW
    table["controller"]["C"] /= SLOW
    table["controller"]["M"] = 0.17  # what the engine has left once it cancels alpha k
    table["drifter"]["u_max"] = 0.3
    if "cd_over_m" in table["drifter"]:
        table["drifter"]["cd_over_m"] /= SLOW
    table["mission"]["dwell_time"] *= SLOW
    table["simulation"].update(step=2.0, stop_time=STOP * SLOW, record_interval=10.0)
    return table


def sea_table(model: str) -> dict:
    """The sea scenario with its own engine, with the done-when's sensing and links: the shelf
    (Lagrangian) or the fjord (drag), estimation included; met at 2 m (twice the fix error)."""
    name = {"lagrangian": "shelf", "drag": "fjord"}[model]
    table = tomllib.loads((ROOT / "examples" / "sea" / f"{name}.toml").read_text())
    table["name"] = f"{name}_at_sea"
    at_sea(table)
    table["simulation"].update(step=2.0, stop_time=30000.0, tolerance=2.0, record_interval=10.0)
    return table


#: combined case -> (label, table builder, overrides); each runs --combined-seeds missions
COMBINED = {
    "fig2": ("Fig. 2, the paper's vehicle (u_max = M = 10 m/s)", fig2_table, {}),
    "fig2_umax": (f"Fig. 2 with a {U_MIN:g} m/s engine (a fifth of the paper's M)", fig2_table,
                  {"drifter.u_max": U_MIN}),
    "fig2_slow": ("Fig. 2 slowed 10x to a sea wave, u_max = 0.3 m/s", slow_table, {}),
    "sea": ("sea scenario with its engine: shelf (lagrangian) / fjord (drag)", sea_table, {}),
}


# -- writing the sweep files ---------------------------------------------------------------------
def toml_text(value, top: bool = False) -> str:
    if top:
        scalars = {k: v for k, v in value.items() if not isinstance(v, (dict, list))}
        lines = [f"{k} = {toml_text(v)}" for k, v in scalars.items()]
        for k, v in value.items():
            if isinstance(v, dict):
                lines += ["", f"[{k}]"] + [f"{json_key(kk)} = {toml_text(vv)}" for kk, vv in v.items()]
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for row in v:
                    lines += ["", f"[[{k}]]"] + [f"{kk} = {toml_text(vv)}" for kk, vv in row.items()]
        return "\n".join(lines) + "\n"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json_key(k)} = {toml_text(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def json_key(key: str) -> str:
    return key if key.replace("_", "").isalnum() else f'"{key}"'


def write_base(name: str, table: dict) -> str:
    SWEEPS.mkdir(exist_ok=True)
    path = SWEEPS / f"base_{name}.toml"
    path.write_text("# generated by examples/robustness/study.py\n" + toml_text(table, top=True))
    return path.name


def random_lines(seeds: int) -> list[str]:
    """A sweep file's [random] table: ``seeds`` draws of the wave's phase and the sensors' and
    links' seeds per grid point (the same draws at every point)."""
    return ["[random]", f"count = {seeds}", "seed = 1",
            f'"wave.phi" = {{uniform = [0.0, {TWO_PI!r}]}}',
            '"sensors.seed" = {integers = [0, 1000000]}',
            '"link.seed" = {integers = [0, 1000000]}', ""]


def sweep_file(stem: str, base: str, grid: dict, seeds: int, what: str) -> Path:
    """A sweep of ``grid`` (key -> levels) over ``base``, ``seeds`` draws of the wave's phase and
    the sensors' and links' seeds per grid point (the same draws at every point)."""
    lines = [f"# generated by examples/robustness/study.py: {what}", f'base = "{base}"', "",
             "[grid]"] + [f'"{k}" = {toml_text(v)}' for k, v in grid.items()]
    lines += ["", *random_lines(seeds)]
    path = SWEEPS / f"{stem}.toml"
    path.write_text("\n".join(lines))
    return path


# -- running them --------------------------------------------------------------------------------
CPU = {"s": 0.0, "missions": 0}
NICE = {"n": 10}  #: the sweeps' niceness (--nice)


def reuse(path: Path, out: Path, results: Path) -> None:
    """Copy into OUT/sweep.csv the rows of missions (same key: same whole table) that another
    sweep of the study has already run, so `drifters sweep` skips them."""
    from orchestrator import sweeps as sweep_mod

    sweep = sweep_mod.load(path, allow_long=True)
    table = sweep_mod.SweepTable(out / "sweep.csv", sweep.columns)
    known = {}
    for other in results.glob("*/sweep.csv"):
        if other.parent == out:
            continue
        for row in sweep_mod.read(other):
            if not row.get("error", "").startswith(("KilledWorker", "CancelledError")):
                known.setdefault(row["key"], row)
    new = [p for p in sweep.points if not table.done(p.key) and p.key in known]
    if not new:
        return
    out.mkdir(parents=True, exist_ok=True)
    table.open()
    for p in new:
        row = known[p.key]
        table.add(p, {c: row[c] for c in sweep_mod.METRICS} | {"error": row["error"]})
    table.close()


def all_done(path: Path, out: Path, results: Path) -> bool:
    """Copy in the rows other sweeps have run (reuse); True when every mission has its row."""
    from orchestrator import sweeps as sweep_mod

    reuse(path, out, results)
    if not (out / "sweep.csv").exists():
        return False
    done = {row["key"] for row in sweep_mod.read(out / "sweep.csv")}
    return all(p.key in done for p in sweep_mod.load(path, allow_long=True).points)


def run_sweep(path: Path, results: Path, workers: int, dry: bool) -> list[dict]:
    out = results / path.stem
    if not dry and not all_done(path, out, results):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        cmd = ["nice", "-n", str(NICE["n"]), str(Path(sys.executable).parent / "drifters"), "sweep",
               str(path), "--out", str(out), "--workers", str(workers), "--no-plots",
               "--allow-long", "-q"]
        subprocess.run(cmd, check=False, cwd=ROOT)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        CPU["s"] += (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if not (out / "sweep.csv").exists():
        return []
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


# -- reading the results -------------------------------------------------------------------------
def _float(text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def outcome(row: dict) -> str:
    """Why a mission succeeded or failed: one of OUTCOMES. Success is the protocol's own
    rendezvous (every drifter's navigated gaps below the tolerance for the dwell: it rises only
    then) followed by all drifters at the surface within SURFACE_SPREAD_M of each other.
    ``converged`` is the true spread below the tolerance from some time to the end."""
    if row.get("error"):
        return "error"
    if row.get("surfaced") == "True":
        spread = _float(row.get("surface_spread_m"))
        return "success" if spread is not None and spread < SURFACE_SPREAD_M else "surfaced apart"
    return "met, not surfaced" if row.get("converged") == "True" else "not met"


OUTCOMES = ("success", "not met", "met, not surfaced", "surfaced apart", "error")


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval (95 %) of a binomial rate k / n."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(rows: list[dict]) -> dict:
    """Success count, Wilson interval, why the others failed, median time and final spread."""
    import numpy as np

    ok = [r for r in rows if outcome(r) == "success"]
    times = [t for t in (_float(r["t_rendezvous_s"]) for r in ok) if t is not None]
    spreads = [_float(r["surface_spread_m"]) for r in ok]
    why = {}
    for r in rows:
        why[outcome(r)] = why.get(outcome(r), 0) + 1
    errors = sorted({re.sub(r"\d+(\.\d+)?", "#", r["error"])[:140] for r in rows if r.get("error")})
    n, k = len(rows), len(ok)
    return {"n": n, "k": k, "rate": k / n if n else None, "ci": wilson(k, n), "why": why,
            "tight": sum(r.get("converged") == "True" for r in ok),
            "errors": errors,
            "t_median_s": float(np.median(times)) if times else None,
            "t_range_s": (min(times), max(times)) if times else None,
            "spread_median_m": float(np.median(spreads)) if spreads else None,
            "spread_max_m": max(spreads) if spreads else None,
            "times": times, "spreads": spreads,
            "final_spreads": [_float(r["spread_m"]) for r in rows]}


def by_level(rows: list[dict], key: str, levels) -> dict:
    return {lv: summarise([r for r in rows if _float(r.get(key)) == lv]) for lv in levels}


# -- the parts -----------------------------------------------------------------------------------
def part_steps(args, dry) -> dict:
    """The same seeded missions at the study's step and at the file's (paper law): Fig. 2 at
    sea (both models) at STEP and 0.1 s; the shelf at sea at 2 s and its file's 1 s."""
    out = {}
    for model in MODELS:
        base = write_base(f"fig2_{model}", fig2_table(model))
        path = sweep_file(f"steps_{model}", base, {"simulation.step": [STEP, 0.1]},
                          STEP_SEEDS[model], f"the step check, {model}")
        out[("fig2", model)] = run_sweep(path, args.out, args.workers, dry)
    base = write_base("sea_lagrangian", sea_table("lagrangian"))
    path = sweep_file("steps_shelf", base, {"simulation.step": [2.0, 1.0]}, SEA_STEP_SEEDS,
                      "the step check, the shelf at sea")
    out[("shelf", "lagrangian")] = run_sweep(path, args.out, args.workers, dry)
    return out


def part_combined(args, dry) -> dict:
    out = {}
    for law in args.laws:
        for model in args.models:
            for case in args.cases:
                label, build, overrides = COMBINED[case]
                table = build(model)
                for key, value in overrides.items():
                    section, name = key.split(".")
                    table[section][name] = value
                base = write_base(f"{case}_{model}", table)
                path = sweep_file(f"combined_{case}_{model}_{law}", base,
                                  {"controller.law": [law]}, args.combined_seeds,
                                  f"{label}, {model}, law {law!r}")
                out[(law, model, case)] = summarise(run_sweep(path, args.out, args.workers, dry))
                if not dry:
                    show(f"combined {case} {model} {law}", out[(law, model, case)])
    return out


def part_factors(args, dry) -> dict:
    out = {}
    for law in args.laws:
        for model in args.models:
            base = write_base(f"fig2_{model}", fig2_table(model))
            for factor in args.only or FACTORS:
                if (law, factor) in NOT_READ:
                    continue
                levels = FACTORS[factor][0]
                path = sweep_file(f"{model}_{law}_{factor.replace('.', '_')}", base,
                                  {"controller.law": [law], factor: levels}, args.seeds,
                                  f"{factor} for law {law!r}, {model}")
                rows = run_sweep(path, args.out, args.workers, dry)
                out[(law, model, factor)] = by_level(rows, factor, levels)
                for lv, s in out[(law, model, factor)].items() if not dry else ():
                    show(f"{model} {law} {factor} = {lv:g}", s)
    return out


def show(what: str, s: dict) -> None:
    if s["n"]:
        print(f"{what}: {s['k']}/{s['n']} {s['why']}", flush=True)


# -- the figures ---------------------------------------------------------------------------------
def _series(factors: dict):
    for (law, model, factor), table in factors.items():
        yield factor, f"{law}, {model}", table


def _factor_axes(plt, factors, ylabel, value, title, path, log_y=False):
    names = list(FACTORS)
    fig, axes = plt.subplots(2, math.ceil(len(names) / 2), figsize=(13, 7), constrained_layout=True)
    styles = {}
    for ax, factor in zip(axes.flat, names):
        drawn = False
        for f, label, table in _series(factors):
            if f != factor:
                continue
            if not any(t["n"] for t in table.values()):
                continue
            style = styles.setdefault(label, dict(marker="osD^"[len(styles) % 4],
                                                  color=f"C{len(styles)}"))
            value(ax, [lv for lv in table], [table[lv] for lv in table], label, style)
            drawn = True
        if ylabel == "success rate":
            ax.axhline(SUCCESS_RATE, color="0.6", lw=0.8, ls="--")
            ax.set_ylim(-0.05, 1.05)
        ax.axvline(BASELINE[factor], color="0.85", lw=4, zorder=0)
        ax.set_xlabel(FACTORS[factor][1])
        ax.set_ylabel(ylabel)
        if log_y and drawn:
            ax.set_yscale("log")
        if factor == "drifter.u_max":
            ax.set_xscale("log")
            ax.set_xticks(FACTORS[factor][0], [f"{v:g}" for v in FACTORS[factor][0]])
            ax.minorticks_off()
        elif factor == "sensors.position_sigma":
            ax.set_xlim(left=-0.2)
        if not drawn:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center", color="0.5")
    handles = [plt.Line2D([], [], label=lb, **st) for lb, st in styles.items()]
    fig.legend(handles=handles, loc="outside lower center", ncols=4)
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plots(factors: dict, combined: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    IMG.mkdir(exist_ok=True)

    def rate(ax, xs, ss, label, style):
        ys = [s["rate"] if s["n"] else np.nan for s in ss]
        lo = [max(0.0, s["rate"] - s["ci"][0]) if s["n"] else 0 for s in ss]
        hi = [max(0.0, s["ci"][1] - s["rate"]) if s["n"] else 0 for s in ss]
        ax.errorbar(xs, ys, yerr=[lo, hi], capsize=3, label=label, **style)

    def spread(attr, scatter_of):
        def draw(ax, xs, ss, label, style):
            med = [s[attr] if s[attr] is not None else np.nan for s in ss]
            ax.plot(xs, med, label=label, **style)
            for x, s in zip(xs, ss):
                pts = [p for p in s[scatter_of] if p is not None]
                ax.scatter([x] * len(pts), pts, s=8, color=style["color"], alpha=0.35)
        return draw

    _factor_axes(plt, factors, "success rate", rate,
                 "Success (met by the protocol at 2 m, then surfaced within 5 m) against one factor at a "
                 "time; bars: Wilson 95 % intervals; grey: the at-sea baseline",
                 IMG / "robustness_success.png")
    _factor_axes(plt, factors, "time to rendezvous [s]", spread("t_median_s", "times"),
                 "Time to rendezvous (spread below 2 m) of the successful missions: median "
                 "(line) and each mission (dots)", IMG / "robustness_time.png")
    _factor_axes(plt, factors, "spread [m]", spread("spread_median_m", "final_spreads"),
                 "Spread at the surface of the successful missions (median, line) and final "
                 "spread of every mission (dots; failures lie high)",
                 IMG / "robustness_spread.png", log_y=True)
    if combined:
        cases = [c for c in COMBINED if any(k[2] == c for k in combined)]
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), constrained_layout=True)
        series = sorted({(law, model) for (law, model, _), s in combined.items() if s["n"]})
        for j, (law, model) in enumerate(series):
            for i, case in enumerate(cases):
                s = combined.get((law, model, case))
                if not s or not s["n"]:
                    continue
                x = i + (j - (len(series) - 1) / 2) * 0.18
                t = [v / (SLOW if case == "fig2_slow" else 1) for v in s["times"]]
                axes[0].scatter([x] * len(t), t, s=10, color=f"C{j}",
                                label=f"{law}, {model}" if i == 0 else None)
                axes[1].scatter([x] * len(s["spreads"]), s["spreads"], s=10, color=f"C{j}")
        for ax, lab in zip(axes, ("time to rendezvous [s] (Fig. 2 slowed: / 10)",
                                  "spread at the surface [m]")):
            ax.set_xticks(range(len(cases)), [c.replace("_", "\n") for c in cases])
            ax.set_ylabel(lab)
        if any(s["times"] for s in combined.values()):
            axes[0].set_yscale("log")
            axes[0].legend(fontsize=8)
        fig.suptitle("The combined at-sea cases: each successful mission")
        fig.savefig(IMG / "robustness_combined.png", dpi=100)
        plt.close(fig)


# -- the tables ----------------------------------------------------------------------------------
def pct(s: dict) -> str:
    lo, hi = s["ci"]
    return f"{s['k']}/{s['n']} ({lo:.0%}-{hi:.0%})"


def why_text(s: dict) -> str:
    fails = {k: v for k, v in s["why"].items() if k != "success"}
    text = ", ".join(f"{v} {k}" for k, v in fails.items())
    if s["errors"]:
        text += f" [{'; '.join(s['errors'])}]"
    return text


def envelope(table: dict) -> str:
    if not any(s["n"] >= MIN_N for s in table.values()):
        return "-"
    good = [lv for lv, s in table.items() if s["n"] >= MIN_N and s["rate"] >= SUCCESS_RATE]
    if not good:
        return "none"
    levels = list(table)
    # contiguous around the baseline-most good levels
    text = f"{min(good):g} to {max(good):g}" if len(good) > 1 else f"{good[0]:g}"
    if sum(s["n"] >= MIN_N for s in table.values()) == 1:
        return f"{text} (only the baseline run)"
    bad_inside = [lv for lv in levels if min(good) < lv < max(good) and lv not in good]
    return text + (f" (not {', '.join(f'{b:g}' for b in bad_inside)})" if bad_inside else "")


def first_break(table: dict) -> str:
    if not any(s["n"] >= MIN_N for s in table.values()):
        return "-"
    bad = [(lv, s) for lv, s in table.items() if s["n"] >= MIN_N and s["rate"] < SUCCESS_RATE]
    if not bad:
        ran = sum(s["n"] >= MIN_N for s in table.values())
        return "only the baseline run" if ran == 1 else "nothing in the levels run"
    return "; ".join(f"{lv:g}: {why_text(s)}" for lv, s in bad)


def markdown(args, steps: dict, combined: dict, factors: dict) -> str:
    cmd = ("PYTHONPATH=. .venv/bin/python examples/robustness/study.py "
           f"--seeds {args.seeds} --combined-seeds {args.combined_seeds} "
           f"--workers {args.workers}")
    lines = [f"Generated by `{cmd}` (every sweep under `nice -n 10`); the sweep files are "
             "`examples/robustness/sweeps/*.toml`. A cell `k/n (lo-hi)` is k successes in n "
             "missions with the 95 % Wilson interval of the rate. Times are to rendezvous (true "
             "spread below 2 m); spreads at the surface.", ""]
    if any(steps.values()):
        lines += ["#### The step check", "",
                  f"The same seeded at-sea missions (paper's law; Fig. 2 with u_max = 10 m/s) at "
                  f"the study's step and at the example file's:", "",
                  "| mission | model | step | success | time to rendezvous (each) | spread at the "
                  "surface (each) |", "|---|---|---|---|---|---|"]
        for (mission, model), rows in steps.items():
            for step in sorted({_float(r["simulation.step"]) for r in rows}):
                mine = sorted((r for r in rows if _float(r["simulation.step"]) == step),
                              key=lambda r: r["id"])
                s = summarise(mine)
                t = ", ".join(f"{_float(r['t_rendezvous_s']):.0f}" if _float(
                    r["t_rendezvous_s"]) is not None else "-" for r in mine)
                sp = ", ".join(f"{_float(r['surface_spread_m']):.2f}" if _float(
                    r["surface_spread_m"]) is not None else "-" for r in mine)
                lines.append(f"| {mission} | {model} | {step:g} s | {s['k']}/{s['n']} | {t} | "
                             f"{sp} |")
        lines.append("")
    if combined:
        lines += ["#### The combined at-sea cases", "",
                  f"{args.combined_seeds} missions each: position fixes of 1 m every 10 s, depth "
                  "error 0.05 m, links with 2 s delay, a message every 4 s, 20 % loss, range "
                  "error 0.1 m.", "",
                  "| case | law | model | success (95 % interval) | why the others failed | "
                  "surfaced within 2 m | time to rendezvous, median (range) | spread at the "
                  "surface, median (max) |", "|---|---|---|---|---|---|---|---|"]
        for (law, model, case), s in combined.items():
            if not s["n"]:
                lines.append(f"| {case} | {law} | {model} | not run | | | | |")
                continue
            t = (f"{s['t_median_s']:.0f} s ({s['t_range_s'][0]:.0f}-{s['t_range_s'][1]:.0f})"
                 if s["t_median_s"] is not None else "-")
            sp = (f"{s['spread_median_m']:.2f} m ({s['spread_max_m']:.2f})"
                  if s["spread_median_m"] is not None else "-")
            lines.append(f"| {case} | {law} | {model} | {pct(s)} | {why_text(s) or '-'} | "
                         f"{s['tight']} | {t} | {sp} |")
        lines += ["", "Cases: " + "; ".join(f"`{c}`: {v[0]}" for c, v in COMBINED.items()) + ".",
                  ""]
    if factors:
        series = sorted({(law, model) for law, model, _ in factors},
                        key=lambda lm: (LAWS.index(lm[0]), MODELS.index(lm[1])))
        lines += ["#### Envelope: the levels run where a law succeeds in >= 95 %", "",
                  f"{args.seeds} missions per level (at the baseline the first {args.seeds} of "
                  "the combined case `fig2`), one factor at a time around the Fig. 2 at-sea "
                  "baseline. With 10 of 10 the Wilson interval's lower end is 72 %, with 20 of 20 "
                  "84 %: \"envelope\" means no failure seen in those missions.", "",
                  "| factor | " + " | ".join(f"{law}, {model}" for law, model in series) + " |",
                  "|---|" + "---|" * len(series)]
        for factor, (levels, label) in FACTORS.items():
            cells = []
            for law, model in series:
                if (law, factor) in NOT_READ:
                    cells.append("not read by the law")
                else:
                    t = factors.get((law, model, factor))
                    cells.append(envelope(t) if t else "-")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines += ["", "#### Outside it: what breaks first", "",
                  "| factor | " + " | ".join(f"{law}, {model}" for law, model in series) + " |",
                  "|---|" + "---|" * len(series)]
        for factor, (levels, label) in FACTORS.items():
            cells = []
            for law, model in series:
                t = factors.get((law, model, factor))
                cells.append("-" if (law, factor) in NOT_READ or not t else first_break(t))
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        for factor, (levels, label) in FACTORS.items():
            lines += ["", f"#### {label} (baseline {BASELINE[factor]:g})", "",
                      "| level | " + " | ".join(f"{law}, {model}" for law, model in series) + " |",
                      "|---|" + "---|" * len(series)]
            for lv in levels:
                cells = []
                for law, model in series:
                    t = factors.get((law, model, factor))
                    s = t.get(lv) if t else None
                    if (law, factor) in NOT_READ:
                        cells.append("not read")
                    elif not s or not s["n"]:
                        cells.append("-")
                    else:
                        extra = (f", {s['t_median_s']:.0f} s, {s['spread_median_m']:.2g} m"
                                 if s["t_median_s"] is not None else "")
                        fail = f"; {why_text(s)}" if why_text(s) else ""
                        cells.append(f"{pct(s)}{extra}{fail}")
                lines.append(f"| {lv:g} | " + " | ".join(cells) + " |")
    lines += ["", "![success against each factor](img/robustness_success.png)", "",
              "![time to rendezvous against each factor](img/robustness_time.png)", "",
              "![spread against each factor](img/robustness_spread.png)", "",
              "![the combined cases](img/robustness_combined.png)"]
    return "\n".join(lines)


def write_doc(text: str, begin: str = BEGIN, end: str = END) -> None:
    """Put ``text`` between the markers (appended at the end when the doc has none)."""
    doc = DOC.read_text() if DOC.exists() else "# Robustness study\n"
    if begin not in doc:
        doc = doc.rstrip("\n") + f"\n\n{begin}\n{end}\n"
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    DOC.write_text(f"{head}{begin}\n{text}\n{end}{tail}")


# -- the sea's disturbances: the mission options around the at-sea case ---------------------------
#: the sea part's own generated section of docs/robustness.md
SEA_BEGIN = "<!-- begin: examples/robustness/study.py disturbances -->"
SEA_END = "<!-- end: examples/robustness/study.py disturbances -->"
SEA_SWEEPS = SWEEPS / "disturbances"
PUMP_VOLUME = 1e-3  #: [m^3] the Fig. 2 engine's volume: only r = pump_rate u_max / volume matters
M2_PERIOD = 44714.0  #: [s] M2, for a shear that turns with the tide
#: shelf_float.toml's long-baseline array: two surface pingers 1.2 km apart (docs/sensing.md)
ARRAY = {"beacons": [[-500.0, -2.0], [700.0, -2.0]], "sound_speed": 1500.0,
         "sound_speed_error": 0.003, "timing_sigma": 1e-4, "max_range": 2000.0}
#: one shared half-duplex channel: 0.8 s packets and 0.2 s guards, so a 1 s slot (two 0.5 s steps)
#: and, with four drifters, the fixed links' 4 s message period; 0.2 s of sound is 300 m
TDMA = {"channel": "tdma", "packet_time": 0.8, "guard_time": 0.2, "sound_speed": 1500.0,
        "range_sigma": 0.1, "seed": 1}
#: Gilbert-Elliott loss of fig2_channel.toml: 20 % long-run loss in bursts of 2 (bad spells of 4)
BURSTY = {"p_good_bad": 0.0625, "p_bad_good": 0.25, "loss_good": 0.05, "loss_bad": 0.8}
#: the same bad state entered three and a half times as often: 40 % long-run loss
BURSTY_40 = {**BURSTY, "p_good_bad": 0.21875}
#: the sea's tide on the shelf (shelf_thermocline.toml): M2 0.1 m/s, S2 a third, a turning shear
SHELF_TIDE = {"m2_amplitude": 0.1, "s2_amplitude": 0.033, "shear": 5e-3,
              "shear_period": M2_PERIOD}
#: shelf_float.toml's measured fz and depth and its pressure-sensor surfacing test
FLOAT_SENSORS = {"sensors.depth_sigma": 0.1, "sensors.depth_bias": 0.1, "sensors.fz_sigma": 0.005,
                 "sensors.fz_bias": 0.002, "sensors.surface_depth": 0.5}


def pump(r: float, tau: float = 0.0, u_max: float = 10.0, volume: float = PUMP_VOLUME) -> dict:
    """A pumped engine whose set point moves at r [m/s^2] (pump_rate = r volume / u_max)."""
    return {"drifter.pump_rate": r * volume / u_max, "drifter.volume": volume,
            "drifter.pump_efficiency": 0.3, "drifter.tau": tau}


#: everything realistic on, on Fig. 2's wave: a current on the go side of every line (a 0.1 m/s
#: steady current, an M2 tide of 0.2 m/s and S2 of 0.07 m/s at 30 degrees to the wave, a shear of
#: 5e-3 1/s turning with M2), a pumped, lagged engine whose overshoots are ~1 m against the law's
#: 9.5 m depth swing (r = 20 m/s^2, tau = 0.5 s: the float's proportions, where a 10 m/s relay
#: through a float's 5 s lag would overshoot by 10 m: fig2_sea_slow_engine), the float's
#: measured fz and depth and its pressure-sensor surfacing, the array with a 2-minute outage, and
#: the shared channel with bursty loss and a 0.3 % range bias
FIG2_SEA = {"current": {"speed": 0.1, "m2_amplitude": 0.2, "m2_direction": 30.0,
                        "s2_amplitude": 0.07, "s2_direction": 30.0, "shear": 5e-3,
                        "shear_period": M2_PERIOD},
            **pump(20.0, tau=0.5, volume=2e-4), **FLOAT_SENSORS,
            "navigation": {**ARRAY, "outages": [[400.0, 520.0]]},
            "link": {**TDMA, **BURSTY, "sound_speed_error": 0.003}}
#: the same on shelf_float.toml (its float, sensors and array as the file has them) with the
#: shelf's tide and the shared channel
SHELF_SEA = {"current": dict(SHELF_TIDE), "link": {**TDMA, **BURSTY, "sound_speed_error": 0.003}}

#: set-up -> (label, builder, overrides): an override "section.key" sets one key, "section" a whole
#: table; every set-up is run for each law that the mission accepts (the refusals are reported)
SEA_SETUPS = {
    "at_sea": ("Fig. 2 at sea: fixes 1 m / 10 s, fixed links 2 s, 4 s, 20 %, range 0.1 m", "fig2", {}),
    "fig2_sea": ("Fig. 2, everything realistic on (current, pump, measured fz and depth, "
                 "array, shared bursty channel)", "fig2", FIG2_SEA),
    "fig2_sea_slow_engine": ("fig2_sea with a float's 5 s lag and r = 1 m/s^2 (overshoots 10 and "
                             "20 m)", "fig2", {**FIG2_SEA, **pump(1.0, tau=5.0)}),
    "fig2_sea_no_array": ("the same without a positioning array", "fig2",
                          {**FIG2_SEA, "navigation": {**ARRAY, "beacons": []}}),
    "shelf_float": ("shelf_float.toml as it is (its float, sensors, array; no current, "
                    "direct wiring)", "shelf", {}),
    "shelf_sea": ("shelf_float.toml with the shelf's tide and the shared bursty channel",
                  "shelf", SHELF_SEA),
    "shelf_sea_no_array": ("the same without a positioning array", "shelf",
                           {**SHELF_SEA, "navigation": {**ARRAY, "beacons": []}}),
    "shelf_sea_exact_fz": ("shelf_sea without an array, fz read exactly (only the relative law)",
                           "shelf", {**SHELF_SEA, "navigation": {**ARRAY, "beacons": []},
                                     "sensors.fz_sigma": 0.0, "sensors.fz_bias": 0.0}),
}
#: everything on but one disturbance: which of them the "everything on" outcome hangs on
LEAVE_ONE_OUT = {
    "current": ("its current", {"current": None}),
    "pump": ("its pump and lag", {"drifter.pump_rate": 0.0, "drifter.volume": 0.0,
                                  "drifter.pump_efficiency": 0.0, "drifter.tau": 0.0}),
    "sensors": ("its measured fz and depth (exact fz, 0.05 m depth noise, GPS surfacing)",
                {"sensors.depth_sigma": 0.05, "sensors.depth_bias": 0.0, "sensors.fz_sigma": 0.0,
                 "sensors.fz_bias": 0.0, "sensors.surface_depth": None}),
    "array": ("its array (drawn 1 m fixes instead)", {"navigation": None}),
    "channel": ("its shared channel (the fixed links of at_sea instead)",
                {"link": at_sea({})["link"]}),
}
for _name, (_what, _over) in LEAVE_ONE_OUT.items():
    SEA_SETUPS[f"fig2_sea_but_{_name}"] = (f"fig2_sea without {_what}", "fig2",
                                           {**FIG2_SEA, **_over})
#: the headline set-ups, in the order of the table
SEA_HEADLINE = ("at_sea", "fig2_sea", "fig2_sea_slow_engine", "fig2_sea_no_array", "shelf_float",
                "shelf_sea", "shelf_sea_no_array", "shelf_sea_exact_fz")
#: the set-ups run at --headline-seeds (the others at --sea-seeds: the shelf's missions are 7 h)
SEA_HEADLINE_20 = ("at_sea", "fig2_sea", "fig2_sea_slow_engine", "fig2_sea_no_array")
#: the order the sea part runs in
SEA_ORDER = ("at_sea", "fig2_sea_slow_engine", "fig2_sea", "factors", "fig2_sea_no_array",
             "shelf_sea", "fig2_sea_but_current", "fig2_sea_but_pump", "fig2_sea_but_sensors",
             "fig2_sea_but_array", "fig2_sea_but_channel", "pump_0_1_m_s_2", "shelf_sea_no_array",
             "shelf_float", "shelf_sea_exact_fz")
#: the laws a set-up is run for (all that the mission accepts unless named here): the relative
#: law meets with everything on, so only the paper's law is run with one disturbance left out
SEA_LAWS = {name: ("paper",) for name in SEA_SETUPS if name.startswith("fig2_sea_but_")}
#: the leave-one-out set-ups, tabled apart
SEA_LEAVE_ONE_OUT = tuple(n for n in SEA_SETUPS if n.startswith("fig2_sea_but_"))
#: factor -> (label, [(level, overrides)]): one at a time around "at_sea"; the at-sea case
#: (no override) is every factor's first level
SEA_FACTORS = {
    "current": ("steady current along x", [
        ("0.9 m/s", {"current.speed": 0.9}), ("1.0 m/s", {"current.speed": 1.0})]),
    "tide": ("tide (M2, S2; phase 0: at its peak at launch)", [
        ("M2 1.0 m/s along x", {"current.m2_amplitude": 1.0}),
        ("M2 1.0 m/s across (90 deg)", {"current.m2_amplitude": 1.0,
                                         "current.m2_direction": 90.0})]),
    "shear": ("linear shear, steady", [
        ("1e-2 1/s", {"current.shear": 1e-2}), ("2e-2 1/s", {"current.shear": 2e-2})]),
    "tau": ("engine lag tau", [
        ("0.5 s", {"drifter.tau": 0.5}), ("5 s", {"drifter.tau": 5.0}),
        ("60 s", {"drifter.tau": 60.0})]),
    "pump": ("pump rate r = pump_rate u_max / volume (no lag)", [
        ("20 m/s^2 (volume 0.2 L: pump_rate within its range)", pump(20.0, volume=2e-4)), ("1 m/s^2", pump(1.0)), ("0.1 m/s^2", pump(0.1))]),
    "fz_sigma": ("measured fz: noise per sample", [
        ("0.005 m/s", {"sensors.fz_sigma": 0.005}), ("0.05 m/s", {"sensors.fz_sigma": 0.05})]),
    "fz_bias": ("measured fz: bias", [
        ("0.01 m/s", {"sensors.fz_bias": 0.01}), ("0.1 m/s", {"sensors.fz_bias": 0.1})]),
    "depth": ("measured depth: bias, with the pressure-sensor surfacing test (0.5 m)", [
        ("+1 m", {"sensors.depth_bias": 1.0, "sensors.surface_depth": 0.5}),
        ("-1 m", {"sensors.depth_bias": -1.0, "sensors.surface_depth": 0.5})]),
    "navigation": ("acoustic positioning (position_sigma 1 m is the filter's R)", [
        ("two pingers (shelf_float's array)", {"navigation": dict(ARRAY)}),
        ("the far pinger out of range (max_range 600 m)",
         {"navigation": {**ARRAY, "max_range": 600.0}}),
        ("two pingers, a 300 s outage (300-600 s)",
         {"navigation": {**ARRAY, "outages": [[300.0, 600.0]]}}),
        ("no array", {"navigation": {**ARRAY, "beacons": []}})]),
    "channel": ("the shared channel (TDMA, 4 s frame, delay 0.8 s + range / c)", [
        ("TDMA, bursty 20 % loss", {"link": {**TDMA, **BURSTY}}),
        ("TDMA, bursty 40 % loss", {"link": {**TDMA, **BURSTY_40}})]),
}
#: missions validated, never run: which sea missions refuse the disturbances, and why (the
#: stratified missions with [sensors] run: examples/sea/*_sensing.toml, docs/sea.md)
SEA_REFUSED = {
    "nwshelf.toml, relative law": ("nwshelf", {"controller.law": "relative"}),
}


def apply(table: dict, overrides: dict) -> dict:
    """A copy of ``table`` with ``overrides`` ("section.key": value, or "section": a whole table)."""
    from orchestrator import mission as mission_mod

    table = copy.deepcopy(table)
    for key, value in overrides.items():
        section, _, name = key.partition(".")
        if value is None:  # None: leave the key (or the whole table) out
            (table.get(section, {}) if name else table).pop(name or section, None)
        elif name:
            mission_mod.apply_override(table, key, copy.deepcopy(value))
        else:
            table[key] = copy.deepcopy(value)
    return table


def shelf_table() -> dict:
    table = tomllib.loads((ROOT / "examples" / "sea" / "shelf_float.toml").read_text())
    table["name"] = "shelf_float_at_sea"
    return table


def setup_table(builder: str, overrides: dict) -> dict:
    return apply({"fig2": lambda: fig2_table("lagrangian"), "shelf": shelf_table}[builder](),
                 overrides)


def sea_cells() -> dict:
    """(setup, level) -> (label, table) for every mission set-up the sea part runs: the headline
    set-ups (level None) and each factor's levels (the at-sea case is each factor's first)."""
    cells = {(name, None): (label, setup_table(builder, over))
             for name, (label, builder, over) in SEA_SETUPS.items()}
    for factor, (_, levels) in SEA_FACTORS.items():
        for i, (label, over) in enumerate(levels):
            cells[(factor, i)] = (label, setup_table("fig2", over))
    return cells


def refusal(table: dict, law: str) -> str | None:
    """The one line with which the mission refuses this law (None: accepted)."""
    from orchestrator import mission as mission_mod

    try:
        mission_mod.from_table(apply(table, {"controller.law": law}))
    except mission_mod.MissionError as exc:
        return str(exc)
    return None


def verdicts(table: dict) -> list[str]:
    """The go/no-go lines for this mission: the current's (`drifters gains`, docs/currents.md)
    and the engine's (docs/sea.md): the pump must move the set point faster than the wave's
    vertical acceleration (r > alpha k omega), and the lag must leave the depth law sliding
    (C > (pi/H) tau alpha k omega)."""
    from fmus.model import current_limits, currents
    from orchestrator import mission as mission_mod

    try:  # the lines are the same for both laws
        m = mission_mod.from_table(apply(table, {"controller.law": "relative"}))
    except mission_mod.MissionError:
        return []  # refused: no lines to draw
    w, c = m.wave, m.controller
    out = []
    if m.current is not None:
        v = current_limits.verdict(currents.Current.from_parameters(w.H, m.current.along_x()),
                                   w.alpha, w.k, w.omega, c.A, m.plan.estimate, m.plan.z1,
                                   m.plan.z2)
        f, s = v["surfing"], v["shear"]
        out.append(f"surfing {'go' if f['go'] else 'NO-GO'} (abs(1 - U/c) >= "
                   f"{f['closest_to_c']:.2g} against {f['band']:.2g})")
        if s["max_shear_1_s"] > 0:
            out.append(f"shear {'go' if s['go'] else 'NO-GO'} (R = {s['R']:.2g} against "
                       f"{s['line']:.2g})")
    accel = w.alpha * w.k * w.omega
    table_d = table.get("drifter", {})
    # the depth law's relay flips the speed through the water between +U and -U (docs/sea.md)
    relay = min(c.M, table_d.get("u_max", math.inf), w.H * c.C / math.pi)
    swing = w.H / math.pi * c.A  # the law's depth swing, (H/pi) A
    if table_d.get("pump_rate"):
        r = table_d["pump_rate"] * table_d["u_max"] / table_d["volume"]
        out.append(f"pump {'go' if r > accel else 'NO-GO'} (r = {r:.2g} against alpha k omega = "
                   f"{accel:.2g} m/s^2; overshoot U^2/(2r) = {relay ** 2 / (2 * r):.2g} m, the "
                   f"depth swing (H/pi) A = {swing:.2g} m)")
    if table_d.get("tau"):
        need = math.pi / w.H * table_d["tau"] * accel
        out.append(f"lag {'go' if c.C > need else 'NO-GO'} (C = {c.C:g} against (pi/H) tau "
                   f"alpha k omega = {need:.2g} 1/s; overshoot (1 - ln 2) U tau = "
                   f"{(1 - math.log(2)) * relay * table_d['tau']:.2g} m)")
    return out


def sea_sweep(stem: str, table: dict, laws: list[str], seeds: int, what: str) -> Path:
    """One sweep file holding its base mission inline: the laws the mission accepts, ``seeds``
    draws each (the same draws as every other sweep of the study)."""
    SEA_SWEEPS.mkdir(parents=True, exist_ok=True)
    base = apply(table, {"controller.law": laws[0]})  # the base is validated as it stands
    text = toml_text(base, top=True)
    # the mission's tables under [base]: [wave] -> [base.wave], [[drifters]] -> [[base.drifters]]
    text = re.sub(r"^\[(\[?)([a-z_]+)\]", lambda mt: f"[{mt.group(1)}base.{mt.group(2)}]", text,
                  flags=re.M)
    head, _, rest = text.partition("\n\n")
    lines = [f"# generated by examples/robustness/study.py: {what}",
             '[base]'] + head.splitlines() + ["", rest.rstrip(), "", "[grid]",
                                              f'"controller.law" = {toml_text(laws)}', "",
                                              *random_lines(seeds)]
    path = SEA_SWEEPS / f"{stem}.toml"
    path.write_text("\n".join(lines))
    return path


def cell_stem(name: str, level) -> str:
    """A set-up's sweep file stem: its name, or the factor's with its level's label."""
    if level is None:
        return name
    label = SEA_FACTORS[name][1][level][0].split(" (")[0]
    label = {"+": "plus ", "-": "minus "}.get(label[0], label[0]) + label[1:]
    return f"{name}_{re.sub(r'[^a-z0-9]+', '_', label.lower()).strip('_')}"


def part_sea(args, dry) -> dict:
    """The sea's disturbances: each set-up's sweep (both laws where accepted), run or read."""
    out = {}
    cells = sea_cells()
    wanted = [c for c in cells if args.sea is None or c[0] in args.sea]
    if not dry:  # in the order of SEA_ORDER (the budget may stop the run before the end)
        wanted.sort(key=lambda c: SEA_ORDER.index(
            cell_stem(*c) if cell_stem(*c) in SEA_ORDER else "factors" if c[1] is not None
            else c[0]))
    for cell in wanted:
        label, table = cells[cell]
        refused = {law: refusal(table, law) for law in LAWS}
        laws = [law for law in SEA_LAWS.get(cell[0], LAWS) if refused[law] is None]
        seeds = args.headline_seeds if cell[0] in SEA_HEADLINE_20 else args.sea_seeds
        path = None
        rows = []
        if laws:
            path = sea_sweep(cell_stem(*cell), table, laws, seeds,
                             f"{cell[0]}: {label}")
            rows = run_sweep(path, args.out, args.workers, dry)
            stamp = args.out / path.stem / "commit.txt"
            if not dry and rows:
                stamp.write_text(git_commit() + "\n")
        commit = stamp.read_text().strip() if laws and stamp.exists() else None
        out[cell] = {"label": label, "commit": commit, "refused": refused, "verdicts": verdicts(table),
                     "laws": {law: [r for r in rows if r.get("controller.law") == law]
                              for law in laws}}
        for law in laws if not dry else ():
            show(f"sea {cell_stem(*cell)} {law}", sea_summary(out[cell]["laws"][law]))
    return out


def sea_summary(rows: list[dict]) -> dict:
    """summarise(), with the mission time (all surfaced) and the fleet's pump energy."""
    import numpy as np

    s = summarise(rows)
    ok = [r for r in rows if outcome(r) == "success"]
    t_end = [t for t in (_float(r.get("t_surfaced_s")) for r in ok) if t is not None]
    energy = [e for e in (_float(r.get("pump_energy_J")) for r in rows) if e is not None]
    s.update(t_surface_median_s=float(np.median(t_end)) if t_end else None,
             t_surface_range_s=(min(t_end), max(t_end)) if t_end else None,
             energy_median_J=float(np.median(energy)) if energy else None,
             energy_range_J=(min(energy), max(energy)) if energy else None)
    return s


def _joules(e: float, unit: float | None = None) -> tuple[str, float]:
    """Energy in kJ, or MJ from 1 MJ on: (unit name, scale)."""
    return ("MJ", 1e6) if (unit or e) >= 1e6 else ("kJ", 1e3)


def _sig3(x: float) -> str:
    """Three significant digits, never an exponent (1520 -> 1520, 0.98765 -> 0.988)."""
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def _energy(s: dict) -> str:
    if s["energy_median_J"] is None:
        return "-"
    lo, hi = s["energy_range_J"]
    unit, scale = _joules(s["energy_median_J"])
    return (f"{_sig3(s['energy_median_J'] / scale)} {unit} ({_sig3(lo / scale)}-"
            f"{_sig3(hi / scale)})")


def _cell(s: dict, brief: bool = False) -> str:
    if not s["n"]:
        return "not run"
    text = pct(s)
    if s["t_surface_median_s"] is not None:
        text += f", {s['t_surface_median_s']:.0f} s"
    if s["spread_median_m"] is not None:
        text += f", {s['spread_median_m']:.2g} m"
    if s["energy_median_J"] is not None:
        unit, scale = _joules(s["energy_median_J"])
        text += f", {_sig3(s['energy_median_J'] / scale)} {unit}"
    fails = why_text(s)
    return text + (f"; {fails}" if fails else "")


def _refused_text(msg: str) -> str:
    return "refused: " + msg.split(";")[0].replace("|", "/")


def _setup_rows(sea: dict, names) -> list[str]:
    """One row per set-up and law: success, failures, times, spread, energy (or the refusal)."""
    lines = []
    for name in names:
        v = sea.get((name, None))
        if v is None:
            continue
        for law in LAWS:
            if v["refused"][law]:
                lines.append(f"| {name} | {law} | {_refused_text(v['refused'][law])} "
                             "| | | | | |")
                continue
            if law not in v["laws"]:  # not among the set-up's laws (SEA_LAWS)
                continue
            s = sea_summary(v["laws"][law])
            if not s["n"]:
                lines.append(f"| {name} | {law} | not run | | | | | |")
                continue
            met = f"{s['t_median_s']:.0f} s" if s["t_median_s"] is not None else "-"
            ts = (f"{s['t_surface_median_s']:.0f} s ({s['t_surface_range_s'][0]:.0f}-"
                  f"{s['t_surface_range_s'][1]:.0f})" if s["t_surface_median_s"] is not None
                  else "-")
            sp = (f"{s['spread_median_m']:.2f} m ({s['spread_max_m']:.2f})"
                  if s["spread_median_m"] is not None else "-")
            lines.append(f"| {name} | {law} | {pct(s)} | {why_text(s) or '-'} | {met} | {ts} | "
                         f"{sp} | {_energy(s)} |")
    return lines


def sea_markdown(args, sea: dict) -> str:
    commit = ", ".join(sorted({v["commit"] for v in sea.values() if v["commit"]})) or "-"
    n_head = {len(v["laws"][law]) for (name, lv), v in sea.items() if lv is None
              for law in v["laws"] if v["laws"][law]}
    n_fac = {len(v["laws"][law]) for (name, lv), v in sea.items() if lv is not None
             for law in v["laws"] if v["laws"][law]}
    cmd = ("PYTHONPATH=. .venv/bin/python examples/robustness/study.py --parts sea "
           f"--headline-seeds {args.headline_seeds} --sea-seeds {args.sea_seeds} "
           f"--workers {args.workers}")
    lines = [f"Generated by `{cmd}` from the results on disk (the simulation's code, fmus/ and "
             f"orchestrator/, of commit {commit}); the "
             "sweep files are `examples/robustness/sweeps/disturbances/*.toml` (each holds its "
             "mission). A cell `k/n (lo-hi)` is k successes in n missions with the 95 % Wilson "
             "interval; then, of the successes, the median time at which the whole fleet had "
             "surfaced and the median spread at the surface; the fleet's median pump energy "
             "(of every mission: a failed one pumps too); then why the others failed. Missions per set-up and law: "
             f"{', '.join(map(str, sorted(n_head))) or '-'} (headline), "
             f"{', '.join(map(str, sorted(n_fac))) or '-'} (per factor level).", "",
             "### The headline set-ups", "",
             "| set-up | law | success (95 % interval) | why the others failed | met (median) "
             "| mission time: all surfaced, median (range) | spread at the surface, median (max) "
             "| pump energy, fleet, median (range) |", "|---|---|---|---|---|---|---|---|"]
    lines += _setup_rows(sea, SEA_HEADLINE)
    lines += ["", "Set-ups: " + "; ".join(f"`{n}`: {SEA_SETUPS[n][0]}" for n in SEA_HEADLINE)
              + ".", ""]
    verdict_rows = [(n, sea[(n, None)]["verdicts"]) for n in SEA_HEADLINE
                    if (n, None) in sea and sea[(n, None)]["verdicts"]]
    if verdict_rows:
        lines += ["Their go/no-go lines:", ""] + [f"- `{n}`: {'; '.join(v)}."
                                                   for n, v in verdict_rows] + [""]
    if any((n, None) in sea for n in SEA_LEAVE_ONE_OUT):
        lines += ["### Everything on but one", "",
                  "`fig2_sea` with one of its disturbances taken out, the rest as in `fig2_sea` "
                  "(without the array: drawn 1 m fixes; without the measured fz and depth: exact "
                  "fz, 0.05 m depth noise and the GPS surfacing test; without the shared channel: "
                  "the fixed links of `at_sea`); the paper's law only:", "",
                  "| set-up | law | success (95 % interval) | why the others failed | met "
                  "(median) | mission time: all surfaced, median (range) | spread at the surface, "
                  "median (max) | pump energy, fleet, median (range) |",
                  "|---|---|---|---|---|---|---|---|"]
        lines += _setup_rows(sea, SEA_LEAVE_ONE_OUT) + [""]
    lines += ["### One disturbance at a time around `at_sea`", "",
              "Each factor's first row is `at_sea` itself (its first missions: the same draws).",
              ""]
    base = sea.get(("at_sea", None))
    for factor, (flabel, levels) in SEA_FACTORS.items():
        lines += [f"#### {flabel}", "", "| level | go/no-go | paper | relative |",
                  "|---|---|---|---|"]
        rows = [("none (`at_sea`)", base)] + [(lv[0], sea.get((factor, i)))
                                             for i, lv in enumerate(levels)]
        for label, v in rows:
            if v is None:
                continue
            cells = []
            for law in LAWS:
                if v["refused"][law]:
                    cells.append(_refused_text(v["refused"][law]))
                    continue
                got = v["laws"].get(law, [])
                if v is base:
                    got = sorted(got, key=lambda r: r["id"])[:args.sea_seeds]
                cells.append(_cell(sea_summary(got)))
            verdict = "; ".join(v["verdicts"]) or "-"
            lines.append(f"| {label} | {verdict} | {cells[0]} | {cells[1]} |")
        lines.append("")
    lines += ["### Refused before the run", "",
              "| mission | the one line it is refused with |", "|---|---|"]
    for label, msg in sea_refusals().items():
        lines.append(f"| {label} | {msg.replace('|', '/')} |")
    return "\n".join(lines)


def sea_refusals() -> dict:
    """The refusals of SEA_REFUSED and of every set-up of the sea part, one line each."""
    out = {}
    for label, (stem, over) in SEA_REFUSED.items():
        table = tomllib.loads((ROOT / "examples" / "sea" / f"{stem}.toml").read_text())
        law = over.get("controller.law", table.get("controller", {}).get("law", "paper"))
        msg = refusal(apply(table, {k: v for k, v in over.items() if k != "controller.law"}), law)
        if msg is None:  # a refusal table lists refusals only
            raise SystemExit(f"study.py: SEA_REFUSED's {label!r} is accepted now: run it or "
                             f"drop it")
        out[label] = msg
    for (name, level), (label, table) in sea_cells().items():
        for law in LAWS:
            msg = refusal(table, law)
            if msg:
                where = name if level is None else f"{name}: {label}"
                out[f"{where}, {law} law"] = msg
    return out


def git_commit() -> str:
    """The last commit that changed the simulation's code (fmus/, orchestrator/): what the
    numbers come from (a commit of the study or the docs alone changes none of them)."""
    try:
        head = subprocess.run(["git", "log", "-1", "--format=%h", "--", "fmus", "orchestrator"],
                              cwd=ROOT, text=True, capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "fmus", "orchestrator"],
                               cwd=ROOT, text=True, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" with uncommitted changes" if dirty.strip() else "")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10, help="missions per factor level")
    p.add_argument("--combined-seeds", type=int, default=20, help="missions per combined case")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--parts", nargs="*", default=["sea"],
                   choices=["steps", "combined", "factors", "sea"])
    p.add_argument("--only", choices=list(FACTORS), nargs="*")
    p.add_argument("--cases", choices=list(COMBINED), nargs="*", default=list(COMBINED))
    p.add_argument("--laws", nargs="*", default=list(LAWS))
    p.add_argument("--models", nargs="*", default=list(MODELS))
    p.add_argument("--sea", nargs="*", choices=[*SEA_SETUPS, *SEA_FACTORS],
                   help="the sea part: only these set-ups and factors")
    p.add_argument("--headline-seeds", type=int, default=20,
                   help="the sea part: missions per headline set-up and law")
    p.add_argument("--sea-seeds", type=int, default=10,
                   help="the sea part: missions per factor level and law")
    p.add_argument("--out", type=Path, default=ROOT / "results" / "robustness")
    p.add_argument("--no-run", action="store_true", help="only read the results on disk")
    p.add_argument("--no-doc", action="store_true", help="do not rewrite docs/robustness.md")
    p.add_argument("--nice", type=int, default=10, help="run the sweeps under nice -n N")
    args = p.parse_args(argv)
    NICE["n"] = args.nice
    started = time.time()
    parts = {"steps": part_steps, "combined": part_combined, "factors": part_factors,
             "sea": part_sea}
    for name in args.parts if not args.no_run else ():
        parts[name](args, dry=False)
    print(f"CPU of the sweeps run now: {CPU['s']:.0f} s ({CPU['s'] / 60:.1f} min), wall "
          f"{time.time() - started:.0f} s", flush=True)
    # the doc and the figures: everything on disk, every law and model, whatever ran now
    args.laws, args.models, args.only, args.cases = list(LAWS), list(MODELS), None, list(COMBINED)
    args.sea = None
    sea = part_sea(args, dry=True)
    if not args.no_doc:
        write_doc(sea_markdown(args, sea), SEA_BEGIN, SEA_END)
    steps, combined, factors = (parts[name](args, dry=True)
                                for name in ("steps", "combined", "factors"))
    # the first study's section is rewritten only from its own results (kept where they ran)
    if any(steps.values()) or any(s["n"] for s in combined.values()) or any(
            s["n"] for t in factors.values() for s in t.values()):
        plots(factors, combined)
        if not args.no_doc:
            write_doc(markdown(args, steps, combined, factors), BEGIN, END)
    return 0


if __name__ == "__main__":
    sys.exit(main())
