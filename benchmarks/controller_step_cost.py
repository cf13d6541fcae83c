"""The controller slave's per-step Python: its ``advance`` and ``refresh`` replayed on one mission's
real inputs, for this checkout and others, interleaved, in one run.

    python benchmarks/controller_step_cost.py [MISSION ...] [--repeat N] [--code-dir DIR ...]

For each MISSION (default examples/fig2_rendezvous.toml) one co-simulation with this checkout's
FMUs records, at every call the export library makes into a controller slave (``advance(t, h)``
and ``refresh()``), the slave's inputs and its time.  Each checkout (this one and every
``--code-dir``, each holding ``fmus/``) then replays the trace in a fresh process pinned to one
CPU: a fresh source ``Controller`` per drifter with the recorded parameters, the inputs that
changed written into it as the export library writes them (and the time they were set), the same
calls in the same order.  Reported: process CPU time of the replay (best of N), of the harness
alone (the calls doing nothing) and their difference, the controller's own; and whether each
checkout's outputs (u, w, e, every broadcast, recover, failure, discrete_revision, at every call)
are those of the first, bit for bit (same machine, same numpy).

Only the controllers' own Python is timed: no master, no export library, no other slave.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import pickle
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: in the recording process: wrap the FMU's Controller class once the FMUs are loaded
RECORD = r'''
import pickle, sys
sys.path.insert(0, sys.argv[1])
from pythonfmu import Fmi2Causality
from orchestrator import cosim, mission

trace, params, ids = [], {}, {}

def snapshot(slave):
    values = []
    for name in slave._input_names:
        owner, key = slave._routes.get(name, (slave, name))
        values.append(getattr(owner, key))
    return tuple(values)

def key_of(self):
    """The slave's number in the trace; its parameters and input names kept at its first call."""
    key = ids.setdefault(id(self), len(ids))
    if key not in params:
        self._input_names = tuple(v.name for v in self.vars.values()
                                  if v.causality == Fmi2Causality.input)
        params[key] = {v.name: getattr(self, v.name) for v in self.vars.values()
                       if v.causality == Fmi2Causality.parameter}, self._input_names
    return key

def wrap(cls):
    advance, refresh = cls.advance, cls.refresh
    def adv(self, t, dt):
        trace.append((key_of(self), "a", self._time, self._t_in, t, dt, snapshot(self)))
        return advance(self, t, dt)
    def ref(self):
        trace.append((key_of(self), "r", self._time, self._t_in, 0.0, 0.0, snapshot(self)))
        return refresh(self)
    cls.advance, cls.refresh = adv, ref

setup = cosim.CosimStepper.setup
def patched(self):
    setup(self)
    done = set()
    for mod in list(sys.modules.values()):
        cls = getattr(mod, "Controller", None)
        if isinstance(cls, type) and hasattr(cls, "_absolute") and cls not in done:
            done.add(cls)
            wrap(cls)
cosim.CosimStepper.setup = patched
cosim.simulate(mission.load(sys.argv[2], []), None)
with open(sys.argv[3], "wb") as f:
    pickle.dump((params, trace), f)
'''

#: in a replaying process (the checkout's fmus first on sys.path)
REPLAY = r'''
import hashlib, pickle, struct, sys, time
sys.path.insert(0, sys.argv[1])
from fmus.controller.drifters_controller import Controller
from fmus.model import autonomy

with open(sys.argv[2], "rb") as f:
    params, trace = pickle.load(f)
repeat = int(sys.argv[3])

def fresh():
    slaves = {}
    for key, (values, inputs) in params.items():
        s = Controller(instance_name=f"c{key}")
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        for name, value in values.items():
            setattr(s, name, value)
        s.exit_initialization_mode()
        homes = tuple(s._routes.get(name, (s, name)) for name in inputs)
        slaves[key] = (s, homes)
    return slaves

def changes(slaves):
    """Per call: only the inputs that changed since that slave's last call (what a master sets)."""
    last, calls = {}, []
    for key, call, now, t_in, t, dt, values in trace:
        s, homes = slaves[key]
        before = last.get(key)
        sets = tuple((owner, name, v) for i, ((owner, name), v) in enumerate(zip(homes, values))
                     if before is None or before[i] != v or type(before[i]) is not type(v))
        last[key] = values
        calls.append((s, call, now, t_in, t, dt, sets))
    return calls

def run(slaves, out=None):
    for s, call, now, t_in, t, dt, sets in changes(slaves) if out is not None else slaves:
        for owner, name, value in sets:
            setattr(owner, name, value)
        s._time, s._t_in = now, t_in
        if call == "a":
            s.advance(t, dt)
        else:
            s.refresh()
        if out is not None:
            b = s.logic.broadcast
            out.append((s.u, s.w, s.e, s.recover, s.failure, s.discrete_revision,
                        tuple(getattr(b, n) for n in autonomy.BROADCAST)))

check = []
run(fresh(), check)
digest = hashlib.sha256(pickle.dumps(check)).hexdigest()
def best_of():
    spent = []
    for _ in range(repeat):
        calls = changes(fresh())
        c = time.process_time()
        run(calls)
        spent.append(time.process_time() - c)
    return min(spent)
best = best_of()
# the harness alone: the same writes and loop, the calls doing nothing
Controller.advance, Controller.refresh = (lambda self, t, dt: None), (lambda self: None)
harness = best_of()
print(best, harness, digest, len(trace))
'''


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("missions", nargs="*", default=["examples/fig2_rendezvous.toml"])
    ap.add_argument("--repeat", type=int, default=5, help="replays per process (best taken)")
    ap.add_argument("--rounds", type=int, default=3, help="processes per checkout, interleaved")
    ap.add_argument("--code-dir", action="append", default=[], type=pathlib.Path)
    args = ap.parse_args(argv)
    dirs = [ROOT, *(d.resolve() for d in args.code_dir)]
    pin = ["taskset", "-c", "0"] if os.path.exists("/usr/bin/taskset") else []
    with tempfile.TemporaryDirectory() as tmp:
        for m in args.missions:
            trace = pathlib.Path(tmp) / "trace.pkl"
            subprocess.run([sys.executable, "-c", RECORD, str(ROOT), m, str(trace)], check=True,
                           cwd=ROOT)
            best, bare, digests, calls = {}, {}, {}, 0
            for _ in range(args.rounds):
                for d in dirs:
                    out = subprocess.run([*pin, sys.executable, "-c", REPLAY, str(d), str(trace),
                                          str(args.repeat)], check=True, capture_output=True,
                                         text=True, cwd=d).stdout.split()
                    c, h, digests[d], calls = float(out[0]), float(out[1]), out[2], int(out[3])
                    best[d], bare[d] = min(best.get(d, c), c), min(bare.get(d, h), h)
            print(f"{m}: {calls} controller calls (advance + refresh)")
            own = {d: best[d] - bare[d] for d in dirs}  # the controller's own, without the harness
            for d in dirs:
                same = "same outputs" if digests[d] == digests[ROOT] else "OUTPUTS DIFFER"
                print(f"  {str(d):40s} {1e3 * best[d]:7.1f} ms CPU, harness "
                      f"{1e3 * bare[d]:5.1f}, controller {1e3 * own[d]:6.1f} "
                      f"({own[d] / own[ROOT]:4.2f} x this)  {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
