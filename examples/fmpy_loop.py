"""Drive HevPlant.fmu and HevController.fmu from a plain fmpy loop: what an fmpy user writes, no hevsim master.

    python examples/fmpy_loop.py target/fmu data/cycles/udds.csv --strategy ecms
    python examples/fmpy_loop.py target/fmu data/cycles/udds.csv --iterations 5 --warm-start heuristic --qtable q.json
    python examples/fmpy_loop.py target/fmu/fmi3 data/cycles/udds.csv --strategy ecms --fmi 3

With --fmi 3 the FMI 3.0 FMUs (target/fmu/fmi3) are driven through fmpy's FMU3Slave: the same loop, with the
reference's slope set as the plant's input `der(speed_ref)` instead of fmi2SetRealInputDerivatives.

The learning protocol (paper Table 2) lives in the controller FMU and its Q-table file: every run is one episode;
keep running until the controller's `iteration` output reaches the number of iterations you want. After each
fmi2Terminate, `next_run_greedy` says whether the next run is the greedy run of the same iteration.
"""

import argparse
import csv
import shutil
import tempfile
import zipfile

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

PLANT_TO_CONTROLLER = ["vehicle_speed", "torque_demand", "soc", "fuel_rate", "battery_power"]
MILE = 1609.344
GRAMS_PER_GALLON = 2835.0


class Fmu:
    """One FMU2Slave instance with name-based get/set (FMI 2.0)."""

    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.dir = tempfile.mkdtemp(prefix=name + "-")
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, name, value):
        v = self.vars[name]
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            self.slave.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            self.slave.setString([v.valueReference], [str(value)])

    def get(self, name):
        v = self.vars[name]
        if v.type == "Real":
            return self.slave.getReal([v.valueReference])[0]
        if v.type == "Integer":
            return self.slave.getInteger([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean([v.valueReference])[0])
        return self.slave.getString([v.valueReference])[0].decode()

    def start(self, parameters, stop):
        self.slave.setupExperiment(startTime=0.0, stopTime=stop)
        self.slave.enterInitializationMode()
        for k, val in parameters.items():
            self.set(k, val)
        self.slave.exitInitializationMode()

    def set_reference(self, speed, slope):
        """The plant's speed reference at the step's start and its slope over the step."""
        self.set("speed_ref", speed)
        self.slave.setRealInputDerivatives([self.vr("speed_ref")], [1], [slope])

    def step(self, t, h):
        self.slave.doStep(t, h)

    def close(self):
        self.slave.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


class Fmu3(Fmu):
    """One FMU3Slave instance (FMI 3.0) with the same methods."""

    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.dir = tempfile.mkdtemp(prefix=name + "-")
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()

    def set(self, name, value):
        v = self.vars[name]
        if v.type == "Float64":
            self.slave.setFloat64([v.valueReference], [float(value)])
        elif v.type == "Int32":
            self.slave.setInt32([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            self.slave.setString([v.valueReference], [str(value)])

    def get(self, name):
        v = self.vars[name]
        if v.type == "Float64":
            return self.slave.getFloat64([v.valueReference])[0]
        if v.type == "Int32":
            return self.slave.getInt32([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean([v.valueReference])[0])
        return self.slave.getString([v.valueReference])[0]

    def start(self, parameters, stop):
        self.slave.enterInitializationMode(startTime=0.0, stopTime=stop)
        for k, val in parameters.items():
            self.set(k, val)
        self.slave.exitInitializationMode()

    def set_reference(self, speed, slope):
        self.set("speed_ref", speed)
        self.set("der(speed_ref)", slope)

    def step(self, t, h):
        event, terminate, early, last = self.slave.doStep(t, h)
        if event or terminate or early or last != t + h:
            raise RuntimeError(f"fmi3DoStep({t}, {h}): eventHandlingNeeded {event}, terminateSimulation "
                               f"{terminate}, earlyReturn {early}, lastSuccessfulTime {last}")


def read_cycle(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [float(r["time_s"]) for r in rows], [float(r["speed_mps"]) for r in rows]


def run_episode(plant, controller, times, speeds, controller_parameters, plant_parameters=None):
    """One run = one episode. Order at each communication point t: plant outputs -> controller inputs ->
    controller doStep -> em_torque_cmd -> plant (reference at t with its slope over the step) -> plant doStep.
    Returns the episode's figures and the controller's learning state after fmi2Terminate."""
    stop = times[-1]
    plant.start(plant_parameters or {}, stop)
    controller.start(controller_parameters, stop)
    run_kind = controller.get("run_kind")
    em = []
    for k in range(len(times) - 1):
        t, h = times[k], times[k + 1] - times[k]
        for name in PLANT_TO_CONTROLLER:
            controller.set(name, plant.get(name))
        controller.step(t, h)
        cmd = controller.get("em_torque_cmd")
        em.append(cmd)
        plant.set("em_torque_cmd", cmd)
        plant.set_reference(speeds[k], (speeds[k + 1] - speeds[k]) / h)
        plant.step(t, h)
    # The final state closes the episode's last transition.
    for name in PLANT_TO_CONTROLLER:
        controller.set(name, plant.get(name))
    controller.slave.terminate()
    plant.slave.terminate()
    fuel, dist = plant.get("fuel_mass"), plant.get("distance")
    out = {
        "run_kind": run_kind,
        "episode_return": controller.get("episode_return"),
        "q_updated": controller.get("q_updated"),
        "next_run_greedy": controller.get("next_run_greedy"),
        "iteration": controller.get("iteration"),
        "updates": controller.get("updates"),
        "r_tot": controller.get("r_tot"),
        "fuel_g": fuel,
        "distance_m": dist,
        "mpg": (dist / MILE) / (fuel / GRAMS_PER_GALLON) if fuel > 0 else float("inf"),
        "soc_final": plant.get("soc"),
        "em_torque_cmd": em,
    }
    plant.slave.reset()
    controller.slave.reset()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("fmu_dir")
    ap.add_argument("cycle_csv")
    ap.add_argument("--strategy", default="qlearning")
    ap.add_argument("--warm-start", default="cold")
    ap.add_argument("--iterations", type=int, default=1)
    ap.add_argument("--qtable", default="qtable.json")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fmi", choices=["2", "3"], default="2", help="FMI version of the FMUs in fmu_dir")
    a = ap.parse_args()
    times, speeds = read_cycle(a.cycle_csv)
    kind = Fmu3 if a.fmi == "3" else Fmu
    plant = kind(f"{a.fmu_dir}/HevPlant.fmu", "plant")
    controller = kind(f"{a.fmu_dir}/HevController.fmu", "controller")
    params = {"strategy": a.strategy, "warm_start": a.warm_start, "seed": a.seed, "qtable_path": a.qtable}
    if a.strategy == "ecms":
        r = run_episode(plant, controller, times, speeds, params)
        print(f"ECMS: {r['mpg']:.2f} mpg, final SOC {r['soc_final']:.4f}")
    else:
        iteration = 0
        while iteration < a.iterations:
            r = run_episode(plant, controller, times, speeds, params)
            iteration = r["iteration"]
            print(f"run {r['run_kind']}: return {r['episode_return']:.4f}, updated {r['q_updated']}, "
                  f"iteration {iteration}, R_tot {r['r_tot']:.4f}, {r['mpg']:.2f} mpg")
    plant.close()
    controller.close()


if __name__ == "__main__":
    main()
