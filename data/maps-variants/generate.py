#!/usr/bin/env python3
"""Derives the component-map variants under data/maps-variants/ from the shipped maps in data/maps/.

Each variant is a folder with the five files `Maps::from_dir` reads (the names of data/maps/), so it can be given to
the plant's `maps_dir` parameter, to the controller's, or to `--plant-model`. Only the standard library is used and
every number is written with a fixed format, so a rerun reproduces the committed files byte for byte
(tests/python/test_maps_variants.py checks it).

    python3 data/maps-variants/generate.py [OUT_DIR]      # default: this script's folder

Variants (see each folder's README.md for the reasoning):

* other-engine: the shipped engine as an older engine of the same displacement, by its Willans line: friction mean
  effective pressure higher by DFMEP(n) = 0.3 bar + 0.1 bar per 1000 rpm and indicated efficiency lower by 8 %.
  fuel'(n, T) = fuel(n, T + dT_f(n)) / 0.92, with dT_f = DFMEP * V_d / (4 pi), V_d = 1.27 L; full load
  T_max'(n) = T_max(n) - dT_f(n).
* other-em: the shipped permanent-magnet machine replaced by an induction machine of the same torque envelope:
  load-dependent losses x 1.25 and a magnetising (no-load) loss P_mag(n) = 250 W + 150 W * n / 3414 rpm at every
  torque, zero torque included (no rotor magnets, so no permanent flux to give the torque for free).
"""

import csv
import math
import os
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SHIPPED = os.path.join(HERE, "..", "maps")
MAP_FILES = [
    "engine_fuel_map_grid.csv",
    "engine_full_load.csv",
    "em_efficiency_map.csv",
    "em_max_torque.csv",
    "battery_cell.csv",
]

# other-engine
DISPLACEMENT_M3 = 1.27e-3  # the shipped map is a 1.0 L engine scaled by kT = 1.266 in torque (data/maps/SOURCES.md)
DFMEP_BAR_AT_0 = 0.3
DFMEP_BAR_PER_1000_RPM = 0.1
INDICATED_EFFICIENCY_RATIO = 0.92

# other-em
EM_LOAD_LOSS_FACTOR = 1.25
EM_MAG_LOSS_W_AT_0 = 250.0
EM_MAG_LOSS_W_AT_BASE = 150.0
EM_BASE_SPEED_RPM = 3414.0


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def write_rows(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerows(rows)


def interp(xs, ys, x):
    """Linear interpolation, clamped at the ends (as the plant's tables do)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    for i in range(len(xs) - 1):
        if x <= xs[i + 1]:
            f = (x - xs[i]) / (xs[i + 1] - xs[i])
            return ys[i] + (ys[i + 1] - ys[i]) * f
    return ys[-1]


def friction_torque_nm(rpm):
    """Extra friction torque of the older engine [N.m]: DFMEP * V_d / (4 pi) for a four-stroke engine."""
    dfmep_pa = (DFMEP_BAR_AT_0 + DFMEP_BAR_PER_1000_RPM * rpm / 1000.0) * 1e5
    return dfmep_pa * DISPLACEMENT_M3 / (4.0 * math.pi)


def other_engine(src, out):
    grid = read_rows(os.path.join(src, "engine_fuel_map_grid.csv"))
    torques = [float(t) for t in grid[0][1:]]
    rows = [grid[0]]
    for r in grid[1:]:
        rpm = float(r[0])
        fuel = [float(v) for v in r[1:]]
        dt = friction_torque_nm(rpm)
        new = [interp(torques, fuel, t + dt) / INDICATED_EFFICIENCY_RATIO for t in torques]
        rows.append([r[0]] + ["%.5f" % v for v in new])
    write_rows(os.path.join(out, "engine_fuel_map_grid.csv"), rows)

    full = read_rows(os.path.join(src, "engine_full_load.csv"))
    h = full[0]
    i_n, i_t, i_ct = h.index("speed_rpm"), h.index("max_torque_nm"), h.index("closed_throttle_torque_nm")
    rows = [["speed_rpm", "max_torque_nm", "closed_throttle_torque_nm", "max_power_kw"]]
    for r in full[1:]:
        rpm = float(r[i_n])
        dt = friction_torque_nm(rpm)
        t = float(r[i_t]) - dt
        ct = float(r[i_ct]) - dt
        rows.append([r[i_n], "%.2f" % t, "%.2f" % ct, "%.2f" % (t * rpm * math.pi / 30.0 / 1000.0)])
    write_rows(os.path.join(out, "engine_full_load.csv"), rows)
    for f in ["em_efficiency_map.csv", "em_max_torque.csv", "battery_cell.csv"]:
        shutil.copyfile(os.path.join(src, f), os.path.join(out, f))


def other_em(src, out):
    em = read_rows(os.path.join(src, "em_efficiency_map.csv"))
    h = em[0]
    ix = {k: h.index(k) for k in h}
    rows = [h]
    for r in em[1:]:
        rpm = float(r[ix["speed_rpm"]])
        torque = float(r[ix["torque_nm"]])
        p_mech = torque * rpm * math.pi / 30.0
        loss = EM_LOAD_LOSS_FACTOR * float(r[ix["p_loss_w"]])
        loss += EM_MAG_LOSS_W_AT_0 + EM_MAG_LOSS_W_AT_BASE * rpm / EM_BASE_SPEED_RPM
        p_elec = p_mech + loss
        if p_mech > 0.0:
            eff = p_mech / p_elec
        elif p_mech < 0.0 and p_elec < 0.0:
            eff = p_elec / p_mech
        else:
            eff = 0.0
        new = list(r)
        new[ix["p_mech_w"]] = "%.1f" % p_mech
        new[ix["p_loss_w"]] = "%.1f" % loss
        new[ix["p_elec_w"]] = "%.1f" % p_elec
        new[ix["efficiency"]] = "%.4f" % eff
        rows.append(new)
    write_rows(os.path.join(out, "em_efficiency_map.csv"), rows)
    for f in ["engine_fuel_map_grid.csv", "engine_full_load.csv", "em_max_torque.csv", "battery_cell.csv"]:
        shutil.copyfile(os.path.join(src, f), os.path.join(out, f))


VARIANTS = {"other-engine": other_engine, "other-em": other_em}


def main(argv):
    out_root = argv[1] if len(argv) > 1 else HERE
    for name, make in VARIANTS.items():
        out = os.path.join(out_root, name)
        os.makedirs(out, exist_ok=True)
        make(SHIPPED, out)
        for f in MAP_FILES:
            assert os.path.exists(os.path.join(out, f)), f
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
