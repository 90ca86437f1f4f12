"""FASTSim 3 as a cross-check of our plant's road load: the same chassis driving the same trace (our
data/cycles/*.csv fed to FASTSim as its Cycle) must ask the wheels for the same tractive energy, its positive part
and its negative part, over UDDS, HWFET and WLTC Class 3b.

What differs between the two, and so the tolerances:

- Our plant is forward: a PI driver follows the trace (RMSSE 0.2-0.3 km/h, every point within 2 mph) and the car
  covers 0.01-0.2 % more distance than the trace; FASTSim follows the trace exactly (it checks that its vehicle
  met it).
- Time: FASTSim takes 1 s steps and evaluates the road load at the step's mean speed; our plant integrates at
  0.1 s explicit-Euler sub-steps with the road load at each sub-step's start. Over these traces the drag of the two
  quadratures differs by under 0.01 %.
- Sign split: FASTSim's tractive power is summed by sign over its 1 s steps; ours is the work at the wheels
  (kinetic energy gained plus road-load work, from the plant's energy ledger) of each 1 s step, summed by sign.
  A step where the car both accelerates and brakes nets out the same way in both.
- Air density: FASTSim 3.1.0's drag uses 1.1728 kg/m³ (measured from its drag power), ours 1.2: FASTSim's drag
  coefficient is scaled so that the two drag forces are equal (bench/fastsim_peer.py).

Measured (2026-12-24): positive part within 0.31 %, negative part within 1.0 %. The driver's small corrections
around the trace (accelerate, then ease off) add to both parts; they are a larger share of the smaller negative
part. Tolerances: 1 % on the positive part, 2.5 % on the negative part (about 2.5 times the largest difference).
"""

import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))

import fastsim_peer  # noqa: E402

import hevsim  # noqa: E402

CYCLES = [("udds", "udds"), ("hwfet", "hwfet"), ("wltc_class3b", "wltc")]


@pytest.fixture(scope="module")
def matched():
    return fastsim_peer.matched_vehicle(calibration_cycle=fastsim_peer.cycle(ROOT / "data/cycles/hwfet.csv"))


def test_the_chassis_is_ours(matched):
    veh, rho = matched
    c = veh.to_dict()["chassis"]
    assert c["frontal_area_square_meters"] == 2.2 and c["wheel_rr_coef"] == 0.009
    assert c["wheel_radius_meters"] == 0.31 and c["wheel_inertia_kilogram_square_meters"] == 0.0
    assert veh.to_dict()["mass_kilograms"] == 1636.0
    # the drag force rho Cd A / 2 is ours
    assert c["drag_coef"] * rho == pytest.approx(0.30 * 1.2, rel=1e-12)
    assert 1.1 < rho < 1.25


@pytest.mark.parametrize("csv_name,ours", CYCLES)
def test_tractive_energy_agrees_with_fastsim(matched, csv_name, ours):
    veh, _ = matched
    h = fastsim_peer.history(veh.copy(), fastsim_peer.cycle(ROOT / "data/cycles" / f"{csv_name}.csv"))
    assert h["cyc_met_overall"][-1] is True and h["mass_kilograms"][-1] == 1636.0
    fs_pos, fs_neg = fastsim_peer.tractive_energy(h)
    env = hevsim.HevEnv(ours, action_space="continuous", track_energy=True)
    info = hevsim.run_policy(env, lambda obs: np.array([0.0]))
    assert info["trace_followed"]
    pos, neg = info["tractive_positive_j"], info["tractive_negative_j"]
    print(f"{csv_name}: positive ours {pos / 1e6:.4f} MJ, FASTSim {fs_pos / 1e6:.4f} MJ ({pos / fs_pos - 1:+.3%}); "
          f"negative ours {neg / 1e6:.4f} MJ, FASTSim {fs_neg / 1e6:.4f} MJ ({neg / fs_neg - 1:+.3%}); "
          f"distance ours {info['distance_m']:.1f} m, FASTSim {h['dist_meters'][-1]:.1f} m")
    assert pos == pytest.approx(fs_pos, rel=0.01)
    assert neg == pytest.approx(fs_neg, rel=0.025)
    assert info["distance_m"] == pytest.approx(h["dist_meters"][-1], rel=0.003)


def test_the_hev_peer_runs():
    r = fastsim_peer.hev_walk(ROOT / "data/cycles/udds.csv", runs=1, warmup=0)
    assert r["cycle_met"] and r["steps"] == 1369 and 11_900 < r["distance_m"] < 12_100
    assert len(r["walks_s"]) == 1 and r["walks_s"][0] > 0
