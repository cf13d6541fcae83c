"""The `drifters` command line: argument parsing and messages only, no logic."""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from . import build as fmu_build
from .mission import MissionError
from . import mission as mission_mod

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report a Ctrl-C


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    for line in str(message).splitlines() or [""]:
        print(f"drifters: error: {line}", file=sys.stderr)
    return code


def _load(args) -> mission_mod.Mission:
    return mission_mod.load(args.mission, args.set or [])


def _gain_report(mission) -> dict:
    from fmus.model import control

    w, c, d = mission.wave, mission.controller, mission.drifter
    a_max, c_min = control.gain_limits(d.model_id, c.M, c.epsilon, c.A, w.alpha, w.k, w.omega,
                                       w.H, d.cd_over_m)
    theorem = "6.4" if d.model == "drag" else "5.4"
    return {"theorem": theorem, "A": c.A, "C": c.C, "M": c.M, "epsilon": c.epsilon,
            "A_max": a_max, "C_min": c_min, "satisfied": bool(c.A <= a_max and c.C >= c_min)}


def _recorder(mission, source: str, args):
    """The run's Recorder: streams DIR/trajectories.csv or .nc, keeps a decimated copy for plots."""
    from .observers.recorder import PLOT_BUDGET_BYTES, Recorder
    from .observers.writers import CSVSink

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.format == "netcdf":
        from .observers.netcdf import NetCDFSink

        sink = NetCDFSink(out / "trajectories.nc", mission, source,
                          command=" ".join(["drifters", *args.argv]))
    else:
        sink = CSVSink(out / "trajectories.csv", len(mission.drifters))
    return Recorder(mission, source, [sink], keep=PLOT_BUDGET_BYTES), sink.path


def _finish(results, out: Path, trajectories: Path, extra: dict | None = None,
            animate: bool = False) -> int:
    """summary.json and plots (not after Ctrl-C: leave quickly), then the closing line."""
    from .observers import plots, writers

    summary = results.summary()
    if extra:
        summary.update(extra)
    writers.write_summary(summary, out / "summary.json")
    if results.interrupted:
        return _fail(f"interrupted at t = {summary['t_end_s']:g} s; {results.rows} records kept "
                     f"in {trajectories}", EXIT_INTERRUPTED)
    if results.rows:
        plots.all_plots(results, out)
        if animate:
            from .observers.animation import animate as write_gif

            write_gif(results, out / "mission.gif")
    if results.error:
        return _fail(f"run stopped: {results.error}; {results.rows} records kept in "
                     f"{trajectories}", EXIT_RUN_FAILED)
    _report(summary, out)
    return 0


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
    from .observers.interrupt import deferred_sigint
    from .observers.progress import progress_bar

    mission = _load(args)
    gains = _gain_report(mission)
    if not gains["satisfied"]:
        print(f"drifters: warning: gains do not satisfy Theorem {gains['theorem']} "
              f"(A = {gains['A']:g} <= A_max = {gains['A_max']:.4g}, C = {gains['C']:g} >= "
              f"C_min = {gains['C_min']:.4g} needed); running anyway", file=sys.stderr)
    fmus = fmu_build.ensure_built(Path(args.fmu_dir)) if args.fmu_dir else None
    recorder, path = _recorder(mission, "co-simulation", args)
    with deferred_sigint() as requested, \
            progress_bar(mission.simulation.n_steps, mission.name) as update:
        recorder.should_stop = requested
        results = cosim.simulate(mission, fmus, progress=update, recorder=recorder)
    return _finish(results, Path(args.out), path, {"gains": gains}, animate=args.animate)


def cmd_reference(args) -> int:
    from . import reference
    from .observers.interrupt import deferred_sigint
    from .observers.progress import progress_bar

    mission = _load(args)
    recorder, path = _recorder(mission, reference.source(mission), args)
    with deferred_sigint() as requested, \
            progress_bar(mission.simulation.n_steps, f"{mission.name} (reference)") as update:
        recorder.should_stop = requested
        results = reference.simulate(mission, progress=update, recorder=recorder)
    return _finish(results, Path(args.out), path, animate=args.animate)


def cmd_sweep(args) -> int:
    from . import sweep

    plan = sweep.load(args.sweep)  # every mission validated before anything starts
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers: must be >= 1, got {args.workers}")
    out = Path(args.out)
    fmus = fmu_build.ensure_built(Path(args.fmu_dir) if args.fmu_dir else fmu_build.DEFAULT_DIR)
    with contextlib.ExitStack() as stack:

        def connect():  # only if a mission is left to run
            sweep.silence_dask_logs()  # we say what went wrong
            return stack.enter_context(sweep.connect(args.scheduler, args.workers))

        try:
            outcome = sweep.run(plan, out, connect, fmus, retry_failed=args.retry_failed)
        except KeyboardInterrupt:
            return _fail(f"interrupted; finished rows are in {out / 'sweep.csv'}",
                         EXIT_INTERRUPTED)
    sweep.plot(plan, outcome.rows, out / "sweep.png")
    ours = [r for r in outcome.rows if r["key"] in {p.key for p in plan.points}]
    failed = sum(1 for r in ours if r["error"])
    converged = sum(1 for r in ours if r["converged"] == "True")
    if outcome.lost:
        return _fail(f"{outcome.lost} of {len(plan.points)} missions lost with their worker or "
                     f"scheduler; finished rows are in {out / 'sweep.csv'}; run again to finish",
                     EXIT_RUN_FAILED)
    print(f"{plan.path.name}: {len(plan.points)} missions ({outcome.ran} run in "
          f"{outcome.wall_s:.1f} s, {outcome.skipped} already done), {converged} converged, "
          f"{failed} failed -> {out / 'sweep.csv'}")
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

    def output_args(sp):
        sp.add_argument("--out", required=True, help="output directory")
        sp.add_argument("--format", choices=("csv", "netcdf"), default="csv",
                        help="trajectories.csv (default) or trajectories.nc (CF-1.11 trajectories)")

    sp = sub.add_parser("run", help="co-simulate a mission on the FMUs")
    mission_args(sp)
    output_args(sp)
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if needed)")
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("reference", help="integrate the mission monolithically (no FMI)")
    mission_args(sp)
    output_args(sp)
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.set_defaults(func=cmd_reference)

    sp = sub.add_parser("sweep", help="run a grid / Monte Carlo ensemble of missions on Dask")
    sp.add_argument("sweep", help="sweep file (TOML): base mission, [grid] and/or [random]")
    sp.add_argument("--out", required=True, help="output directory (sweep.csv, sweep.png)")
    sp.add_argument("--scheduler", metavar="ADDRESS",
                    help="an existing dask-distributed scheduler (default: a local cluster)")
    sp.add_argument("--workers", type=int, metavar="N",
                    help="local worker processes (default: one per core)")
    sp.add_argument("--retry-failed", action="store_true",
                    help="run again the missions whose row has an error")
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if "
                                      "needed); workers must see the same paths")
    sp.set_defaults(func=cmd_sweep)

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
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:  # outside a run (set-up, plots): nothing half-written to keep
        return _fail("interrupted", EXIT_INTERRUPTED)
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
