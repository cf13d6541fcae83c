"""The `drifters` command line: argument parsing, messages and the one error boundary.

It parses and reports: what a run does, its output folder (run_folder.py) and the gain
conditions (fmus/model/gains.py) live below it.

Every subcommand ends in ``main``, which turns whatever stopped it into one line on stderr
(``drifters: error: ...``) and an exit code: 2 for bad input (nothing was run, nothing is left
behind), 1 for a fault while running (every record made is kept), 128 + the signal for Ctrl-C
(130), SIGTERM (143) and SIGHUP (129).  ``--debug`` adds the Python traceback.  Only the standard
library is imported before the signal handlers are in place, so Ctrl-C during start-up is one line
too.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import time
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1


class UsageError(ValueError):
    """The command line itself is wrong (argparse's complaints): bad input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse prints usage and a message on two lines: make it one
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def _one_line(message) -> str:
    lines = [" ".join(line.split()) for line in str(message).splitlines()]
    text = "; ".join(line for line in lines if line) or "(no message)"
    return text if len(text) <= 4000 else text[:4000] + " ..."


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    print(f"drifters: error: {_one_line(message)}", file=sys.stderr)
    return code


def _classify(exc: BaseException) -> tuple[int, str]:
    """(exit code, message) of an exception that ended a command."""
    import errno

    mission = sys.modules.get("orchestrator.mission")
    master = sys.modules.get("orchestrator.faults")
    if isinstance(exc, UsageError):
        return EXIT_BAD_INPUT, str(exc)
    if mission is not None and isinstance(exc, mission.MissionError):
        return EXIT_BAD_INPUT, str(exc)
    if master is not None and isinstance(exc, master.InterfaceError):
        return EXIT_BAD_INPUT, str(exc)
    if master is not None and isinstance(exc, master.MasterError):
        return EXIT_RUN_FAILED, str(exc)
    if isinstance(exc, OSError):
        where = exc.filename or ""
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            return EXIT_RUN_FAILED, f"{where}: {exc.strerror or 'no space left on device'}"
        return EXIT_RUN_FAILED, f"{where + ': ' if where else ''}{exc.strerror or exc}"
    if isinstance(exc, MemoryError):
        return EXIT_RUN_FAILED, "out of memory"
    return EXIT_RUN_FAILED, (f"internal error ({type(exc).__name__}: {_one_line(exc)[:300]}); "
                             f"run with --debug for the traceback")


def _quiet() -> None:
    """numpy's and matplotlib's warnings are not for the user's stderr (ours are one line)."""
    import warnings

    warnings.simplefilter("ignore")
    os.environ["PYTHONWARNINGS"] = "ignore"  # sweep workers, spawned later
    import numpy as np

    np.seterr(all="ignore")


def _load(args):
    from . import mission as mission_mod

    return mission_mod.load(args.mission, args.set or [])


def _out(args, name: str) -> Path:
    """--out, or results/<name> (in the current directory) by default."""
    if args.out is None:
        args.out = str(Path("results") / name)
    return Path(args.out)


class _Lower(logging.Formatter):
    """'drifters: warning: ...', as the rest of the command's lines."""

    def format(self, record):
        record.levelname = record.levelname.lower()
        return super().format(record)


def _verbosity(args) -> None:
    """-v / -q -> the level of the ``drifters`` loggers (warnings by default) on stderr."""
    level = {-2: logging.CRITICAL, -1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}.get(
        max(-2, min(2, args.verbose - args.quiet)), logging.DEBUG)
    root = logging.getLogger("drifters")
    root.setLevel(level)
    if not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_Lower("drifters: %(levelname)s: %(message)s"))
        root.addHandler(handler)
    if getattr(args, "fmi_logging", None):
        from .fmi_logging import LOGGER, to_stream_or_file

        fmi = logging.getLogger(LOGGER)
        fmi.setLevel(logging.DEBUG)  # everything the FMUs say goes to the chosen place only
        fmi.propagate = False
        for old in list(fmi.handlers):  # an earlier main() in this process
            fmi.removeHandler(old)
            old.close()
        fmi.addHandler(to_stream_or_file(args.fmi_logging))


log = logging.getLogger("drifters")
_T0 = time.perf_counter()  # the CLI's import: -v reports each stage's end from here


def _stage(what: str) -> None:
    log.info("%s at %.3f s", what, time.perf_counter() - _T0)


def _say(*lines: str) -> None:
    """A command's result lines on stdout, left out under -q / -qq (errors only)."""
    if log.isEnabledFor(logging.WARNING):
        for line in lines:
            print(line)


def _gain_report(mission) -> dict:
    from fmus.model import gains, vehicle

    w, c, d = mission.wave, mission.controller, mission.drifter
    alpha, k, omega = w.alpha, w.k, w.omega
    waves = _superposed_waves(mission)
    if waves is not None:  # the law on K waves: the theorem with their equivalent wave
        from fmus.model import superposed
        alpha, k, omega = superposed.equivalent_wave(waves)
    structure = None
    if mission.stratification is not None:  # the law's conditions on the mode (gains.py)
        from fmus.model import modes
        structure = modes.Structure(modes.Mode(mission.stratification.profile(w.H), w.k,
                                               mission.coriolis_f))
    report = gains.report(vehicle.by_name(d.model, d.cd_over_m), c.A, c.C, c.M, c.epsilon,
                          d.u_max, w.H, alpha, k, omega, w.N, f=mission.coriolis_f,
                          structure=structure)
    if waves is not None:
        report["waves"] = [list(wave) for wave in waves]
    if mission.current is not None:  # [current]: the go/no-go lines (docs/currents.md)
        from fmus.model import current_limits, currents

        report["current"] = current_limits.verdict(
            currents.Current.from_parameters(w.H, mission.current.along_x()), w.alpha, w.k,
            w.omega, c.A, mission.plan.estimate, mission.plan.z1, mission.plan.z2,
            mission.plan.current_aware, structure=structure)
    return report


def _superposed_waves(mission):
    """The waves of a mission whose controllers model several (mission.waves != 1) in a
    superposition ocean: the law's gains are checked against them (docs/multiwave.md); None
    otherwise."""
    from fmus.model import ocean, superposed

    from .block_models import mission_ocean

    if mission.plan.waves == 1:
        return None
    water = mission_ocean(mission)
    if not isinstance(water, ocean.WaveSuperposition):
        return None
    return superposed.ordered((wv.alpha, wv.k, wv.omega, wv.phi) for wv in water.waves)


def _current_lines(v: dict) -> list[str]:
    """The current's go/no-go verdict (fmus/model/current_limits.py)."""
    e, f, s = v["estimation"], v["surfing"], v["shear"]
    word = lambda ok: "go" if ok else "NO-GO"  # noqa: E731
    lines = [f"  current: {word(v['go'])} (docs/currents.md); wave phase speed c = "
             f"{v['phase_speed_m_s']:.3g} m/s"]
    if e["applies"] and e["current_aware"]:
        lines.append(f"    estimation (current-aware): current up to {e['max_speed_m_s']:.3g} m/s "
                     f"at the estimation depths, |1 - U/c| >= {e['closest_to_c']:.3g} against "
                     f"the held depths' k a/omega = {e['band']:.3g} (the phase must turn): "
                     f"{word(e['go'])}")
    elif e["applies"]:
        lines.append(f"    estimation: current up to {e['max_speed_m_s']:.3g} m/s at the "
                     f"estimation depths, Doppler U/c = {e['doppler']:.3g} against the period "
                     f"check's {e['limit']:g} (at most {e['max_speed_allowed_m_s']:.3g} m/s): "
                     f"{word(e['go'])}")
    lo, hi = f["speeds_at_mid_depth_m_s"]
    mode = v["structure"] == "mode"  # a stratified column: the mode's scales (current_limits.py)
    where = f"the law's centre z = {f['centre_z_m']:.4g} m" if mode else "mid-depth"
    lines.append(f"    surfing: current at {where} {lo:.3g} to {hi:.3g} m/s, |1 - U/c| >= "
                 f"{f['closest_to_c']:.3g} against k alpha {'U_ref' if mode else '(pi/H)'} "
                 f"A/omega = {f['band']:.3g}: {word(f['go'])}")
    ratio = "S/(alpha U_ref u'(z_c))" if mode else "S H^2/(alpha pi^2)"
    lines.append(f"    shear: up to {s['max_shear_1_s']:.3g} 1/s, R = {ratio} = "
                 f"{s['R']:.3g} against {s['line']:.3g} (at most "
                 f"{v['max_shear_allowed_1_s']:.3g} 1/s): {word(s['go'])}")
    return lines


SEA_DENSITY_CONTRAST = 30.0  #: [kg/m^3] fresh surface water over abyssal sea water, about
VEHICLE_SPEEDS = (0.05, 0.3)  #: [m/s] buoyancy-driven vehicles' vertical speeds through the water


def _sea_lines(report: dict) -> list[str]:
    """What the gains mean at sea: the wave's scales and the vehicle speed the law asks for."""
    w = report["wave"]
    n = (f"N = {w['N_rad_s']:.4g} rad/s given" if "N_rad_s" in w else
         f"needs N >= {w['N_required_rad_s']:.4g} rad/s")
    if "profile_N_rad_s" in w:  # a stratified column: its own mode 1
        lo, hi = w["profile_N_rad_s"]
        need = (f"profile N {lo:.3g} to {hi:.3g} rad/s, its mode 1 at k: omega = "
                f"{w['omega_mode_rad_s']:.6g} rad/s ({w['density_contrast_kg_m3']:.3g} kg/m^3 "
                f"top to bottom)")
    else:
        need = (f"{n} (mode 1: {w['N_required_rad_s']:.4g} rad/s, "
                f"{w['density_contrast_kg_m3']:.3g} kg/m^3 top to bottom)")
    lines = [f"  wave: period {w['period_s']:.4g} s, wavelength {w['wavelength_m']:.4g} m, "
             f"mid-depth displacement {w['eta_m']:.4g} m, surface current "
             f"{w['u_surface_m_s']:.3g} m/s, vertical water speed up to {w['w_max_m_s']:.3g} m/s; "
             f"{need}"]
    if "structure" in report:
        st = report["structure"]
        lines.append(f"  mode structure: d = W'/U_ref on [{st['z_bot_m']:.4g}, {st['z_top_m']:.4g}]"
                     f" m, d_bot = {st['d_bot']:.3g}: A (1 + epsilon) < |d_bot| allows A < "
                     f"{st['reach_A_max']:.4g} (docs/stratification.md)")
    if w["density_contrast_kg_m3"] > SEA_DENSITY_CONTRAST:
        lines.append(f"  not a sea wave: no water column is stratified by more than "
                     f"~{SEA_DENSITY_CONTRAST:g} kg/m^3")
    if w["nonlinearity"] >= 1:
        lines.append(f"  surface current faster than the wave (U/c = pi eta/H = "
                     f"{w['nonlinearity']:.3g} >= 1): far beyond linear theory; drifters near the "
                     f"surface are trapped at a wave phase (ERRATA 3)")
    speed = report["vertical_speed_m_s"]
    if report["u_max"] is not None:
        lines.append(f"  vehicle limit u_max = {report['u_max']:g} m/s: the theorem's M is "
                     f"min(M, u_max - alpha k) = {report['M']:.4g} m/s"
                     + ("; the theorem cannot be met at all: the vehicle cannot cancel the "
                        "wave's vertical speed" if report["M"] <= 0 else ""))
    lines.append(f"  vehicle: vertical speed up to {speed:.3g} m/s"
                 + (f" (buoyancy-driven vehicles: {VEHICLE_SPEEDS[0]:g}-{VEHICLE_SPEEDS[1]:g} m/s)"
                    if speed > VEHICLE_SPEEDS[1] else "")
                 + f"; far-apart drift ~ A {'alpha U_ref / 2' if 'structure' in report else 'alpha pi/(2H)'}"
                   f" = {report['drift_m_s']:.3g} m/s "
                   f"({report['drift_at_A_max_m_s']:.3g} m/s at A_max)")
    return lines


def _run_folder(args, mission, source: str, work):
    """The run's output folder (run_folder.py), its summary's errors as this command says them."""
    from . import run_folder

    return run_folder.opened(args.out, mission, source, work,
                             command=" ".join(["drifters", *args.argv]), format=args.format,
                             plots=not getattr(args, "no_plots", False),
                             animate=getattr(args, "animate", False),
                             describe=lambda exc: _one_line(_classify(exc)[1]))


def _plotter(args, mission):
    """The plot process, started before the run so it draws while the run steps (or None)."""
    if args.no_plots:
        return None
    from .observers.plot_process import PlotProcess

    try:
        return PlotProcess(mission, Path(args.out), animate=args.animate)
    except OSError as exc:  # no child process here: draw in this one after the run
        log.info("plotting in the main process (%s)", exc)
        return False


def _finish(results, out: Path, trajectories: Path, extra: dict | None = None,
            plotter=None, animate: bool = False) -> int:
    """summary.json, then the plots (of the records kept, after an interrupt too), then the
    closing line."""
    from .observers import interrupt, writers

    summary = results.summary()
    summary["running"] = False
    if extra:
        summary.update(extra)
    if results.interrupted:
        summary["signal"] = interrupt.signal_name(interrupt.state["signum"])
    try:
        writers.write_summary(summary, out / "summary.json")
    except OSError:
        if not results.error:  # a full disk that the records already reported
            raise
    if not results.interrupted:
        _stage(f"run ended (stepping {results.wall_s:.3f} s), summary written")
    if plotter is not None:  # an interrupted run's figures too: the records kept, so titled
        if not results.rows:
            problems = plotter.abandon() if plotter else None
        elif plotter:
            problems = plotter.finish(results)
        else:
            from .observers.plot_process import draw

            try:
                draw(("mission", results.mission, str(out), animate), results)
                problems = []
            except Exception as exc:  # noqa: BLE001 - plots are welcome, not worth a second error
                problems = [f"plots not drawn: {_one_line(exc)}"]
        for line in problems or []:
            if not results.error:
                log.warning(line)
        _stage("plots written")
    if results.interrupted:
        return _fail(f"interrupted ({summary['signal']}) at t = {summary['t_end_s']:g} s; "
                     f"{results.rows} records kept in {trajectories}", interrupt.exit_code())
    if results.error:
        return _fail(f"run stopped: {results.error}; {results.rows} records kept in "
                     f"{trajectories}", EXIT_RUN_FAILED)
    _report(summary, out)
    return 0


def _report(summary: dict, out: Path) -> None:
    mp = summary["meeting_point"]
    met = (f"met at t = {mp['t']:g} s at ({mp['x']:.3f}, {mp['z']:.3f}) m" if mp else
           f"rendezvous not reached (tolerance {summary['tolerance_m']:g} m)")
    _say(f"{summary['mission']} ({summary['source']}): {met}, spread "
         f"{summary['spread_m']:.3g} m at t = {summary['t_end_s']:g} s -> {out}")
    ends = {k: v for k, v in summary.get("phase_end_s", {}).items() if v is not None}
    if ends:
        _say("  phases ended at: " + ", ".join(f"{k} {v:g} s" for k, v in ends.items()))
    estimates = [e for e in summary.get("estimates", []) if e]
    if estimates and "estimate" in ends:
        worst = max(max(e["alpha_rel_error"], e["k_rel_error"], e["omega_rel_error"])
                    for e in estimates)
        phi = max(e["phi_error_rad"] for e in estimates)
        _say(f"  estimates: worst relative error {worst:.2e}, phi error {phi:.2e} rad")
    if summary.get("surfaced"):
        _say(f"  surfaced together at t = {summary['t_surfaced_s']:g} s, spread "
             f"{summary['surface_spread_m']:.3g} m")


def _fmus(args, default: bool = True):
    from . import build as fmu_build

    if args.fmu_dir:
        return fmu_build.ensure_built(Path(args.fmu_dir))
    return fmu_build.ensure_built(fmu_build.DEFAULT_DIR) if default else None


def _check_blocks(mission, fmus) -> dict:
    """Every block's FMU against its role's contract and its parameters, before anything is
    written or instantiated (the master checks again; the reading is cached)."""
    from . import contract, cosim
    from .faults import InterfaceError

    blocks = cosim.blocks_for(mission, fmus)
    problems = []
    for role, block in blocks.items():
        problems += contract.check(block.path, role, block.map, names=not block.built_here,
                                   parameters=block.parameters)
    if problems:
        raise InterfaceError("\n".join(problems))
    return blocks


def _resume_args(args) -> dict:
    """--resume DIR: the checkpoint, and the run's mission, --set and output options from it
    (a mission given as well must be the same one: checked once loaded)."""
    from . import checkpoint

    if args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve():
        raise checkpoint.CheckpointError(f"--resume {args.resume}: the run goes on in its own "
                                         f"directory, not --out {args.out}")
    if args.set and args.mission is None:
        raise checkpoint.CheckpointError(f"--resume {args.resume}: --set needs the mission "
                                         f"file; the checkpoint has the run's own")
    state = checkpoint.load(Path(args.resume))
    command = state["command"]
    if args.mission is None:
        args.mission, args.set = command["mission"], list(command["set"])
    args.out, args.format = args.resume, "csv"
    if args.fmu_dir is None:
        args.fmu_dir = command["fmu_dir"]
    if args.checkpoint_every is None:
        args.checkpoint_every = state["every"]
    return state


def _checkpoint_checks(args) -> str | None:
    """What is wrong with --checkpoint-every / --resume on this command line (or None)."""
    import math

    if args.checkpoint_every is None and not args.resume:
        return None
    flag = "--resume" if args.resume else "--checkpoint-every"
    if args.processes > 1 or args.mpi:
        return (f"{flag}: a run in one process only: not with --processes N > 1 or --mpi "
                f"(the shards' processes keep no checkpoint)")
    if args.format != "csv" and not args.resume:
        return f"{flag}: needs --format csv (a checkpoint counts the records' bytes)"
    if args.checkpoint_every is not None and not (math.isfinite(args.checkpoint_every)
                                                  and args.checkpoint_every > 0):
        return (f"--checkpoint-every: must be a positive number of simulated seconds, got "
                f"{args.checkpoint_every:g}")
    return None


def cmd_run(args) -> int:
    from . import cosim, limits
    from .observers.interrupt import deferred_sigint
    from .observers.progress import progress_bar

    problem = _checkpoint_checks(args)  # checkpoint hook: --checkpoint-every, --resume
    if problem:
        return _fail(problem)
    resume = _resume_args(args) if args.resume else None
    if args.mission is None:
        return _fail("drifters run: a mission file is needed (or --resume DIR) (see drifters run "
                     "--help)")
    transport = None
    if args.mpi:  # every rank checks its input alike; only rank 0 speaks and writes
        try:
            from .transport import MPITransport

            transport = MPITransport()
        except ImportError as exc:
            return _fail(f"--mpi: needs mpi4py and an MPI library (pip install "
                         f"'drifters-cosim[mpi]'; docs/performance.md): {exc}")
        if transport.rank:
            sys.stderr = open(os.devnull, "w")
    mission = _load(args)
    if resume is not None:
        from . import checkpoint

        checkpoint.check_mission(resume, mission, Path(args.resume))
    _out(args, mission.name)
    work = limits.check(mission, args.allow_long)
    if not 1 <= args.processes <= len(mission.drifters) or (args.mpi and args.processes > 1):
        return _fail(f"--processes: must be 1 to {len(mission.drifters)} (the mission's drifters)"
                     f" and not given with --mpi, got {args.processes}")
    cpus = _usable_cpus()
    if args.processes > cpus:
        log.warning(f"--processes {args.processes} on {cpus} usable CPU(s): the shards step in "
                    f"lockstep, so more processes than CPUs make the run slower, not faster "
                    f"(docs/performance.md); running anyway")
    if transport is not None and not 1 <= transport.size <= len(mission.drifters):
        return _fail(f"--mpi: {transport.size} ranks for {len(mission.drifters)} drifters")
    if transport is not None:
        _TRANSPORTS.append(transport)  # main() ends the ranks if this one stops before they do
        transport.committed = True
        if transport.rank:
            from . import system as system_mod
            from .shards import serve

            return serve(transport, system_mod.build(mission))
    gains = _gain_report(mission)
    fmus = _fmus(args)
    _check_blocks(mission, fmus)
    if not gains["satisfied"]:
        log.warning(f"gains do not satisfy Theorem {gains['theorem']} (A = {gains['A']:g} <= "
                    f"A_max = {gains['A_max']:.4g}, C = {gains['C']:g} >= C_min = "
                    f"{gains['C_min']:.4g} needed); running anyway")
    fmi_logger = logging.getLogger("drifters.fmi") if args.fmi_logging else None
    with _run_folder(args, mission, "co-simulation", work) as run:
        recorder = run.recorder()
        checkpoints = _checkpoints(args, mission, run, resume)
        plotter = _plotter(args, mission)
        _stage("mission loaded" + ("" if plotter is None else ", plot process started"))
        try:
            with deferred_sigint() as requested, \
                    progress_bar(mission.simulation.n_steps, mission.name) as update:
                recorder.should_stop = requested
                results = cosim.simulate(mission, fmus, progress=update, recorder=recorder,
                                         fmi_logger=fmi_logger, processes=args.processes,
                                         transport=transport, checkpoints=checkpoints)
        except BaseException:
            if plotter:
                plotter.abandon()
            raise
        return _finish(results, run.out, run.path, {"gains": gains}, plotter, args.animate)


def _checkpoints(args, mission, run, resume):
    """The run's checkpoint.Checkpoints (None without --checkpoint-every or --resume)."""
    if args.checkpoint_every is None:
        return None
    from .checkpoint import Checkpoints

    run.checkpoint_command.update(
        mission=str(Path(args.mission).resolve()), set=list(args.set or []),
        fmu_dir=str(Path(args.fmu_dir).resolve()) if args.fmu_dir else None, format=args.format)
    return Checkpoints(run.out, args.checkpoint_every, mission, run.checkpoint_command, resume,
                       on_resumed=run.resumed)


def cmd_reference(args) -> int:
    from . import limits, monolithic
    from .observers.interrupt import deferred_sigint
    from .observers.progress import progress_bar

    mission = _load(args)
    _out(args, f"{mission.name}-reference")
    work = limits.check(mission, args.allow_long, reference=True)
    source = monolithic.source(mission)
    with _run_folder(args, mission, source, work) as run:
        recorder = run.recorder()
        plotter = _plotter(args, mission)
        try:
            with deferred_sigint() as requested, \
                    progress_bar(mission.simulation.n_steps,
                                 f"{mission.name} (reference)") as update:
                recorder.should_stop = requested
                results = monolithic.simulate(mission, progress=update, recorder=recorder)
        except BaseException:
            if plotter:
                plotter.abandon()
            raise
        return _finish(results, run.out, run.path, plotter=plotter, animate=args.animate)


def cmd_sweep(args) -> int:
    from . import limits, sweeps
    from .mission import MissionError

    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise MissionError(f"--workers: must be in [1, 1024], got {args.workers}")
    plan = sweeps.load(args.sweep, allow_long=args.allow_long)  # every mission validated
    fmus = _fmus(args)
    missions = sweeps.missions(plan)
    limits.check_sweep_work([limits.check(m, args.allow_long) for m in missions],
                            f"{plan.path}", args.workers or os.cpu_count() or 1, args.allow_long)
    checked = set()
    for m in missions:  # the blocks of every mission, each distinct one once
        key = tuple((role, str(spec.fmu), spec.map, spec.parameters) for role, spec in m.blocks)
        if key not in checked:
            checked.add(key)
            try:
                _check_blocks(m, fmus)
            except Exception as exc:
                raise type(exc)(f"{plan.path}: mission {m.name}: {exc}") from None
    out = _out(args, plan.path.stem)
    started = {"yes": False}
    with _output_dir(out, lambda: not started["yes"]):
        with contextlib.ExitStack() as stack:

            def connect():  # only if a mission is left to run
                sweeps.silence_dask_logs()  # we say what went wrong
                client = stack.enter_context(sweeps.connect(args.scheduler, args.workers))
                started["yes"] = True
                return client

            try:
                outcome = sweeps.run(plan, out, connect, fmus, retry_failed=args.retry_failed)
            except KeyboardInterrupt as exc:
                from .observers.interrupt import exit_code, signal_name

                signum = getattr(exc, "signum", None)
                return _fail(f"interrupted ({signal_name(signum)}); finished rows are in "
                             f"{out / 'sweep.csv'}", exit_code(signum))
    if not args.no_plots:
        sweeps.plot(plan, outcome.rows, out / "sweep.png")
    ours = [r for r in outcome.rows if r["key"] in {p.key for p in plan.points}]
    failed = sum(1 for r in ours if r["error"])
    converged = sum(1 for r in ours if r["converged"] == "True")
    if outcome.lost:
        return _fail(f"{outcome.lost} of {len(plan.points)} missions lost with their worker or "
                     f"scheduler; finished rows are in {out / 'sweep.csv'}; run again to finish",
                     EXIT_RUN_FAILED)
    _say(f"{plan.path.name}: {len(plan.points)} missions ({outcome.ran} run in "
         f"{outcome.wall_s:.1f} s, {outcome.skipped} already done), {converged} converged, "
         f"{failed} failed -> {out / 'sweep.csv'}")
    return 0


def cmd_build(args) -> int:
    from . import build as fmu_build

    _say(*map(str, fmu_build.build(Path(args.dest) if args.dest else None, fmi=int(args.fmi))))
    return 0


@contextlib.contextmanager
def _output_dir(path, abandon_on_bad_input=lambda: True):
    """The output folder, locked while a command writes it; bad input that stops the command
    (and ``abandon_on_bad_input()`` agrees) removes what it began, as if it had never run."""
    from .outdir import OutputDir

    directory = OutputDir(str(path))
    try:
        yield directory
    except BaseException as exc:
        if _classify(exc)[0] == EXIT_BAD_INPUT and abandon_on_bad_input():
            directory.abandon()
        raise
    finally:
        directory.release()


def cmd_export(args) -> int:
    from . import ssp

    mission = _load(args)
    ssp.check_name(mission)
    if args.fmi == "3" and not args.fmu_dir:  # the FMI 3.0 build (built if needed)
        from . import build as fmu_build

        fmus = fmu_build.ensure_built(fmu_build.FMI3_DIR)
    else:
        fmus = _fmus(args)
    blocks = _check_blocks(mission, fmus)
    if args.fmu and args.osp:
        return _fail("export: --fmu writes one FMU, --osp a system of FMUs: give one of them",
                     EXIT_BAD_INPUT)
    if args.fmu:
        return _export_fmu(mission, Path(args.dir), fmus, blocks)
    with _output_dir(args.dir):
        archive = ssp.export(mission, Path(args.dir), fmus, blocks=blocks)
        if args.osp:
            from . import osp

            config = osp.export(mission, Path(args.dir), fmus, blocks=blocks)
    errors = ssp.validate(ssp.read_ssd(archive))
    if errors:  # our bug, not the user's input
        return _fail(f"{archive}: SystemStructure.ssd does not validate: {errors[0]}",
                     EXIT_RUN_FAILED)
    sim = mission.simulation
    _say(f"{mission.name}: {archive} (SSP 1.0, {len(mission.drifters)} drifters, "
         f"{3 * len(mission.drifters)} components; run it at step {sim.step:g} s to "
         f"{sim.n_steps * sim.step:g} s with the mission's values, parameter set "
         f"'{ssp.PARAMETER_SET}': fmpy.ssp.simulate_ssp ignores them and runs the FMUs' "
         f"defaults unless given them as parameter_set, docs/ssp.md has the lines to copy)")
    if args.osp:
        _say(f"{mission.name}: {config} (OSP system structure for libcosim, beside the FMUs "
             f"and their OspModelDescriptions; docs/ssp.md)")
    return 0


def _export_fmu(mission, directory: Path, fmus, blocks) -> int:
    """``export --fmu``: the mission as one co-simulation FMU (orchestrator/fmu_export.py)."""
    from . import fmu_export

    with _output_dir(directory):
        path = fmu_export.export_fmu(mission, directory, fmus, blocks=blocks)
    sim = mission.simulation
    _say(f"{mission.name}: {path} (one co-simulation FMU, fmpy's container: "
         f"{len(mission.drifters)} drifters, {3 * len(mission.drifters)} instances; fixed step "
         f"{sim.step:g} s, communication steps must be multiples of it; stop "
         f"{sim.n_steps * sim.step:g} s; `fmpy simulate {path.name}`; docs/ssp.md)")
    return 0


def cmd_gains(args) -> int:
    from .outdir import json_safe

    report = _gain_report(_load(args))
    if args.json:  # an unbounded limit is null (JSON has no Infinity)
        print(json.dumps(json_safe({k: report[k] for k in (
            "A_max", "C_min", "satisfied", "wave", "M", "u_max", "vertical_speed_m_s", "drift_m_s",
            "drift_at_A_max_m_s", "current", "structure") if k in report}), allow_nan=False))
    else:
        print(f"Theorem {report['theorem']} with M = {report['M']:g} m/s, epsilon = "
              f"{report['epsilon']:g}: A_max = {report['A_max']:.6g}, C_min(A = {report['A']:g}) = "
              f"{report['C_min']:.6g}; mission gains A = {report['A']:g}, C = {report['C']:g}: "
              f"{'satisfied' if report['satisfied'] else 'NOT satisfied'}")
        print("\n".join(_sea_lines(report)))
        if "current" in report:
            print("\n".join(_current_lines(report["current"])))
    return 0


def cmd_guide(args) -> int:
    from . import guide

    if args.topic is None:
        print("guides: " + ", ".join(guide.topics()) + "  (drifters guide TOPIC)")
        return 0
    try:
        if args.topic == "mission":  # the reference made from the schema itself
            from . import mission_guide

            print(mission_guide.text(), end="")
        else:
            print(guide.text(args.topic), end="")
    except KeyError:
        return _fail(f"guide {args.topic!r}: no such guide (known: {', '.join(guide.topics())})")
    return 0


def _usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask: a container's or taskset's share)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def _version() -> str:
    from . import __version__

    return f"drifters {__version__}"


class _VersionAction(argparse.Action):
    """``--version``, looked up only when asked for (importlib.metadata costs every other
    command ~45 ms of imports)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the version and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version())  # on stdout, as argparse's own "version" action
        parser.exit()


DESCRIPTION = """\
Underwater drifters that rendezvous in an ocean internal wave by changing depth only,
co-simulated as FMI 2.0 FMUs (ocean, vehicle, controller) from a mission file (TOML)."""

EXAMPLES = """\
examples:
  drifters run examples/fig2.toml                   # into results/fig2: trajectories, summary, plots
  drifters run examples/fig2.toml --set controller.A=0.25 --out results/a
  drifters reference examples/fig2.toml             # the same mission without FMI, to compare
  drifters gains examples/fig2.toml                 # do the gains meet the theorems? at sea?
  drifters export examples/fig2.toml out/ssp        # SSP 1.0 archive for other tools
  drifters sweep examples/sweep_fig2.toml --workers 2
  drifters guide mission                            # every mission key: unit, range, meaning

exit codes: 0 done, 2 bad input (nothing run), 1 a fault while running (records kept),
130/143/129 interrupted. `drifters COMMAND --help` for a command's options."""


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="drifters", description=DESCRIPTION, epilog=EXAMPLES,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--debug", action="store_true",
                   help="print the Python traceback of an error (anywhere on the line)")
    p.add_argument("--version", action=_VersionAction)

    def verbosity(sp, default):  # -v / -q before or after the command
        sp.add_argument("-v", "--verbose", action="count", default=default,
                        help="more messages (repeatable)")
        sp.add_argument("-q", "--quiet", action="count", default=default,
                        help="fewer messages: errors only (repeatable)")

    verbosity(p, 0)
    sub = p.add_subparsers(dest="command", required=True)
    _add_parser = sub.add_parser

    def add_parser(*a, **kw):
        sp = _add_parser(*a, **kw)
        verbosity(sp, argparse.SUPPRESS)
        return sp

    sub.add_parser = add_parser

    def mission_args(sp):
        sp.add_argument("mission", help="mission file (TOML)")
        sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                        help="override a mission value (repeatable)")

    def output_args(sp, default):
        sp.add_argument("--out", help=f"output directory, one run at a time (default: "
                                      f"results/{default})")
        sp.add_argument("--format", choices=("csv", "netcdf"), default="csv",
                        help="trajectories.csv (default) or trajectories.nc (CF-1.11 trajectories)")
        sp.add_argument("--no-plots", action="store_true",
                        help="no figures (batch runs): trajectories, summary.json only")

    def long_args(sp):
        sp.add_argument("--allow-long", action="store_true",
                        help="run even if the estimated work is beyond the limits "
                             "(docs/mission_ranges.md)")

    sp = sub.add_parser("run", help="co-simulate a mission on the FMUs")
    sp.add_argument("mission", nargs="?", help="mission file (TOML); with --resume: the "
                                               "checkpoint's own by default")
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override a mission value (repeatable)")
    output_args(sp, "<mission name>")
    long_args(sp)
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if needed)")
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.add_argument("--fmi-logging", nargs="?", const="-", metavar="FILE",
                    help="turn the FMUs' logging on; their messages go to FILE (default or '-': "
                         "stderr)")
    sp.add_argument("--processes", type=int, default=1, metavar="N",
                    help="cut the line of drifters into N shards, one process each (same results)")
    sp.add_argument("--mpi", action="store_true",
                    help="one shard per MPI rank: mpirun -n K drifters run MISSION --mpi ...")
    sp.add_argument("--checkpoint-every", type=float, metavar="SECONDS",
                    help="save the whole run's state into DIR/checkpoint.drifters every SECONDS "
                         "of simulated time (a killed run goes on with --resume)")
    sp.add_argument("--resume", metavar="DIR",
                    help="continue the run in DIR from its last checkpoint (same records as an "
                         "uninterrupted run)")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("reference", help="integrate the mission monolithically (no FMI)")
    mission_args(sp)
    output_args(sp, "<mission name>-reference")
    long_args(sp)
    sp.add_argument("--animate", action="store_true", help="also write mission.gif")
    sp.set_defaults(func=cmd_reference)

    sp = sub.add_parser("sweep", help="run a grid / Monte Carlo ensemble of missions on Dask")
    sp.add_argument("sweep", help="sweep file (TOML): base mission, [grid] and/or [random]")
    sp.add_argument("--out", help="output directory (sweep.csv, sweep.png; default: "
                                  "results/<sweep file name>)")
    sp.add_argument("--no-plots", action="store_true", help="no sweep.png")
    sp.add_argument("--scheduler", metavar="ADDRESS",
                    help="an existing dask-distributed scheduler (default: a local cluster)")
    sp.add_argument("--workers", type=int, metavar="N",
                    help="local worker processes (default: one per core)")
    sp.add_argument("--retry-failed", action="store_true",
                    help="run again the missions whose row has an error")
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if "
                                      "needed); workers must see the same paths")
    long_args(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("build", help="build the FMUs")
    from . import build as fmu_build

    sp.add_argument("--dest", help=f"output directory (default: "
                                   f"{fmu_build.DEFAULT_DIR.relative_to(fmu_build.ROOT)}, with "
                                   f"--fmi 3 {fmu_build.FMI3_DIR.relative_to(fmu_build.ROOT)})")
    sp.add_argument("--fmi", choices=("2", "3"), default="2",
                    help="FMI version of the FMUs: 2 (FMI 2.0, what runs by default) or 3 (FMI "
                         "3.0 co-simulation, made from the FMI 2.0 build; run them with "
                         "--fmu-dir)")
    sp.set_defaults(func=cmd_build)

    sp = sub.add_parser("export", help="write the mission as an SSP 1.0 archive plus its FMUs, "
                                       "or (--fmu) as one co-simulation FMU")
    mission_args(sp)
    sp.add_argument("dir", help="output directory (gets <name>.ssp and the three FMUs, or "
                                "<name>.fmu with --fmu)")
    sp.add_argument("--fmu", action="store_true",
                    help="write the whole mission as one co-simulation FMU (fmpy's FMU "
                         "container holding every block and connection) instead of SSP")
    sp.add_argument("--osp", action="store_true",
                    help="also write OspSystemStructure.xml and each FMU's OspModelDescription "
                         "(the Open Simulation Platform's format: libcosim)")
    sp.add_argument("--fmu-dir", help="directory of the FMUs (default: build/fmus, built if needed)")
    sp.add_argument("--fmi", choices=("2", "3"), default="2",
                    help="FMI version of the components: 2 or 3 (the FMI 3.0 build in "
                         "build/fmus3, built if needed; docs/ssp.md says which SSP hosts run it)")
    sp.set_defaults(func=cmd_export)

    sp = sub.add_parser("gains", help="check the gains against Theorem 5.4 / 6.4")
    mission_args(sp)
    sp.add_argument("--json", action="store_true", help="print JSON")
    sp.set_defaults(func=cmd_gains)

    sp = sub.add_parser("guide", help="print a guide shipped with the package (mission file, "
                                      "outputs)")
    sp.add_argument("topic", nargs="?", help="mission, outputs (default: list them)")
    sp.set_defaults(func=cmd_guide)
    return p


_TRANSPORTS = []  #: the MPI transport of this rank, once every rank accepted the input


def main(argv: list[str] | None = None) -> int:
    """Run one command; every way it can end is an exit code and at most one error line."""
    code = EXIT_RUN_FAILED
    try:
        code = _main(argv)
        return code
    finally:
        while _TRANSPORTS:  # MPI: after everything is written and said (MPI_Abort if broken)
            _TRANSPORTS.pop().finish(code)


def _main(argv: list[str] | None) -> int:
    from .observers.interrupt import handle_signals

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    handle_signals()
    try:
        _quiet()
        from . import scratch

        scratch.remove_stale()  # FMU folders of runs that were killed
        args = parser().parse_args([a for a in argv if a != "--debug"])
        args.argv = argv
        _verbosity(args)
        return args.func(args)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt as exc:
        from .observers.interrupt import exit_code, signal_name, state

        signum = getattr(exc, "signum", None) or state["signum"]
        if debug:
            import traceback

            traceback.print_exc()
        return _fail(f"interrupted ({signal_name(signum)})", exit_code(signum))
    except BaseException as exc:  # noqa: BLE001 - the one boundary: one line, never a traceback
        if debug:
            import traceback

            traceback.print_exc()
        code, message = _classify(exc)
        return _fail(message, code)


if __name__ == "__main__":
    sys.exit(main())
