"""FASTSim 3 (NREL's vehicle simulator, Rust core, PyPI `fastsim` 3.1.0) as a cross-check of our road load and as
a peer in `hevsim bench`.

FASTSim is backward-looking: at each 1 s step of the trace it computes the power the wheels need to follow it,
``m a v + drag + rolling (+ grade, + wheel inertia)`` at the step's mean speed, and asks the powertrain for it; our
plant is forward-looking (a PI driver on the speed error, 0.1 s explicit Euler sub-steps). With the same chassis and
the same trace both must ask the wheels for the same energy, which `tests/python/test_fastsim_peer.py` checks.

``matched_vehicle`` gives a FASTSim vehicle (any of its resources, default the conventional 2012 Ford Fusion, whose
130 kW engine follows every cycle we ship with our heavier chassis; the 2016 Prius misses WLTC Class 3b's
extra-high phase at 1636 kg) our chassis: mass 1636 kg, drag coefficient 0.30, frontal area 2.2 m², rolling
resistance 0.009, wheel radius 0.31 m and no rotating inertia (ours has none: the README's road load counts inertia
as the mass alone). FASTSim 3.1.0 evaluates the drag with an air density of its own (1.1728 kg/m³, whatever
`SimParams.f2_const_air_density` and the cycle's elevation say; measured from its drag power), ours with 1.2: the
drag coefficient given to FASTSim is scaled by the ratio, measured from a FASTSim run, so that its drag force
``rho * Cd * A / 2`` is ours.
"""

from __future__ import annotations

import csv
import time

import numpy as np

#: Our chassis (the README's plant table).
MASS_KG = 1636.0
DRAG_COEFFICIENT = 0.30
FRONTAL_AREA_M2 = 2.2
ROLLING_RESISTANCE = 0.009
WHEEL_RADIUS_M = 0.31
AIR_DENSITY = 1.2

CONVENTIONAL = "2012_Ford_Fusion.yaml"
HEV = "2016_TOYOTA_Prius_Two.yaml"


def cycle(path):
    """A FASTSim Cycle of one of our `time_s,speed_mps` CSV files (the same trace both simulators drive)."""
    import fastsim as fsim

    with open(path) as f:
        rows = list(csv.DictReader(f))
    return fsim.Cycle.from_dict(
        {
            "time_seconds": [float(r["time_s"]) for r in rows],
            "speed_meters_per_second": [float(r["speed_mps"]) for r in rows],
        }
    )


def _with_chassis(resource, drag_coefficient):
    import fastsim as fsim

    d = fsim.Vehicle.from_resource(resource).to_dict()
    d["chassis"].update(
        drag_coef=drag_coefficient,
        frontal_area_square_meters=FRONTAL_AREA_M2,
        wheel_rr_coef=ROLLING_RESISTANCE,
        wheel_radius_meters=WHEEL_RADIUS_M,
        wheel_inertia_kilogram_square_meters=0.0,
    )
    d["mass_kilograms"] = MASS_KG
    return fsim.Vehicle.from_dict(d)


def history(veh, cyc):
    """FASTSim's vehicle history after driving ``cyc`` (a dict of lists, one value per time step). ``run()`` is
    3.1.0's name for ``walk()``, which it deprecates."""
    import fastsim as fsim

    sd = fsim.SimDrive(veh, cyc)
    sd.run()
    return sd.to_dict()["veh"]["history"]


def air_density(h, drag_coefficient):
    """The air density FASTSim's drag used, from its drag power and the step's mean achieved speed, with the
    spread over the moving steps (it should be one number)."""
    v = np.array(h["speed_ach_meters_per_second"])
    p = np.array(h["pwr_drag_watts"])
    mean = (v[1:] + v[:-1]) / 2.0
    moving = mean > 1.0
    rho = p[1:][moving] / (0.5 * drag_coefficient * FRONTAL_AREA_M2 * mean[moving] ** 3)
    return float(np.median(rho)), float(rho.max() - rho.min())


def matched_vehicle(resource=CONVENTIONAL, calibration_cycle=None):
    """A FASTSim vehicle with our chassis and a drag force equal to ours (see the module doc); also returns the
    air density FASTSim's drag was measured to use."""
    probe = _with_chassis(resource, DRAG_COEFFICIENT)
    h = history(probe, calibration_cycle)
    rho, spread = air_density(h, DRAG_COEFFICIENT)
    if not spread < 1e-6 * rho:
        raise RuntimeError(f"FASTSim's drag does not follow rho Cd A v^3 / 2 with one density (spread {spread})")
    return _with_chassis(resource, DRAG_COEFFICIENT * AIR_DENSITY / rho), rho


def tractive_energy(h):
    """(positive, negative) tractive energy at the wheels [J]: FASTSim's tractive power summed by sign over its
    time steps."""
    p = np.array(h["pwr_tractive_watts"])
    dt = np.diff(np.array(h["time_seconds"]), prepend=0.0)
    return float((np.clip(p, 0.0, None) * dt).sum()), float((np.clip(p, None, 0.0) * dt).sum())


def hev_walk(cycle_csv, runs, warmup=2):
    """FASTSim 3's stock HEV (the 2016 Prius, FASTSim's own parameters) on our trace: the median and min wall time
    of ``SimDrive(veh, cyc).run()`` (``walk()``) over ``runs`` runs after ``warmup`` (the vehicle and cycle objects
    built once, a fresh SimDrive per run: a run leaves it at the end of the cycle), the episode's wall time with
    the SimDrive's construction, and the run's distance and whether it met the trace."""
    import fastsim as fsim

    veh = fsim.Vehicle.from_resource(HEV)
    cyc = cycle(cycle_csv)
    walks, episodes = [], []
    out = None
    for r in range(runs + warmup):
        t0 = time.perf_counter()
        sd = fsim.SimDrive(veh, cyc)
        t1 = time.perf_counter()
        sd.run()
        t2 = time.perf_counter()
        if r >= warmup:
            walks.append(t2 - t1)
            episodes.append(t2 - t0)
        out = sd
    h = out.to_dict()["veh"]["history"]
    steps = len(h["time_seconds"]) - 1
    return {
        "walks_s": walks,
        "episodes_s": episodes,
        "steps": steps,
        "distance_m": float(h["dist_meters"][-1]),
        "cycle_met": bool(h["cyc_met_overall"][-1]),
        "version": fsim.__version__,
    }
