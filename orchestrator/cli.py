"""The `drifters` command line: argument parsing and messages only, no logic."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import build as fmu_build
from .mission import MissionError
from . import mission as mission_mod

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    for line in str(message).splitlines() or [""]:
        print(f"drifters: error: {line}", file=sys.stderr)
    return code


def _load(args) -> mission_mod.Mission:
    return mission_mod.load(args.mission, args.set or [])


def _gain_report(mission) -> dict:
    from . import physics

    w, c, d = mission.wave, mission.controller, mission.drifter
    a_max, c_min = physics.gain_limits(d.model_id, c.M, c.epsilon, c.A, w.alpha, w.k, w.omega,
                                       w.H, d.cd_over_m)
    theorem = "6.4" if d.model == "drag" else "5.4"
    return {"theorem": theorem, "A": c.A, "C": c.C, "M": c.M, "epsilon": c.epsilon,
            "A_max": a_max, "C_min": c_min, "satisfied": bool(c.A <= a_max and c.C >= c_min)}


def _write_outputs(results, out: Path, extra: dict | None = None, animate: bool = False) -> dict:
    from .observers import plots, writers

    out.mkdir(parents=True, exist_ok=True)
    summary = results.summary()
    if extra:
        summary.update(extra)
    writers.write_csv(results, out / "trajectories.csv")
    writers.write_summary(summary, out / "summary.json")
    if results.rows:
        plots.all_plots(results, out)
        if animate:
            from .observers.animation import animate as write_gif

            write_gif(results, out / "mission.gif")
    return summary


def _report(summary: dict, out: Path) -> None:
    mp = summary["meeting_point"]
    tr = summary["t_rendezvous_s"]
    print(f"{summary['mission']} ({summary['source']}): spread {summary['spread_m']:.3g} m, "
          f"rendezvous {'at t = %g s' % tr if tr is not None else 'not reached'}, "
          f"meeting point ({mp['x']:.3f}, {mp['z']:.3f}) m -> {out}")
    ends = {k: v for k, v in summary.get("phase_end_s", {}).items() if v is not None}
    if ends:
        print("  phases ended at: " + ", ".join(f"{k} {v:g} s" for k, v in ends.items()))
    estimates = [e for e in summary.get("estimates", []) if e]
    if estimates and "estimate" in ends:
        worst = max(max(e["alpha_rel_error"], e["k_rel_error"], e["omega_rel_error"])
                    for e in estimates)
        phi = max(e["phi_error_rad"] for e in estimates)
        print(f"  estimates: worst relative error {worst:.2e}, phi error {phi:.2e} rad")
    if summary.get("surfaced"):
        print(f"  surfaced together at t = {summary['t_surfaced_s']:g} s, spread "
              f"{summary['surface_spread_m']:.3g} m")


def cmd_run(args) -> int:
    from . import cosim
    from .observers.progress import progress_bar

    mission = _load(args)
    gains = _gain_report(mission)
    if not gains["satisfied"]:
        print(f"drifters: warning: gains do not satisfy Theorem {gains['theorem']} "
              f"(A = {gains['A']:g} <= A_max = {gains['A_max']:.4g}, C = {gains['C']:g} >= "
              f"C_min = {gains['C_min']:.4g} needed); running anyway", file=sys.stderr)
    fmus = fmu_build.ensure_built(Path(args.fmu_dir)) if args.fmu_dir else None
    with progress_bar(mission.simulation.n_steps, mission.name) as update:
        results = cosim.simulate(mission, fmus, progress=update)
    summary = _write_outputs(results, Path(args.out), {"gains": gains}, animate=args.animate)
    if results.error:
        return _fail(f"run stopped: {results.error}; {results.rows} records kept in {args.out}",
                     EXIT_RUN_FAILED)
    _report(summary, Path(args.out))
    return 0


def cmd_reference(args) -> int:
    from . import reference
    from .observers.progress import progress_bar

    mission = _load(args)
    with progress_bar(mission.simulation.n_steps, f"{mission.name} (reference)") as update:
        results = reference.simulate(mission, progress=update)
    summary = _write_outputs(results, Path(args.out), animate=args.animate)
    if results.error:
        return _fail(f"run stopped: {results.error}; {results.rows} records kept in {args.out}",
                     EXIT_RUN_FAILED)
    _report(summary, Path(args.out))
    return 0


def cmd_build(args) -> int:
    for path in fmu_build.build(Path(args.dest)):
        print(path)
    return 0


def cmd_export(args) -> int:
    from . import ssp

    mission = _load(args)
    fmus = fmu_build.ensure_built(Path(args.fmu_dir) if args.fmu_dir else fmu_build.DEFAULT_DIR)
    archive = ssp.export(mission, Path(args.dir), fmus)
    errors = ssp.validate(ssp.read_ssd(archive))
    if errors:  # our bug, not the user's input
        return _fail(f"{archive}: SystemStructure.ssd does not validate: {errors[0]}",
                     EXIT_RUN_FAILED)
    sim = mission.simulation
    print(f"{mission.name}: {archive} (SSP 1.0, {len(mission.drifters)} drifters, "
          f"{3 * len(mission.drifters)} components; run it at step {sim.step:g} s to "
          f"{sim.n_steps * sim.step:g} s, parameter set '{ssp.PARAMETER_SET}'; docs/ssp.md)")
    return 0


def cmd_gains(args) -> int:
    report = _gain_report(_load(args))
    if args.json:
        print(json.dumps({k: report[k] for k in ("A_max", "C_min", "satisfied")}))
    else:
        print(f"Theorem {report['theorem']} with M = {report['M']:g} m/s, epsilon = "
              f"{report['epsilon']:g}: A_max = {report['A_max']:.6g}, C_min(A = {report['A']:g}) = "
              f"{report['C_min']:.6g}; mission gains A = {report['A']:g}, C = {report['C']:g}: "
              f"{'satisfied' if report['satisfied'] else 'NOT satisfied'}")
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drifters", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    def mission_args(sp):
        sp.add_argument("mission", help="mission file (TOML)")
        sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                        help="override a mission value (repeatable)")

    sp = sub.add_parser("run", help="co-simulate a mission on the FMUs")
    mission_args(sp)
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if needed)")
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("reference", help="integrate the mission monolithically (no FMI)")
    mission_args(sp)
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.set_defaults(func=cmd_reference)

    sp = sub.add_parser("build", help="build the FMUs")
    sp.add_argument("--dest", default=str(fmu_build.DEFAULT_DIR), help="output directory")
    sp.set_defaults(func=cmd_build)

    sp = sub.add_parser("export", help="write the mission as an SSP 1.0 archive plus its FMUs")
    mission_args(sp)
    sp.add_argument("dir", help="output directory (gets <name>.ssp and the three FMUs)")
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if needed)")
    sp.set_defaults(func=cmd_export)

    sp = sub.add_parser("gains", help="check the gains against Theorem 5.4 / 6.4")
    mission_args(sp)
    sp.add_argument("--json", action="store_true", help="print JSON")
    sp.set_defaults(func=cmd_gains)
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:
        return args.func(args)
    except MissionError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}")
    except Exception as exc:  # master errors and the like: one line, never a traceback
        from .master import InterfaceError, MasterError

        if isinstance(exc, InterfaceError):
            return _fail(str(exc), EXIT_BAD_INPUT)
        if isinstance(exc, MasterError):
            return _fail(str(exc), EXIT_RUN_FAILED)
        raise


if __name__ == "__main__":
    sys.exit(main())
