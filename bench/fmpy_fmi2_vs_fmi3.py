"""Wall time per communication step of the plain fmpy loop (examples/fmpy_loop.py) with the FMI 2.0 FMUs and with
the FMI 3.0 FMUs, in one process, episodes alternating so that both see the same machine load.

    .venv/bin/python bench/fmpy_fmi2_vs_fmi3.py target/fmu data/cycles/udds.csv --repeats 5

One episode = one UDDS run of plant + controller (strategy ecms), per step: five plant gets, five controller sets,
the controller's step, one get, the plant's two or three sets and its step. Prints the median and the spread of the
per-step times of each standard. The figures are the importer's (fmpy, ctypes) cost plus the FMUs' work; the
FMUs' work is the same in both (the same binary), so the difference is the two interfaces' cost in fmpy.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import fmpy_loop  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("fmu_dir", help="folder with the FMI 2.0 FMUs and fmi3/ with the FMI 3.0 ones")
    ap.add_argument("cycle_csv")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    times, speeds = fmpy_loop.read_cycle(a.cycle_csv)
    steps = len(times) - 1
    pairs = {
        "FMI 2.0": (fmpy_loop.Fmu(f"{a.fmu_dir}/HevPlant.fmu", "plant2"),
                    fmpy_loop.Fmu(f"{a.fmu_dir}/HevController.fmu", "controller2")),
        "FMI 3.0": (fmpy_loop.Fmu3(f"{a.fmu_dir}/fmi3/HevPlant.fmu", "plant3"),
                    fmpy_loop.Fmu3(f"{a.fmu_dir}/fmi3/HevController.fmu", "controller3")),
    }
    per_step = {k: [] for k in pairs}
    fuel = {}
    for _ in range(a.repeats + 1):  # the first round warms up (page cache, map loading)
        for name, (plant, controller) in pairs.items():
            t0 = time.perf_counter()
            r = fmpy_loop.run_episode(plant, controller, times, speeds, {"strategy": "ecms"})
            per_step[name].append((time.perf_counter() - t0) / steps)
            fuel[name] = r["fuel_g"]
    for name, xs in per_step.items():
        xs = xs[1:]
        print(f"{name}: median {statistics.median(xs) * 1e6:.1f} us/step (min {min(xs) * 1e6:.1f}, "
              f"max {max(xs) * 1e6:.1f}; {len(xs)} UDDS episodes of {steps} steps), fuel {fuel[name]!r} g")
    for plant, controller in pairs.values():
        plant.close()
        controller.close()


if __name__ == "__main__":
    main()
