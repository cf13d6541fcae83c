"""The mission logic's ``revision`` changes whenever a flag or count of its broadcast (the
controller FMU's Integer and Boolean outputs) or its recover flag changes: the controller compares
those only when the revision moved (to tell a master by its discrete_revision), so a change the
logic did not announce would never reach a master that skips unchanged typed outputs.

Checked at every decision of whole missions of the monolithic reference (the same logic the
controller FMU runs), which go through every phase."""
import pathlib

import pytest

from fmus.model import autonomy, signals
from orchestrator import mission, monolithic

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
TYPED = tuple(s.name for s in signals.BROADCAST if s.type != signals.REAL)


def typed_values(logic) -> dict:
    b = logic.broadcast
    return {**{name: getattr(b, name) for name in TYPED}, "recover": logic.recover}


def run_watched(monkeypatch, name) -> set:
    """Run mission ``name``; every typed value that changed in a decision that left the revision
    as it was fails the test.  Returns the names of the values that changed at all."""
    changed = set()
    advance = autonomy.DrifterLogic.advance

    def watched(self, *args, **kwargs):
        revision, before = self.revision, typed_values(self)
        advance(self, *args, **kwargs)
        moved = {k for k, v in typed_values(self).items() if v != before[k]}
        assert not moved or self.revision != revision, f"unannounced change of {sorted(moved)}"
        changed.update(moved)

    monkeypatch.setattr(autonomy.DrifterLogic, "advance", watched)
    res = monolithic.simulate(mission.load(EXAMPLES / name, []))
    assert res.error is None
    return changed


def test_every_change_of_a_flag_or_count_is_announced(monkeypatch):
    """Fig. 2 (estimation, consensus, rendezvous, surfacing together): every flag and count
    the mission changes, and the phase and recover, each announced."""
    changed = run_watched(monkeypatch, "fig2.toml")
    assert changed >= {"has_estimate", "estimated_L", "estimated_R", "ready_L", "ready_R",
                       "count_L", "count_R", "phase", "n_est_L", "n_est_R", "recover"}


@pytest.mark.slow
@pytest.mark.parametrize("name, also", [("fig2_links.toml", set()),
                                        ("two_waves.toml", {"n_est2_L", "n_est2_R"})])
def test_every_change_is_announced_over_links_and_with_several_waves(monkeypatch, name, also):
    """Over acoustic links (latched readiness, the held schedule) and with two waves (the
    second wave's counts among the sums)."""
    changed = run_watched(monkeypatch, name)
    assert changed >= {"estimated_L", "ready_L", "phase", "recover", *also}
