"""The companion's reading of its telemetry, without a link: a chain's reference, its sample times, the
settle rule and the flight's log."""

import numpy as np
import pytest

from leafnbv.flight.fly import FlyParams
from leafnbv.flight.mavlink.companion_telemetry import chain_reference, is_settled, sample_times, telemetry_log
from leafnbv.flight.trajectory import Waypoint, plan_leg

A, B, C = (Waypoint(np.array(p, float)) for p in ([0, 0, 1], [0.5, 0, 1], [0.5, 0.4, 1.2]))


def test_a_chain_reference_runs_through_its_legs_in_order():
    legs = [plan_leg(A, B), plan_leg(B, C)]
    ref, total = chain_reference(legs)
    assert total == pytest.approx(legs[0].duration + legs[1].duration)
    np.testing.assert_allclose(ref(0.0)[0], A.position, atol=1e-9)
    np.testing.assert_allclose(ref(legs[0].duration)[0], B.position, atol=1e-6)  # the first leg's end
    np.testing.assert_allclose(ref(legs[0].duration + 0.1)[0], legs[1].at(0.1)[0])  # on the second leg's clock
    np.testing.assert_allclose(ref(total)[0], C.position, atol=1e-6)


def test_samples_every_step_and_at_the_end():
    assert sample_times(0.05, 0.02) == pytest.approx([0.0, 0.02, 0.04, 0.05])
    assert sample_times(0.04, 0.02) == pytest.approx([0.0, 0.02, 0.04])  # no repeat of an end on the grid
    assert sample_times(0.0, 0.02) == [0.0]


def _reports(ts, positions, velocities):
    return [(float(t), np.asarray(p, float), np.asarray(v, float)) for t, p, v in zip(ts, positions, velocities)]


def test_settled_needs_the_dwell_within_tolerance_and_the_reference_ended():
    fp, target = FlyParams(), np.array([1.0, 0.0, 1.0])
    ts = np.arange(0.0, 2.0, 0.02)
    at_rest = _reports(ts, [target] * len(ts), [np.zeros(3)] * len(ts))
    assert is_settled(at_rest, target, -1.0, 0.0, need=0.5, fp=fp)
    assert not is_settled(at_rest, target, -1.0, 0.0, need=2.5, fp=fp)  # not held long enough
    assert not is_settled(at_rest, target + [0.05, 0, 0], -1.0, 0.0, need=0.5, fp=fp)  # 5 cm off
    assert not is_settled(at_rest, target, -1.0, min_time=5.0, need=0.5, fp=fp)  # too early
    # within tolerance from the start, but its first move is at 0.5 s and its reference lasts 1.2 s: steady
    # from 1.7 s only, 0.28 s before the last report
    moved = [(t, q + ([0.001, 0, 0] if t >= 0.5 else 0.0), v) for t, q, v in at_rest]
    assert is_settled(moved, target, -1.0, 0.0, need=0.25, fp=fp, reference_s=1.2)
    assert not is_settled(moved, target, -1.0, 0.0, need=0.3, fp=fp, reference_s=1.2)


def test_the_log_measures_the_reported_path_against_the_reference_from_the_first_move():
    leg = plan_leg(A, B)
    ref, total = chain_reference([leg])
    ts = np.round(np.arange(0.0, total + 1.0, 0.02), 4)
    start = 0.4  # the vehicle sits for 0.4 s, then flies the reference exactly
    pos = [ref(min(max(t - start + 0.02, 0.0), total))[0] if t >= start else A.position for t in ts]
    vel = [ref(min(max(t - start + 0.02, 0.0), total))[1] if t >= start else np.zeros(3) for t in ts]
    reports = _reports(ts, pos, vel)
    reports.insert(10, reports[10])  # a report received twice counts once
    log = telemetry_log(reports, [], [leg], ref, total, 0.02, t_begin=-1.0)
    assert len(log.t) == len(ts)
    assert log.legs[0].flown_length == pytest.approx(np.linalg.norm(np.diff(np.array(pos), axis=0), axis=1).sum())
    assert log.legs[0].flown_length == pytest.approx(0.5, abs=2e-3)
    assert log.tracking_error.max() < 1e-9  # the reference laid on the vehicle's clock from its first move
    assert np.all(log.quat_xyzw == [0, 0, 0, 1.0])  # no attitude reports: level
    late = telemetry_log(reports, [], [leg], ref, total, 0.02, t_begin=float(ts[-5]))
    assert len(late.t) == 4  # only what came after t_begin
