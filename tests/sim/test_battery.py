"""The battery and power model: momentum theory by hand, the presets against their makers' flight times,
discharge bookkeeping, and the failsafe levels as PX4 / ArduPilot define them."""

import numpy as np
import pytest

from leafnbv.flight.battery import BatteryMonitor, FailsafeParams, thrust_axes
from leafnbv.sim.battery import (BatteryParams, Charge, discharge, electrical_power, energy_model,
                                 hover_endurance_s)
from leafnbv.sim.vehicles import preset


def test_hover_power_is_momentum_theory_over_figure_of_merit_and_efficiency():
    m = energy_model(preset("hummingbird"))
    v, pw = m.vehicle, m.power
    t = v.mass * 9.81 / 4  # N per rotor
    ideal = 4 * t ** 1.5 / np.sqrt(2 * 1.225 * np.pi * v.rotor_radius ** 2)  # W, T^1.5 / sqrt(2 rho A)
    assert m.hover_power == pytest.approx(ideal / (pw.figure_of_merit * pw.motor_efficiency) + pw.avionics_w, rel=1e-3)


def test_forward_flight_lowers_induced_power_and_climb_adds_thrust_times_speed():
    m = energy_model(preset("hummingbird"))
    w = np.full((1, 4), m.vehicle.hover_speed)
    up = np.array([[0.0, 0.0, 1.0]])
    hover = m.electrical_power(w)[0]
    fwd = m.electrical_power(w, np.array([[3.0, 0.0, 0.0]]), up)[0]
    climb = m.electrical_power(w, np.array([[0.0, 0.0, 0.5]]), up)[0]
    assert fwd < hover
    assert climb - hover == pytest.approx(m.vehicle.mass * 9.81 * 0.5 / m.power.motor_efficiency, rel=1e-6)
    # at the mission's 0.5 m/s travel, level flight draws within 1 % of hover (the planner's cost model)
    assert m.electrical_power(w, np.array([[0.5, 0.0, 0.0]]), up)[0] == pytest.approx(hover, rel=0.01)


@pytest.mark.parametrize("name, maker_min", [("crazyflie", 7.0), ("hummingbird", 20.0)])
def test_hover_endurance_matches_the_makers_flight_time(name, maker_min):
    """Bitcraze: up to 7 min; AscTec: up to 20 min. To PX4's 15 % low threshold we land within 15 % of them."""
    m = energy_model(preset(name))
    to_low = hover_endurance_s(m, 0.15) / 60
    assert to_low == pytest.approx(maker_min, rel=0.15)
    assert hover_endurance_s(m) > hover_endurance_s(m, 0.15)


def test_discharge_counts_charge_and_energy():
    b = BatteryParams(cells=1, capacity_ah=1.0, internal_resistance=0.0, soc=(0.0, 1.0), ocv_per_cell=(4.0, 4.0))
    end, soc, volts, amps = discharge(Charge(), np.full(36, 40.0), np.full(36, 100.0), b)  # 40 W for 1 h at 4 V
    assert amps == pytest.approx(np.full(36, 10.0)) and end.drawn_wh == pytest.approx(40.0)
    assert end.drawn_ah == pytest.approx(10.0) and end.soc == pytest.approx(1.0 - 10.0)
    assert b.energy_wh == pytest.approx(4.0)
    # with internal resistance the same power takes more current at a lower terminal voltage
    r = BatteryParams(cells=1, capacity_ah=1.0, internal_resistance=0.1, soc=(0.0, 1.0), ocv_per_cell=(4.0, 4.0))
    _, _, v2, a2 = discharge(Charge(), np.array([10.0]), np.array([1.0]), r)
    assert a2[0] > 2.5 and v2[0] * a2[0] == pytest.approx(10.0)


def test_capacity_override_and_unknown_vehicle():
    assert energy_model(preset("crazyflie"), 0.5).battery.capacity_ah == 0.5
    with pytest.raises(ValueError, match="no battery model"):
        energy_model(preset("crazyflie").__class__(**{**preset("crazyflie").__dict__, "name": "x"}))


def test_thrust_axis_of_a_level_and_a_rolled_body():
    q_level = np.array([[0.0, 0.0, 0.0, 1.0]])
    s = np.sin(np.pi / 4)
    q_roll90 = np.array([[s, 0.0, 0.0, s]])  # 90 deg about x: body z points along -y
    assert thrust_axes(q_level) == pytest.approx(np.array([[0.0, 0.0, 1.0]]))
    assert thrust_axes(q_roll90) == pytest.approx(np.array([[0.0, -1.0, 0.0]]), abs=1e-12)


def _monitor(ocv=(4.0, 4.0), **fs):
    b = BatteryParams(cells=1, capacity_ah=1.0, internal_resistance=0.0, soc=(0.0, 1.0), ocv_per_cell=ocv)
    m = energy_model(preset("crazyflie"))
    return BatteryMonitor(m.__class__(m.vehicle, b, m.power), FailsafeParams(**fs))


def test_failsafe_levels_rise_at_px4_thresholds_and_latch():
    mon = _monitor()
    t = np.arange(1, 101, dtype=float)
    mon.draw(t, np.full(100, 115.2), np.ones(100))  # 0.8 Ah at 4 V: soc 0.2
    assert mon.level == 0 and mon.soc == pytest.approx(0.2)
    mon.draw(t + 100, np.full(100, 11.52), np.ones(100))  # to 0.12 at 0.0008 per s: low (0.15) after 62.5 s
    assert mon.level == 1 and mon.level_time == pytest.approx(163.0) and mon.failsafe.action(1) == "rtl"
    mon.draw(t + 200, np.full(100, 11.52), np.ones(100))  # to 0.04: critical (0.07)
    assert mon.level == 2 and mon.failsafe.action(2) == "land"
    assert mon.history[-1][1] == pytest.approx(mon.soc) and mon.remaining_pct == round(100 * mon.soc)


def test_voltage_failsafe_waits_for_the_low_timer():
    mon = _monitor(ocv=(3.0, 4.2), low_volt=4.1, low_timer=10.0, low_soc=0.0, critical_soc=0.0)
    mon.draw(np.arange(1.0, 8.0), np.full(7, 300.0), np.ones(7))  # ~75 A: below 4.1 V after about 4 s
    assert mon.volts < 4.1 and mon.level == 0  # below, but not yet for 10 s
    mon.draw(np.arange(8.0, 28.0), np.full(20, 300.0), np.ones(20))
    assert mon.level == 1 and 14.0 <= mon.level_time <= 16.0


@pytest.mark.parametrize("name", ["hummingbird", "crazyflie"])
def test_one_sample_paths_give_the_array_paths_bits(name):
    """A vehicle draws every physics step through the float forms; they must be the array forms exactly."""
    from leafnbv.sim.battery import discharge_one, electrical_power_one

    m = energy_model(preset(name))
    rng = np.random.default_rng(3)
    for _ in range(300):
        w = m.vehicle.hover_speed * rng.uniform(0.5, 1.5, 4)
        vel, axis = rng.normal(0, 2, 3), rng.normal(0, 1, 3)
        axis /= np.linalg.norm(axis)
        assert electrical_power_one(w, m.vehicle, m.power, vel, axis) == m.electrical_power(w, vel, axis)[0]
        assert electrical_power_one(w, m.vehicle, m.power) == m.electrical_power(w)[0]
        start = Charge(rng.uniform(-0.05, 1.05), rng.uniform(0, 1), rng.uniform(0, 10))
        p, dt = rng.uniform(0, 400), rng.uniform(1e-4, 0.5)
        end, *rest = discharge(start, np.array([p]), np.array([dt]), m.battery)
        end1, *rest1 = discharge_one(start, p, dt, m.battery)
        assert end1 == end and rest1 == [float(x[0]) for x in rest]


@pytest.mark.parametrize("fs", [FailsafeParams(), FailsafeParams(low_volt=11.2, critical_volt=10.9, low_timer=0.5)],
                         ids=["soc", "volts"])
def test_drawing_one_step_at_a_time_is_the_same_as_drawing_arrays_of_one(fs):
    m = energy_model(preset("hummingbird"))
    a, b = BatteryMonitor(m, fs, Charge(0.2)), BatteryMonitor(m, fs, Charge(0.2))
    rng = np.random.default_rng(1)
    t = 0.0
    for _ in range(4000):
        dt, p = 1 / 240, rng.uniform(100, 2000)
        t += dt
        a.draw(np.array([t]), np.array([p]), np.array([dt]))
        b.draw_one(t, p, dt)
    assert a.level == 2 and b.level == a.level and b.level_time == a.level_time
    assert (b.charge, b.volts, b.amps, b.t) == (a.charge, a.volts, a.amps, a.t)
    assert b.history == a.history and len(a.history) > 100
