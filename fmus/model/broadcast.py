"""What a drifter's controller tells its neighbours (``Broadcast``) and its mission phases.

The lowest level of the mission logic: the signal table (fmus/model/signals.py) declares the
broadcast's FMU variables from these fields, and ``autonomy.DrifterLogic`` fills them.
"""
from __future__ import annotations

from dataclasses import fields, make_dataclass

from .consensus import WAVE_TERMS

ESTIMATE, CONSENSUS, RENDEZVOUS, SURFACE, DONE, FAILED = 0, 1, 2, 3, 4, -1
PHASES = {ESTIMATE: "estimate", CONSENSUS: "consensus", RENDEZVOUS: "rendezvous",
          SURFACE: "surface", DONE: "done", FAILED: "failed"}
NEVER = 1e300  # "no surfacing time yet"


#: what a drifter's controller tells its neighbours (FMU outputs, one per field): a field's
#: name and its value before the first step
_ONE_WAVE = (
    ("alpha_hat", 0.0), ("k_hat", 0.0), ("omega_hat", 0.0), ("phi_hat", 0.0),
    ("has_estimate", 0.0), ("estimated_L", 0.0), ("estimated_R", 0.0),
    ("ready_L", 0.0), ("ready_R", 0.0), ("count_L", 0.0), ("count_R", 0.0),
    ("t_surface", NEVER), ("phase", ESTIMATE),
    # SUMS_L: consensus.SUM_TERMS summed from the left end to here
    ("n_est_L", 0.0), ("sum_alpha_L", 0.0), ("sum_k_L", 0.0), ("sum_omega_L", 0.0),
    ("sum_cos_phi_L", 0.0), ("sum_sin_phi_L", 0.0),
    # SUMS_R: the same from the right end
    ("n_est_R", 0.0), ("sum_alpha_R", 0.0), ("sum_k_R", 0.0), ("sum_omega_R", 0.0),
    ("sum_cos_phi_R", 0.0), ("sum_sin_phi_R", 0.0),
)
#: the consensus sums of waves 2, 3, 4 of a K-wave estimate (docs/multiwave.md), from the left
#: end and from the right end; wired only in missions that estimate several waves
WAVE_SUMS = tuple(f"{term}_{end}" for end in "LR" for term in WAVE_TERMS)
# one dataclass made at once: making one costs ~0.6 ms, in every copy of the model (the master's
# and each FMU's)
Broadcast = make_dataclass("Broadcast", [(name, float, start) for name, start in _ONE_WAVE]
                           + [(name, float, 0.0) for name in WAVE_SUMS])
Broadcast.__doc__ = "What a drifter's controller tells its neighbours (FMU outputs, one per field)."
Broadcast.__module__ = __name__  # found by pickle (the FMU state holds broadcasts)

BROADCAST = tuple(f.name for f in fields(Broadcast))  #: the broadcast's signals, in order
