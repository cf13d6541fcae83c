"""The robustness study of docs/robustness.md (issue 12.6), regenerated with `drifters sweep`.

    PYTHONPATH=. python examples/robustness/study.py [--seeds 10] [--workers 2] [--only FACTOR]
        [--laws paper relative] [--models lagrangian drag] [--out results/robustness]

One factor at a time around an "at sea" baseline (position fixes of 1 m every 10 s, range error
0.1 m, acoustic links with 2 s delay, a message every 4 s, 20 % loss, Fig. 2's vehicle and
wave: u_max = M = 10 m/s, as the paper's gains assume), for each rendezvous law and each drifter model: every level
of the factor is a grid point of one sweep file, each run with ``--seeds`` random draws of the
wave's phase and of the sensors' and links' seeds.  The sweep files are written next to this
script (``sweeps/``: each can be re-run alone with `drifters sweep`), the results go to
``--out`` (a re-run skips the missions already done), the figures to docs/img/robustness_*.png
and the tables into docs/robustness.md between its generated markers.

Success, per mission: the drifters met (spread below ``simulation.tolerance`` = 2 m, their
position knowledge being ~1 m) and then all surfaced within SURFACE_SPREAD_M of each other.
"""
from __future__ import annotations

import argparse
import csv
import math
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
DOC = ROOT / "docs" / "robustness.md"
IMG = ROOT / "docs" / "img"
BEGIN, END = "<!-- begin: examples/robustness/study.py -->", "<!-- end: examples/robustness/study.py -->"

SURFACE_SPREAD_M = 5.0  #: "surfaced together": a recovery boat's reach
SUCCESS_RATE = 0.95  #: the envelope: levels where a law succeeds in at least this share

#: the baseline's values of every factor (what "at sea" means here)
BASELINE = {
    "sensors.position_sigma": 1.0, "link.range_sigma": 0.1, "link.delay": 2.0,
    "link.loss": 0.2, "drifter.u_max": 10.0, "wave.alpha": 10.0,
}
#: factor -> (levels, label with unit); the baseline's value is among the levels
FACTORS = {
    "sensors.position_sigma": ([0.0, 0.5, 1.0, 2.0, 5.0, 10.0], "position fix error [m]"),
    "link.range_sigma": ([0.0, 0.1, 0.5, 1.0, 3.0], "range error [m]"),
    "link.delay": ([0.0, 2.0, 5.0, 10.0, 20.0], "link delay [s]"),
    "link.loss": ([0.0, 0.2, 0.4, 0.6, 0.8], "message loss [1]"),
    "drifter.u_max": ([0.3, 1.0, 2.0, 5.0, 10.0], "largest vertical speed u_max [m/s]"),
    "wave.alpha": ([2.5, 5.0, 10.0, 20.0], "wave alpha (amplitude) [m2/s]"),
}
LAWS = ("paper", "relative")
MODELS = ("lagrangian", "drag")


def base_table(model: str) -> dict:
    """Fig. 2's rendezvous set-up at sea: sensors, links, surfacing; the drag model with
    Fig. 3's drag and gains that satisfy Theorem 6.4 there (as tests/test_full_mission.py)."""
    table = tomllib.loads((ROOT / "examples" / "fig2_rendezvous.toml").read_text())
    table["name"] = f"at_sea_{model}"
    table["mission"].update(estimate=False, surface=True, dwell_time=60.0)
    table["simulation"].update(stop_time=3000.0, tolerance=2.0)
    table["sensors"] = {"position_sigma": BASELINE["sensors.position_sigma"],
                        "position_period": 10.0, "depth_sigma": 0.05, "seed": 1}
    table["link"] = {"delay": BASELINE["link.delay"], "period": 4.0,
                     "loss": BASELINE["link.loss"], "range_sigma": BASELINE["link.range_sigma"],
                     "seed": 1}
    table["drifter"]["u_max"] = BASELINE["drifter.u_max"]
    if model == "drag":
        table["drifter"].update(model="drag", cd_over_m=4.0)
        table["controller"].update(A=0.15, C=0.2)
    return table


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


def sweep_file(model: str, law: str, factor: str, seeds: int) -> Path:
    """One factor's levels for one law and model, with ``seeds`` draws per level."""
    folder = HERE / "sweeps"
    folder.mkdir(exist_ok=True)
    base = folder / f"base_{model}.toml"
    base.write_text("# generated by examples/robustness/study.py\n" + toml_text(base_table(model),
                                                                                top=True))
    levels = FACTORS[factor][0]
    text = (f"# generated by examples/robustness/study.py: {factor} for law {law!r}, {model}\n"
            f'base = "{base.name}"\n\n[grid]\n"controller.law" = ["{law}"]\n'
            f'"{factor}" = {toml_text(levels)}\n\n[random]\ncount = {seeds}\nseed = 1\n'
            '"wave.phi" = {uniform = [0.0, 6.283185307179586]}\n'
            '"sensors.seed" = {integers = [0, 1000000]}\n'
            '"link.seed" = {integers = [0, 1000000]}\n')
    path = folder / f"{model}_{law}_{factor.replace('.', '_')}.toml"
    path.write_text(text)
    return path


def run_sweep(path: Path, out: Path, workers: int) -> list[dict]:
    cmd = [str(Path(sys.executable).parent / "drifters"), "sweep", str(path), "--out", str(out),
           "--workers", str(workers), "--no-plots", "--allow-long", "-q"]
    subprocess.run(cmd, check=False, cwd=ROOT)
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def _float(text: str):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def success(row: dict) -> bool:
    spread = _float(row.get("surface_spread_m"))
    return (row.get("converged") == "True" and row.get("surfaced") == "True"
            and spread is not None and spread < SURFACE_SPREAD_M)


def summarise(rows: list[dict], factor: str) -> list[dict]:
    """Per level: missions, success rate, median time to rendezvous and final spread."""
    import numpy as np

    out = []
    for level in FACTORS[factor][0]:
        mine = [r for r in rows if _float(r.get(factor)) == level]
        ok = [r for r in mine if success(r)]
        times = [_float(r["t_rendezvous_s"]) for r in ok if _float(r["t_rendezvous_s"]) is not None]
        spreads = [_float(r["surface_spread_m"]) for r in ok]
        errors = sorted({r["error"].split(":")[0] for r in mine if r.get("error")})
        out.append({"level": level, "n": len(mine), "rate": len(ok) / len(mine) if mine else None,
                    "t_median_s": float(np.median(times)) if times else None,
                    "spread_median_m": float(np.median(spreads)) if spreads else None,
                    "errors": errors})
    return out


def envelope(table: list[dict]) -> str:
    good = [row["level"] for row in table if row["rate"] is not None and row["rate"] >= SUCCESS_RATE]
    if not good:
        return "none"
    return f"{min(good):g} to {max(good):g}" if len(good) > 1 else f"{good[0]:g}"


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = list(FACTORS)
    fig, axes = plt.subplots(2, math.ceil(len(factors) / 2), figsize=(13, 7), constrained_layout=True)
    for ax, factor in zip(axes.flat, factors):
        for (model, law), by_factor in results.items():
            table = by_factor.get(factor)
            if not table:
                continue
            xs = [r["level"] for r in table]
            ys = [r["rate"] for r in table]
            ax.plot(xs, ys, marker="o", label=f"{law}, {model}")
        ax.axhline(SUCCESS_RATE, color="0.6", lw=0.8, ls="--")
        ax.axvline(BASELINE[factor], color="0.8", lw=3, zorder=0)
        ax.set_xlabel(FACTORS[factor][1])
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.05, 1.05)
        if factor == "drifter.u_max":
            ax.set_xscale("log")
        elif factor == "sensors.position_sigma":
            ax.set_xscale("symlog", linthresh=0.5)
            ax.set_xlim(left=0.0)
        if not any(by.get(factor) for by in results.values()):
            ax.text(0.5, 0.5, "not run yet", transform=ax.transAxes, ha="center", color="0.5")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4)
    fig.suptitle("Success (met, then surfaced within 5 m) against one factor at a time; grey bar: "
                 "the at-sea baseline")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(results: dict, seeds: int) -> str:
    lines = [f"Generated by `examples/robustness/study.py --seeds {seeds}`; each cell is the "
             f"success rate over {seeds} missions (random wave phase, sensor and link seeds), "
             f"then the median time to rendezvous and surface spread of the successful ones.", ""]
    lines += ["### Envelope (levels with success >= 95 %)", "",
              "| factor | " + " | ".join(f"{law}, {model}" for model, law in results) + " |",
              "|---|" + "---|" * len(results)]
    for factor in FACTORS:
        cells = [envelope(by[factor]) if factor in by else "-" for by in results.values()]
        lines.append(f"| {FACTORS[factor][1]} | " + " | ".join(cells) + " |")
    for factor, (levels, label) in FACTORS.items():
        lines += ["", f"### {label} (baseline {BASELINE[factor]:g})", "",
                  "| level | " + " | ".join(f"{law}, {model}" for model, law in results) + " |",
                  "|---|" + "---|" * len(results)]
        for i, level in enumerate(levels):
            cells = []
            for by in results.values():
                if factor not in by:
                    cells.append("-")
                    continue
                r = by[factor][i]
                if r["rate"] is None:
                    cells.append("-")
                    continue
                extra = (f", {r['t_median_s']:.0f} s, {r['spread_median_m']:.2g} m"
                         if r["t_median_s"] is not None else "")
                fail = f" ({'; '.join(r['errors'])[:60]})" if r["errors"] else ""
                cells.append(f"{r['rate']:.0%}{extra}{fail}")
            lines.append(f"| {level:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_doc(text: str) -> None:
    doc = DOC.read_text() if DOC.exists() else f"# Robustness study\n\n{BEGIN}\n{END}\n"
    if BEGIN not in doc:
        doc += f"\n{BEGIN}\n{END}\n"
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOC.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--only", choices=list(FACTORS), nargs="*")
    p.add_argument("--laws", nargs="*", default=list(LAWS))
    p.add_argument("--models", nargs="*", default=list(MODELS))
    p.add_argument("--out", type=Path, default=ROOT / "results" / "robustness")
    p.add_argument("--no-doc", action="store_true", help="do not rewrite docs/robustness.md")
    args = p.parse_args(argv)
    results: dict = {}
    for model in args.models:
        for law in args.laws:
            by_factor = results.setdefault((model, law), {})
            for factor in args.only or FACTORS:
                path = sweep_file(model, law, factor, args.seeds)
                rows = run_sweep(path, args.out / path.stem, args.workers)
                by_factor[factor] = summarise(rows, factor)
                print(f"{model} {law} {factor}: " + ", ".join(
                    f"{r['level']:g}: {r['rate']:.0%}" for r in by_factor[factor]
                    if r["rate"] is not None), flush=True)
    IMG.mkdir(exist_ok=True)
    plot(results, IMG / "robustness_success.png")
    if not args.no_doc:
        write_doc(markdown(results, args.seeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
