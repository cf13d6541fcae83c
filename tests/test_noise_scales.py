"""The unit of ``[mission] noise`` is the true water's own scale: in a stratified column the largest
|fx|, |fz| and |dfx/dt| that the stratified ocean model produces (sampled here over depth and a
wave period, not read from the mode's arrays), in a uniform one the wave (1)'s formulas as they
are (docs/estimation.md, "Noise model")."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fmus.model import modes, sensors, stratification
from fmus.model.ocean import StratifiedWave
from orchestrator import mission, system

ROOT = Path(__file__).resolve().parents[1]
SEA = ROOT / "examples" / "sea"
STRATIFIED = (SEA / "shelf_thermocline.toml", ROOT / "examples" / "pycnocline.toml")
UNIFORM = (ROOT / "examples" / "fig2.toml", ROOT / "examples" / "two_waves.toml",
           ROOT / "examples" / "two_layer_estimated.toml")


def _ocean(m):
    """The water a stratified mission's ocean block computes (its own mode solve)."""
    w = m.wave
    return StratifiedWave(w.H, w.alpha, w.k, w.phi, m.coriolis_f,
                          profile=m.stratification.profile(w.H))


def _largest(ocean, signal, z, t):
    """max |signal| over heights z and times t at x = 0, and the bound on how far the column's
    true maximum can lie above the sampled one (|d signal/dz| times half the spacing of z)."""
    Z, T = np.meshgrid(z, t)
    fx, fz, _, dfx_dz, dfx_dt, _, dfz_dz, _ = ocean.flow_and_gradient(0.0 * Z, Z, T)
    # d(dfx/dt)/dz = -alpha omega W'' cos theta: over a period as large as omega |dfx/dz|
    value, slope = {"fx": (fx, dfx_dz), "fz": (fz, dfz_dz),
                    "dfx_dt": (dfx_dt, ocean.omega * dfx_dz)}[signal]
    j = np.unravel_index(np.argmax(np.abs(value)), value.shape)
    dz = float(np.max(np.diff(z)))
    return float(np.abs(value[j])), float(np.max(np.abs(slope))) * dz / 2, float(Z[j])


def _sampled(ocean, signal):
    """The largest |signal| of the ocean model: a 1 cm grid over the column, then a 1e-6 m grid
    around its largest sample; 64 instants of a period (they hold the quarter periods where sin
    and cos theta are +-1)."""
    t = np.arange(64) * (2 * math.pi / ocean.omega) / 64
    _, _, z0 = _largest(ocean, signal, np.linspace(-ocean.H, 0.0, int(ocean.H * 100) + 1), t)
    fine = np.clip(np.linspace(z0 - 0.01, z0 + 0.01, 20001), -ocean.H, 0.0)
    value, bound, _ = _largest(ocean, signal, fine, t)
    return value, bound


@pytest.mark.parametrize("path", STRATIFIED, ids=lambda p: p.stem)
def test_a_stratified_missions_scales_are_its_oceans_largest_flow(path):
    m = mission.load(path)
    ocean, scales = _ocean(m), system.flow_scales(m)
    assert ocean.omega == pytest.approx(m.wave.omega, rel=1e-6)  # the scales' omega: the mode's
    fx, fx_bound = _sampled(ocean, "fx")
    fz, fz_bound = _sampled(ocean, "fz")
    rate, rate_bound = _sampled(ocean, "dfx_dt")
    for name, value, bound in (("v", fx, fx_bound), ("fz", fz, fz_bound), ("a", rate, rate_bound)):
        # the sampled maximum is below the true one, by at most the bound (and rounding)
        assert value - 1e-12 * value <= scales[name] <= value + bound + 1e-12 * value, name
        assert bound < 1e-6 * value  # tight enough to tell the mode's nodes from its cubic
    # z: the height over which W changes by its whole amplitude at its steepest, max|W| / max|W'|
    assert scales["z"] == pytest.approx(fz / (abs(m.wave.k) * fx), rel=1e-6)
    assert scales["x"] == 1.0 / abs(m.wave.k)
    # not the uniform column's: on the thermocline the steepest W' is 21 % above pi / H
    uniform = sensors.signal_scales(m.wave.H, m.wave.alpha, m.wave.k, m.wave.omega)
    assert abs(scales["v"] / uniform["v"] - 1.0) > 0.05


@pytest.mark.parametrize("path", UNIFORM, ids=lambda p: p.stem)
def test_a_uniform_missions_scales_are_the_wave_1s_exactly(path):
    """[wave]'s formulas, bit for bit (one process): fig2, a superposition (its first wave) and
    a two-layer block (whose [wave] is the mode-1 equivalent)."""
    m = mission.load(path)
    w = m.wave
    expected = {"x": 1.0 / abs(w.k), "z": w.H / math.pi, "v": w.alpha * math.pi / w.H,
                "fz": w.alpha * abs(w.k), "a": w.omega * w.alpha * math.pi / w.H}
    assert system.flow_scales(m) == expected
    assert system.controller_settings(m, 0, 0).scales == tuple(expected[s]
                                                               for s in sensors.SIGNALS)


def test_uniform_n_through_the_mode_is_the_wave_1s_scales():
    """The stratified path reduces to the uniform one when N is uniform (to the solver's
    accuracy, docs/stratification.md: ~1e-8 at its grid)."""
    H, N, k = 100.0, 0.01, 2 * math.pi / 300
    mode = modes.Mode(stratification.Profile([-H, 0.0], [N * N, N * N], H), k)
    W, dW = mode.peaks()
    assert W == pytest.approx(1.0, rel=1e-6) and dW == pytest.approx(math.pi / H, rel=1e-6)
    uniform = sensors.signal_scales(H, 3.0, k, mode.omega)
    for name, value in sensors.signal_scales(H, 3.0, k, mode.omega, (W, dW)).items():
        assert value == pytest.approx(uniform[name], rel=1e-6), name


def test_the_settings_and_the_filter_read_the_same_scales():
    m = mission.load(SEA / "shelf_thermocline_sensing.toml")
    scales = system.flow_scales(m)
    s = system.controller_settings(m, 0, 0)
    assert s.scales == tuple(scales[name] for name in sensors.SIGNALS)
    assert s.nav_q_free == scales["v"] * scales["a"]  # a velocity of size v turning over 1/omega


def test_a_fleet_solves_its_columns_mode_once(monkeypatch):
    """controller_settings runs per drifter: 40 drifters must not solve 40 modes."""
    m = mission.load(SEA / "shelf_thermocline_sensing.toml")
    d0 = m.drifters[0]
    fleet = dataclasses.replace(m, drifters=tuple(dataclasses.replace(d0, x=d0.x + 5.0 * i)
                                                  for i in range(40)))
    solved = []

    class Counted(modes.Mode):
        def __init__(self, *args, **kwargs):
            solved.append(args)
            super().__init__(*args, **kwargs)

    system.column_peaks.cache_clear()
    monkeypatch.setattr(modes, "Mode", Counted)
    settings = [system.controller_settings(fleet, i, i) for i in range(40)]
    assert len(solved) == 1
    assert len({s.scales for s in settings}) == 1
