"""The component-map variants of data/maps-variants/ are what their generator makes from data/maps/, byte for byte,
and have the properties their READMEs state."""

import csv
import filecmp
import math
import subprocess
import sys

from conftest import ROOT

VARIANTS = ROOT / "data" / "maps-variants"
MAP_FILES = ["engine_fuel_map_grid.csv", "engine_full_load.csv", "em_efficiency_map.csv", "em_max_torque.csv",
             "battery_cell.csv"]


def test_the_committed_variants_are_the_generator_output(tmp_path):
    subprocess.run([sys.executable, str(VARIANTS / "generate.py"), str(tmp_path)], check=True)
    for name in ["other-engine", "other-em"]:
        for f in MAP_FILES:
            assert filecmp.cmp(tmp_path / name / f, VARIANTS / name / f, shallow=False), f"{name}/{f} differs"


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_the_other_em_loses_more_at_every_point_and_peaks_lower():
    shipped = rows(ROOT / "data" / "maps" / "em_efficiency_map.csv")
    other = rows(VARIANTS / "other-em" / "em_efficiency_map.csv")
    assert len(shipped) == len(other)
    for a, b in zip(shipped, other):
        assert (a["speed_rpm"], a["torque_nm"]) == (b["speed_rpm"], b["torque_nm"])
        assert float(b["p_loss_w"]) > float(a["p_loss_w"])
    peak = max(float(r["efficiency"]) for r in other if r["within_peak_torque"] == "1")
    assert 0.91 < peak < 0.93, peak


def test_the_other_engine_has_less_torque_at_every_speed():
    shipped = rows(ROOT / "data" / "maps" / "engine_full_load.csv")
    other = rows(VARIANTS / "other-engine" / "engine_full_load.csv")
    for a, b in zip(shipped, other):
        n = float(a["speed_rpm"])
        dt = (0.3 + 0.1 * n / 1000.0) * 1e5 * 1.27e-3 / (4.0 * math.pi)
        assert abs(float(a["max_torque_nm"]) - dt - float(b["max_torque_nm"])) < 0.006, n
