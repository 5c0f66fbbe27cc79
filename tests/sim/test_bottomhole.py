"""The angle-domain profile: reads the previous pass, writes the swept cells."""

import math

import numpy as np
import pytest

from drill_env.sim.bottomhole import flush, new_profile, read_surface, sweep

P = 2 * math.pi / 3
NC = 256
DPHI = P / NC


def helix_drive(prof, meta, th0, th1, x_of, n=50):
    ths = np.linspace(th0, th1, n + 1)
    for a, b in zip(ths[:-1], ths[1:]):
        assert sweep(prof, meta, a, x_of(a), b, x_of(b), P)


def test_flat_profile_reads_flat():
    prof, meta = new_profile(NC, 1.25)
    for th in (0.0, 0.3, 2.0, 100.7, -3.0):
        s, sp = read_surface(prof, th, P)
        assert s == 1.25 and sp == 0.0


def test_steady_helix_gives_advance_per_blade_pass():
    # the bit descends 1 mm per radian: the blade reads the surface one spacing P back
    prof, meta = new_profile(NC, -10.0)
    x_of = lambda th: 1e-3 * th
    th = 0.0
    for th_next in np.linspace(3 * P, 3.9 * P, 7):
        helix_drive(prof, meta, th, th_next, x_of, n=300)
        th = th_next
        s, sp = read_surface(prof, th, P)
        assert x_of(th) - s == pytest.approx(1e-3 * P, rel=1e-9)
        assert sp == pytest.approx(1e-3, rel=1e-6)


def test_no_sweep_no_change_and_constant_depth_in_a_stick():
    prof, meta = new_profile(NC, 0.0)
    helix_drive(prof, meta, 0.0, 1.7 * P, lambda th: 1e-3 * th, n=200)
    before = prof.copy(), meta.copy()
    s0, _ = read_surface(prof, 1.7 * P, P)
    # a stick: the bit angle creeps inside one cell while the bit presses down
    assert sweep(prof, meta, 1.7 * P, 1e-3 * 1.7 * P, 1.7 * P + 1e-9, 1e-3 * 1.7 * P + 1e-6, P)
    np.testing.assert_array_equal(prof, before[0])
    np.testing.assert_array_equal(meta, before[1])
    assert read_surface(prof, 1.7 * P, P)[0] == s0


def test_off_bottom_leaves_surface_unchanged():
    prof, meta = new_profile(NC, 0.0)
    helix_drive(prof, meta, 0.0, 2 * P, lambda th: 1e-3 * th, n=200)
    flush(prof, meta)  # commit the cut made just before lift-off
    snapshot = prof.copy()
    # the bit lifted 5 mm above the rock for a whole revolution: deepest cut is kept
    helix_drive(prof, meta, 2 * P, 5 * P, lambda th: 1e-3 * 2 * P - 5e-3, n=300)
    np.testing.assert_array_equal(prof, snapshot)


def test_deeper_cut_is_written():
    prof, meta = new_profile(NC, 0.0)
    helix_drive(prof, meta, 0.0, 1.5 * P, lambda th: 2e-3, n=100)
    assert np.all(prof >= 0.0)
    assert np.isclose(prof, 2e-3).sum() >= NC - 2  # all but the pending cell(s)


def test_pending_cell_keeps_previous_pass_for_interpolation():
    prof, meta = new_profile(NC, 0.0)
    # previous pass: flat at 0; current pass 1 mm deeper; reading just ahead of the blade
    helix_drive(prof, meta, 0.0, P + 10.5 * DPHI, lambda th: 0.0 if th < P else 1e-3, n=400)
    s, _ = read_surface(prof, P + 10.7 * DPHI, P)
    assert s == 0.0  # both neighbouring cells still hold the previous pass


def test_oversized_step_is_refused():
    prof, meta = new_profile(NC, 0.0)
    assert not sweep(prof, meta, 0.0, 0.0, 0.6 * P, 0.0, P)


def test_backward_rotation_rewrites_only_deeper():
    prof, meta = new_profile(NC, 0.0)
    helix_drive(prof, meta, 0.0, P, lambda th: 1e-3, n=100)
    helix_drive(prof, meta, P, 0.5 * P, lambda th: 0.5e-3, n=50)  # backward, shallower
    assert prof.min() >= 0.0 and np.isclose(prof, 1e-3).sum() >= NC - 2


def test_too_few_cells():
    with pytest.raises(ValueError):
        new_profile(4, 0.0)
