"""Tests for drill_env.sim.metrics (analytic cases, validation, properties)."""

import doctest
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drill_env.sim.metrics as metrics_module
from drill_env.sim.metrics import (energy_per_metre, mean_rop, mechanical_specific_energy,
                                   off_bottom_fraction, oscillation_period, rms_deviation,
                                   smoothness_index, stick_fraction, stick_mask, stick_onsets,
                                   stick_slip_period, stick_slip_severity, summary, to_jsonable,
                                   window_mask)

WD = 10.0  # rad/s
VD = 0.01  # m/s


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def sawtooth(ts=0.4, tslip=0.6, n_periods=5, dt=1e-4, wd=WD):
    """Stick for ts (w = 0), then a half-sine slip peaking at 2*wd for tslip."""
    period = ts + tslip
    t = np.linspace(0.0, n_periods * period, int(round(n_periods * period / dt)) + 1)
    tau = np.mod(t, period)
    w = np.where(tau < ts, 0.0,
                 2.0 * wd * np.sin(np.pi * np.clip(tau - ts, 0.0, tslip) / tslip))
    w = np.maximum(w, 0.0)
    return t, w, period


# ---------------------------------------------------------------------------
# window_mask
# ---------------------------------------------------------------------------

def test_window_mask_closed_interval_and_defaults():
    t = np.arange(6.0)
    assert window_mask(t).all()
    assert window_mask(t, t0=1.0, t1=3.0).tolist() == [False, True, True, True, False, False]
    assert window_mask(t, t0=2.5).tolist() == [False, False, False, True, True, True]
    assert window_mask(t, t1=0.5).tolist() == [True, False, False, False, False, False]
    assert window_mask(t, t0=10.0).sum() == 0
    assert window_mask(t).dtype == bool


# ---------------------------------------------------------------------------
# smoothness index / rms deviation
# ---------------------------------------------------------------------------

def test_si_constant_deviation_equals_deviation():
    t = np.linspace(0.0, 3.0, 301)
    d = 0.2
    w = np.full_like(t, WD * (1 - d))
    v = np.full_like(t, VD * (1 + d))
    for alpha in (0.0, 0.3, 0.5, 1.0):
        assert smoothness_index(t, w, v, WD, VD, alpha=alpha) == pytest.approx(d, rel=1e-12)


def test_si_zero_at_setpoint():
    t = np.linspace(0.0, 1.0, 11)
    assert smoothness_index(t, np.full(11, WD), np.full(11, VD), WD, VD) == 0.0


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 1.0])
def test_si_sinusoid(alpha):
    a = 0.3
    t = np.linspace(0.0, 4.0, 40001)  # 8 full periods of 0.5 s
    w = WD * (1.0 + a * np.sin(2 * np.pi * t / 0.5))
    v = np.full_like(t, VD)
    si = smoothness_index(t, w, v, WD, VD, alpha=alpha)
    assert si == pytest.approx(math.sqrt(alpha) * a / math.sqrt(2.0), abs=1e-3)


def test_si_alpha_selects_one_term():
    t = np.linspace(0.0, 2.0, 2001)
    w = WD * (1.0 + 0.4 * np.sin(2 * np.pi * t))
    v = VD * (1.0 - 0.1 * np.cos(2 * np.pi * 3 * t))
    assert smoothness_index(t, w, v, WD, VD, alpha=1.0) == pytest.approx(
        rms_deviation(t, w, WD), rel=1e-12)
    assert smoothness_index(t, w, v, WD, VD, alpha=0.0) == pytest.approx(
        rms_deviation(t, v, VD), rel=1e-12)
    # the torsional term dominates: with alpha=1 SI is far larger than alpha=0
    assert smoothness_index(t, w, v, WD, VD, alpha=1.0) > 3 * smoothness_index(
        t, w, v, WD, VD, alpha=0.0)


def test_rms_deviation_sinusoid():
    t = np.linspace(0.0, 1.0, 10001)
    x = 2.0 * (1.0 + 0.5 * np.sin(2 * np.pi * 4 * t))
    assert rms_deviation(t, x, 2.0) == pytest.approx(0.5 / math.sqrt(2), abs=1e-4)


def test_si_nonuniform_grid_matches_uniform():
    rng = np.random.default_rng(0)
    n = 20001
    tu = np.linspace(0.0, 4.0, n)
    tn = np.sort(rng.uniform(0.0, 4.0, n - 2))
    tn = np.concatenate([[0.0], tn, [4.0]])
    tn = np.unique(tn)

    def sig(t):
        w = WD * (1.0 + 0.3 * np.sin(2 * np.pi * t) + 0.1 * np.cos(2 * np.pi * 2.5 * t))
        v = VD * (1.0 - 0.2 * np.sin(2 * np.pi * 1.5 * t))
        return w, v

    si_u = smoothness_index(tu, *sig(tu), WD, VD, alpha=0.7)
    si_n = smoothness_index(tn, *sig(tn), WD, VD, alpha=0.7)
    assert si_n == pytest.approx(si_u, abs=1e-4)
    # a naive sample mean on the clustered grid would be biased; make the grid
    # strongly non-uniform and check the trapezoid weighting still agrees
    tc = np.concatenate([np.linspace(0.0, 1.0, 20001), np.linspace(1.0, 4.0, 3001)[1:]])
    si_c = smoothness_index(tc, *sig(tc), WD, VD, alpha=0.7)
    assert si_c == pytest.approx(si_u, abs=1e-4)
    wc, vc = sig(tc)
    naive = math.sqrt(np.mean(0.7 * (1 - wc / WD) ** 2 + 0.3 * (1 - vc / VD) ** 2))
    assert abs(naive - si_u) > 1e-3  # confirms the check above is meaningful


def test_window_selection_si_and_rms():
    t = np.linspace(0.0, 10.0, 1001)
    w = np.where(t < 5.0, WD * 0.9, WD * 0.5)
    v = np.full_like(t, VD)
    assert rms_deviation(t, w, WD, t0=0.0, t1=4.9) == pytest.approx(0.1, rel=1e-12)
    assert rms_deviation(t, w, WD, t0=5.0) == pytest.approx(0.5, rel=1e-12)
    assert smoothness_index(t, w, v, WD, VD, alpha=1.0, t0=6.0, t1=9.0) == pytest.approx(
        0.5, rel=1e-12)
    whole = rms_deviation(t, w, WD)
    assert 0.1 < whole < 0.5


# ---------------------------------------------------------------------------
# stick metrics
# ---------------------------------------------------------------------------

def test_stick_mask_threshold():
    w = np.array([0.0, 1e-5, 0.099, 0.1, 0.5, 10.0, -0.2])
    assert stick_mask(w, WD).tolist() == [True, True, True, False, False, False, True]
    assert stick_mask(w, WD, threshold=0.05).tolist() == [
        True, True, True, True, False, False, True]


def test_stick_onsets_interpolated():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    # threshold 0.1 rad/s: 10 -> 0 crosses at 0.99; 0.2 -> 0 crosses at 3.5
    w = np.array([10.0, 0.0, 0.0, 0.2, 0.0, 5.0])
    on = stick_onsets(t, w, WD)
    np.testing.assert_allclose(on, [0.99, 3.5], rtol=0, atol=1e-12)
    assert stick_slip_period(t, w, WD) == pytest.approx(3.5 - 0.99, abs=1e-12)


def test_stick_onsets_not_counted_when_window_starts_stuck():
    t = np.arange(5.0)
    w = np.array([0.0, 0.0, 10.0, 10.0, 10.0])
    assert stick_onsets(t, w, WD).size == 0
    assert math.isnan(stick_slip_period(t, w, WD))


def test_sawtooth_stick_fraction_period_and_ssi():
    ts, tslip = 0.4, 0.6
    t, w, period = sawtooth(ts, tslip)
    # the half-sine is below 1 % of wd for tslip*asin(0.005)/pi at each end
    extra = 2.0 * tslip * math.asin(0.01 / 2.0) / math.pi
    expected_frac = (ts + extra) / period
    assert stick_fraction(t, w, WD) == pytest.approx(expected_frac, abs=2e-4)
    assert stick_slip_period(t, w, WD) == pytest.approx(period, abs=1e-6)
    on = stick_onsets(t, w, WD)
    assert on.size == 5
    np.testing.assert_allclose(on, np.arange(1, 6) * period - extra / 2, atol=1e-6)
    mean = 2.0 * WD * (2.0 / math.pi) * tslip / period
    assert stick_slip_severity(t, w) == pytest.approx(2.0 * WD / (2.0 * mean), rel=1e-5)
    assert stick_slip_severity(t, w) == pytest.approx(math.pi * period / (4 * tslip), rel=1e-5)


def test_stick_fraction_known_step_and_window():
    t = np.linspace(0.0, 10.0, 10001)
    w = np.where((t >= 2.0) & (t < 5.0), 1e-5, WD)
    assert stick_fraction(t, w, WD) == pytest.approx(0.3, abs=2e-3 / 10 + 1e-9)
    assert stick_fraction(t, w, WD, t0=2.0, t1=4.9) == pytest.approx(1.0)
    assert stick_fraction(t, w, WD, t0=6.0) == 0.0


def test_ssi_constant_and_sinusoid():
    t = np.linspace(0.0, 2.0, 20001)
    assert stick_slip_severity(t, np.full_like(t, 5.0)) == 0.0
    w = WD * (1.0 + 0.25 * np.sin(2 * np.pi * 2 * t))
    assert stick_slip_severity(t, w) == pytest.approx(0.25, rel=1e-6)


def test_no_stick_gives_nan_period():
    t = np.linspace(0.0, 5.0, 501)
    w = WD * (1.0 + 0.2 * np.sin(2 * np.pi * t))
    assert stick_onsets(t, w, WD).size == 0
    assert math.isnan(stick_slip_period(t, w, WD))
    assert stick_fraction(t, w, WD) == 0.0


# ---------------------------------------------------------------------------
# oscillation period
# ---------------------------------------------------------------------------

def test_oscillation_period_sinusoid_with_offset():
    t = np.linspace(0.0, 9.0, 90001)
    x = 7.0 + 0.5 * np.sin(2 * np.pi * t / 1.8 + 0.3)
    assert oscillation_period(t, x) == pytest.approx(1.8, abs=1e-5)
    assert oscillation_period(t, x, t0=1.0, t1=8.0) == pytest.approx(1.8, abs=1e-3)


def test_oscillation_period_nan_for_constant_or_single_cycle():
    t = np.linspace(0.0, 1.0, 101)
    assert math.isnan(oscillation_period(t, np.full_like(t, 3.0)))
    assert math.isnan(oscillation_period(t, np.cos(2 * np.pi * t)))  # one up-crossing


def test_oscillation_period_of_sawtooth_equals_stick_period():
    t, w, period = sawtooth()
    assert oscillation_period(t, w) == pytest.approx(period, abs=1e-6)


# ---------------------------------------------------------------------------
# off bottom, ROP, MSE, energy
# ---------------------------------------------------------------------------

def test_off_bottom_fraction_known_flag():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert off_bottom_fraction(t, [False, False, True, True, True]) == pytest.approx(0.625)
    assert off_bottom_fraction(t, np.zeros(5)) == 0.0
    assert off_bottom_fraction(t, np.ones(5, dtype=int)) == 1.0
    tf = np.linspace(0.0, 10.0, 10001)
    flag = (tf >= 2.0) & (tf < 5.0)
    assert off_bottom_fraction(tf, flag) == pytest.approx(0.3, abs=1e-3)
    assert off_bottom_fraction(tf, flag, t0=2.0, t1=4.5) == 1.0


def test_mean_rop_ramp_and_window():
    t = np.linspace(0.0, 20.0, 201)
    rate = 0.004
    x = 1500.0 + rate * t
    assert mean_rop(t, x) == pytest.approx(rate, rel=1e-9)
    x2 = 1500.0 + np.where(t < 10.0, 0.0, rate * (t - 10.0))
    assert mean_rop(t, x2, t1=9.9) == 0.0
    assert mean_rop(t, x2, t0=10.0) == pytest.approx(rate, rel=1e-9)
    assert mean_rop(t, x2) == pytest.approx(rate / 2, rel=1e-9)


def test_mse_constant_closed_form():
    t = np.linspace(0.0, 10.0, 101)
    c = np.ones_like(t)
    wob, tob, w, v, r = 1.2e5, 2.5e3, 12.0, 0.005, 0.1079
    x = 100.0 + v * t
    area = math.pi * r * r
    mse = mechanical_specific_energy(t, wob * c, tob * c, w * c, v * c, x, r)
    assert mse == pytest.approx(wob / area + tob * w / (area * v), rel=1e-10)
    e = energy_per_metre(t, wob * c, tob * c, w * c, v * c, x)
    assert e == pytest.approx(wob + tob * w / v, rel=1e-10)
    assert mse == pytest.approx(e / area, rel=1e-12)


def test_mse_time_varying_integral_form_and_window():
    t = np.linspace(0.0, 4.0, 40001)
    w = WD * (1.0 + 0.5 * np.sin(2 * np.pi * t))  # mean WD over whole periods
    tob = 1000.0 * np.ones_like(t)
    wob = np.zeros_like(t)
    v = np.full_like(t, VD)
    x = VD * t
    # work = TOB*WD*T, dx = VD*T
    assert energy_per_metre(t, wob, tob, w, v, x) == pytest.approx(
        1000.0 * WD / VD, rel=1e-6)
    assert energy_per_metre(t, wob, tob, w, v, x, t0=1.0, t1=3.0) == pytest.approx(
        1000.0 * WD / VD, rel=1e-6)


def test_mse_no_progress_is_inf():
    t = np.linspace(0.0, 1.0, 11)
    c = np.ones_like(t)
    assert mechanical_specific_energy(t, c, c, c, 0 * c, 5.0 * c, 0.1) == math.inf
    assert energy_per_metre(t, c, c, c, 0 * c, 5.0 - 0.1 * t) == math.inf


# ---------------------------------------------------------------------------
# summary / to_jsonable
# ---------------------------------------------------------------------------

SUMMARY_KEYS = {
    "si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "ssi", "stick_fraction",
    "stick_period_s", "max_bit_speed_ratio", "min_bit_speed_ratio",
    "off_bottom_fraction", "rop_mm_s", "mse_mpa", "energy_per_m_mj",
    "osc_period_s", "window_s",
}


def _run(t, w):
    n = t.size
    v_bit = np.full(n, VD) * (w > 0.01 * WD)
    v_a = np.full(n, VD) * (1.0 + 0.1 * np.sin(2 * np.pi * t))
    x_bit = 1000.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v_bit[1:] + v_bit[:-1])
                                                       * np.diff(t))])
    wob = np.full(n, 1e5)
    tob = np.full(n, 2e3)
    off = (t > t[-1] * 0.9).astype(int)
    return dict(t=t, w=w, v_a=v_a, v_bit=v_bit, x_bit=x_bit, wob=wob, tob=tob,
                off_bottom=off)


def test_summary_stick_slip_run():
    t, w, period = sawtooth(dt=5e-4)
    run = _run(t, w)
    s = summary(**run, wd=WD, vd=VD, bit_radius=0.1, alpha=0.5)
    assert set(s) == SUMMARY_KEYS
    assert all(type(v) is float for v in s.values())
    assert all(math.isfinite(v) for v in s.values())
    assert s["stick_period_s"] == pytest.approx(period, abs=1e-5)
    assert s["osc_period_s"] == pytest.approx(period, abs=1e-5)
    assert s["max_bit_speed_ratio"] == pytest.approx(2.0, rel=1e-6)
    assert s["min_bit_speed_ratio"] == 0.0
    assert s["window_s"] == pytest.approx(5 * period)
    assert s["off_bottom_fraction"] == pytest.approx(0.1, abs=1e-3)
    assert s["ssi"] == pytest.approx(stick_slip_severity(t, w))
    assert s["si_bha"] == pytest.approx(smoothness_index(t, w, run["v_a"], WD, VD))
    assert s["si_bit"] == pytest.approx(smoothness_index(t, w, run["v_bit"], WD, VD))
    assert s["rms_w"] == pytest.approx(rms_deviation(t, w, WD))
    assert s["rop_mm_s"] == pytest.approx(1e3 * mean_rop(t, run["x_bit"]))
    assert s["mse_mpa"] == pytest.approx(
        mechanical_specific_energy(t, run["wob"], run["tob"], w, run["v_bit"],
                                   run["x_bit"], 0.1) / 1e6)
    assert s["energy_per_m_mj"] == pytest.approx(
        energy_per_metre(t, run["wob"], run["tob"], w, run["v_bit"], run["x_bit"]) / 1e6)
    json.dumps(to_jsonable(s), allow_nan=False)


def test_summary_window_and_smooth_case_json():
    t = np.linspace(0.0, 10.0, 1001)
    c = np.ones_like(t)
    s = summary(t, WD * c, VD * c, VD * c, 1000.0 + VD * t, 1e5 * c, 1e3 * c,
                np.zeros(t.size, dtype=bool), WD, VD, 0.1, t0=2.0, t1=7.0)
    assert s["window_s"] == pytest.approx(5.0)
    assert s["si_bha"] == 0.0 and s["ssi"] == 0.0 and s["stick_fraction"] == 0.0
    assert s["rop_mm_s"] == pytest.approx(10.0)
    area = math.pi * 0.01
    assert s["mse_mpa"] == pytest.approx((1e5 / area + 1e3 * WD / (area * VD)) / 1e6)
    assert math.isnan(s["stick_period_s"]) and math.isnan(s["osc_period_s"])
    with pytest.raises(ValueError):
        json.dumps(s, allow_nan=False)
    j = to_jsonable(s)
    assert j["stick_period_s"] is None and j["osc_period_s"] is None
    assert j["rop_mm_s"] == s["rop_mm_s"]
    json.dumps(j, allow_nan=False)


def test_to_jsonable_replaces_nan_inf_and_numpy_scalars():
    d = {"a": np.float64(1.5), "b": float("nan"), "c": -math.inf, "d": np.int64(3),
         "e": "text", "f": None, "g": {"h": np.float32("inf")}, "i": [1.0, math.nan]}
    j = to_jsonable(d)
    assert j == {"a": 1.5, "b": None, "c": None, "d": 3, "e": "text", "f": None,
                 "g": {"h": None}, "i": [1.0, None]}
    assert type(j["a"]) is float and type(j["d"]) is int
    json.dumps(j, allow_nan=False)
    assert math.isnan(d["b"])  # input not modified


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------

_T = np.linspace(0.0, 1.0, 11)
_C = np.ones(11)
_NAN = _C.copy()
_NAN[3] = np.nan


def _mse(**kw):
    args = dict(t=_T, wob=_C, tob=_C, w=_C, v_bit=_C, x_bit=_T, bit_radius=0.1)
    args.update(kw)
    return mechanical_specific_energy(**args)


def _summary(**kw):
    args = dict(t=_T, w=_C * WD, v_a=_C * VD, v_bit=_C * VD, x_bit=_T * VD,
                wob=_C, tob=_C, off_bottom=0 * _C, wd=WD, vd=VD, bit_radius=0.1)
    args.update(kw)
    return summary(**args)


INVALID = {
    "length mismatch w": (lambda: smoothness_index(_T, _C[:-1], _C, 1.0, 1.0), "length"),
    "length mismatch v": (lambda: smoothness_index(_T, _C, _C[:5], 1.0, 1.0), "length"),
    "length mismatch x_bit": (lambda: mean_rop(_T, _T[:4]), "length"),
    "length mismatch flag": (lambda: off_bottom_fraction(_T, [0, 1]), "length"),
    "length mismatch mse": (lambda: _mse(tob=_C[:3]), "length"),
    "one sample in record": (lambda: rms_deviation([0.0], [1.0], 1.0), "fewer than 2"),
    "one sample in window": (lambda: rms_deviation(_T, _C, 1.0, t0=0.25, t1=0.35),
                             "fewer than 2"),
    "empty window": (lambda: mean_rop(_T, _T, t0=5.0), "fewer than 2"),
    "t0 > t1": (lambda: stick_fraction(_T, _C, 1.0, t0=0.8, t1=0.2), "t0"),
    "t0 > t1 mask": (lambda: window_mask(_T, t0=0.8, t1=0.2), "t0"),
    "t0 nan": (lambda: mean_rop(_T, _T, t0=float("nan")), "NaN"),
    "t 2-D": (lambda: window_mask(np.ones((2, 3))), "one-dimensional"),
    "t not increasing": (lambda: mean_rop([0.0, 1.0, 1.0, 2.0], [0, 1, 2, 3]), "increasing"),
    "t decreasing": (lambda: window_mask([2.0, 1.0]), "increasing"),
    "t nan": (lambda: window_mask([0.0, np.nan, 2.0]), "NaN"),
    "w nan": (lambda: smoothness_index(_T, _NAN, _C, 1.0, 1.0), "NaN"),
    "v nan": (lambda: smoothness_index(_T, _C, _NAN, 1.0, 1.0), "NaN"),
    "w inf": (lambda: stick_slip_severity(_T, _C * np.inf), "inf"),
    "x nan": (lambda: oscillation_period(_T, _NAN), "NaN"),
    "flag nan": (lambda: off_bottom_fraction(_T, _NAN), "NaN"),
    "mask w nan": (lambda: stick_mask(_NAN, 1.0), "NaN"),
    "onset w nan": (lambda: stick_onsets(_T, _NAN, 1.0), "NaN"),
    "mse tob nan": (lambda: _mse(tob=_NAN), "NaN"),
    "epm wob nan": (lambda: energy_per_metre(_T, _NAN, _C, _C, _C, _T), "NaN"),
    "non-numeric": (lambda: mean_rop(_T, ["a"] * 11), "numeric"),
    "wd zero": (lambda: smoothness_index(_T, _C, _C, 0.0, 1.0), "wd"),
    "vd negative": (lambda: smoothness_index(_T, _C, _C, 1.0, -1.0), "vd"),
    "wd nan": (lambda: smoothness_index(_T, _C, _C, float("nan"), 1.0), "wd"),
    "wd array": (lambda: smoothness_index(_T, _C, _C, _C, 1.0), "scalar"),
    "ref zero": (lambda: rms_deviation(_T, _C, 0.0), "ref"),
    "stick_mask wd": (lambda: stick_mask(_C, -1.0), "wd"),
    "stick_fraction wd": (lambda: stick_fraction(_T, _C, 0.0), "wd"),
    "stick_onsets wd": (lambda: stick_onsets(_T, _C, 0.0), "wd"),
    "stick_period wd": (lambda: stick_slip_period(_T, _C, -2.0), "wd"),
    "bit radius zero": (lambda: _mse(bit_radius=0.0), "bit_radius"),
    "alpha < 0": (lambda: smoothness_index(_T, _C, _C, 1.0, 1.0, alpha=-0.1), "alpha"),
    "alpha > 1": (lambda: smoothness_index(_T, _C, _C, 1.0, 1.0, alpha=1.5), "alpha"),
    "alpha nan": (lambda: smoothness_index(_T, _C, _C, 1.0, 1.0, alpha=np.nan), "alpha"),
    "threshold 0": (lambda: stick_mask(_C, 1.0, threshold=0.0), "threshold"),
    "threshold 1": (lambda: stick_fraction(_T, _C, 1.0, threshold=1.0), "threshold"),
    "ssi mean zero": (lambda: stick_slip_severity(_T, 0 * _C), "mean"),
    "ssi mean negative": (lambda: stick_slip_severity(_T, -_C), "mean"),
    "flag not 0/1": (lambda: off_bottom_fraction(_T, 2 * _C), "0/1"),
    "summary wd": (lambda: _summary(wd=0.0), "wd"),
    "summary alpha": (lambda: _summary(alpha=2.0), "alpha"),
    "summary threshold": (lambda: _summary(stick_threshold=-1.0), "threshold"),
    "summary radius": (lambda: _summary(bit_radius=-0.1), "bit_radius"),
    "summary mismatch": (lambda: _summary(tob=_C[:4]), "length"),
    "summary nan": (lambda: _summary(off_bottom=_NAN), "NaN"),
    "summary window": (lambda: _summary(t0=0.31, t1=0.39), "fewer than 2"),
    "summary ssi": (lambda: _summary(w=-_C), "mean"),
    "to_jsonable non-dict": (lambda: to_jsonable([1.0]), "dict"),
}


@pytest.mark.parametrize("case", sorted(INVALID))
def test_value_errors(case):
    fn, match = INVALID[case]
    with pytest.raises(ValueError, match=match):
        fn()


def test_summary_valid_baseline_for_validation_cases():
    # the validation cases above differ from this valid call by one argument
    s = _summary()
    assert s["si_bha"] == 0.0


# ---------------------------------------------------------------------------
# property test
# ---------------------------------------------------------------------------

_finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@st.composite
def _series(draw):
    n = draw(st.integers(min_value=2, max_value=40))
    dts = draw(st.lists(st.floats(min_value=1e-3, max_value=10.0), min_size=n - 1,
                        max_size=n - 1))
    t = np.concatenate([[draw(st.floats(min_value=-100.0, max_value=100.0))],
                        np.zeros(n - 1)])
    t[1:] = t[0] + np.cumsum(dts)
    w = np.array(draw(st.lists(_finite, min_size=n, max_size=n)))
    v = np.array(draw(st.lists(_finite, min_size=n, max_size=n)))
    return t, w, v


@settings(max_examples=150, deadline=None)
@given(series=_series(),
       wd=st.floats(min_value=1e-2, max_value=1e3),
       vd=st.floats(min_value=1e-3, max_value=1e2),
       alpha=st.floats(min_value=0.0, max_value=1.0),
       k=st.floats(min_value=1e-3, max_value=1e3))
def test_si_properties(series, wd, vd, alpha, k):
    t, w, v = series
    if not np.all(np.diff(t) > 0):  # rounding at large |t0| can merge samples
        return
    si = smoothness_index(t, w, v, wd, vd, alpha=alpha)
    assert si >= 0.0 and math.isfinite(si)
    # scale invariance: w and wd (and separately v and vd) scaled together
    assert smoothness_index(t, k * w, v, k * wd, vd, alpha=alpha) == pytest.approx(
        si, rel=1e-9, abs=1e-12)
    assert smoothness_index(t, w, k * v, wd, k * vd, alpha=alpha) == pytest.approx(
        si, rel=1e-9, abs=1e-12)
    # SI^2 is the alpha-weighted mix of the two rms^2 parts
    rw = rms_deviation(t, w, wd)
    rv = rms_deviation(t, v, vd)
    assert si ** 2 == pytest.approx(alpha * rw ** 2 + (1 - alpha) * rv ** 2,
                                    rel=1e-9, abs=1e-12)
    # the mix lies between the parts
    assert min(rw, rv) * (1 - 1e-9) - 1e-12 <= si <= max(rw, rv) * (1 + 1e-9) + 1e-12


# ---------------------------------------------------------------------------
# docstring examples
# ---------------------------------------------------------------------------

def test_docstring_examples_run():
    res = doctest.testmod(metrics_module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 10
    assert res.failed == 0
