"""Peer FMI masters on HevPlant.fmu + HevController.fmu, for `hevsim bench`.

    python bench/peers.py target/fmu/HevPlant.fmu target/fmu/HevController.fmu --strategy qlearning --runs 11
    python bench/peers.py PLANT CONTROLLER --strategy ecms --cycle data/cycles/udds.csv --masters fmpy,fmpy_delayed

Prints one JSON object on stdout. Masters:

fmpy          what an fmpy user writes: examples/fmpy_loop.py's Fmu wrapper (FMU2Slave, name-based get/set) and its
              order, i.e. our master's: at each communication point t, plant outputs -> controller inputs ->
              controller doStep(t, h) -> em_torque_cmd -> plant em_torque_cmd, speed_ref = v(t) with its slope over
              the step as an input derivative -> plant doStep(t, h). Gauss-Seidel, no delay. Must match our master.
fmpy_delayed  the same fmpy wrapper in libcosim's order (below): both FMUs step from t with the values transferred
              after the previous step, so the plant applies the command decided at t - h (the controller's initial
              output over the first step), and speed_ref is v(t + h) held over the step (no input derivative).
              Must match libcosim: it is the equal-work reference for libcosim's trajectory.
libcosim      libcosimpy 0.0.6 (the Open Simulation Platform's libcosim, C++): an execution with a 1 s fixed-step
              algorithm, both FMUs as local slaves, the plant outputs vehicle_speed, torque_demand, soc, fuel_rate,
              battery_power connected to the controller's inputs and the controller's em_torque_cmd to the plant's,
              the controller's protocol parameters as initial values, a last-value observer (to read the results)
              and an override manipulator that sets speed_ref before each step from a Python loop of single steps.
              libcosim's fixed-step algorithm is Jacobi: in each step every slave is stepped (in parallel, on its
              worker threads) from the inputs it holds, then the connected outputs are transferred. So the
              controller sees the plant at t as in our master, but its command reaches the plant one step later;
              libcosim has no input derivatives, so the reference is held over the step (fed at its end value, as
              docs/ARCHITECTURE.md asks of a master without input derivatives). The order cannot be made
              Gauss-Seidel with this algorithm, hence fmpy_delayed.
fastsim       not an FMI master but a peer simulator: FASTSim 3 (PyPI `fastsim` 3.1.0, NREL, Rust core behind Python)
              driving its stock HEV, the 2016 Prius, along the same trace (`SimDrive(veh, cyc).run()`, 3.1.0's walk(), backward
              model, 1 s steps; bench/fastsim_peer.py). `loop` is run() alone, `episode` adds building the
              SimDrive from the vehicle and cycle objects. Another vehicle model: its economy is not compared.

Timing: `loop` is the communication-step loop alone; `episode` adds what one more run costs with that master:
for fmpy, initialisation, termination and fmi2Reset of the two instances; for libcosim (which has no reset), building
the execution (loading and unpacking both FMUs), initialisation and destruction. Median and min over `runs`
measured runs after 2 warm-up runs.
"""

import argparse
import ctypes
import json
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "examples"))

from fmpy_loop import GRAMS_PER_GALLON, MILE, PLANT_TO_CONTROLLER, Fmu, read_cycle  # noqa: E402

WARMUP = 2


def protocol_parameters(strategy):
    """The controller parameters of one run: greedy Q-learning on a cold table, learning off, no table file; or
    ECMS."""
    return {"strategy": strategy, "warm_start": "cold", "learning": "off", "seed": 1, "qtable_path": ""}


def economy(fuel, dist, soc):
    mpg = (dist / MILE) / (fuel / GRAMS_PER_GALLON) if fuel > 0 else float("inf")
    return {"fuel_g": fuel, "distance_m": dist, "soc_final": soc, "mpg": mpg}


def fmpy_episode(plant, controller, times, speeds, params, delayed):
    """One episode; returns (economy, loop seconds, steps). The instances are left reset."""
    stop = times[-1]
    plant.start({"speed_ref": speeds[0]} if delayed else {}, stop)
    controller.start(params, stop)
    n = len(times) - 1
    t0 = time.perf_counter()
    if not delayed:
        # examples/fmpy_loop.py's run_episode, step for step.
        for k in range(n):
            t, h = times[k], times[k + 1] - times[k]
            for name in PLANT_TO_CONTROLLER:
                controller.set(name, plant.get(name))
            controller.slave.doStep(t, h)
            cmd = controller.get("em_torque_cmd")
            plant.set("em_torque_cmd", cmd)
            plant.set("speed_ref", speeds[k])
            plant.slave.setRealInputDerivatives([plant.vr("speed_ref")], [1], [(speeds[k + 1] - speeds[k]) / h])
            plant.slave.doStep(t, h)
    else:
        # libcosim's order: inputs from the previous transfer, both step, then transfer.
        ins = {name: plant.get(name) for name in PLANT_TO_CONTROLLER}
        cmd = controller.get("em_torque_cmd")
        for k in range(n):
            t, h = times[k], times[k + 1] - times[k]
            for name in PLANT_TO_CONTROLLER:
                controller.set(name, ins[name])
            plant.set("em_torque_cmd", cmd)
            plant.set("speed_ref", speeds[k + 1])
            controller.slave.doStep(t, h)
            plant.slave.doStep(t, h)
            for name in PLANT_TO_CONTROLLER:
                ins[name] = plant.get(name)
            cmd = controller.get("em_torque_cmd")
    loop_s = time.perf_counter() - t0
    for name in PLANT_TO_CONTROLLER:
        controller.set(name, plant.get(name))
    controller.slave.terminate()
    plant.slave.terminate()
    eco = economy(plant.get("fuel_mass"), plant.get("distance"), plant.get("soc"))
    plant.slave.reset()
    controller.slave.reset()
    return eco, loop_s, n


def run_fmpy(plant_path, controller_path, times, speeds, strategy, runs, delayed):
    plant = Fmu(plant_path, "plant")
    controller = Fmu(controller_path, "controller")
    params = protocol_parameters(strategy)
    loops, episodes, eco, steps = [], [], None, 0
    try:
        for r in range(runs + WARMUP):
            t0 = time.perf_counter()
            eco, loop_s, steps = fmpy_episode(plant, controller, times, speeds, params, delayed)
            ep = time.perf_counter() - t0
            if r >= WARMUP:
                loops.append(loop_s)
                episodes.append(ep)
    finally:
        plant.close()
        controller.close()
    return summary(loops, episodes, steps, eco)


def summary(loops, episodes, steps, eco):
    out = {
        "loop_median_s": statistics.median(loops),
        "loop_min_s": min(loops),
        "episode_median_s": statistics.median(episodes),
        "episode_min_s": min(episodes),
        "runs": len(loops),
        "steps": steps,
    }
    out.update(eco)
    return out


class Libcosim:
    """One libcosim execution of the pair, built as described in the module docstring."""

    def __init__(self, plant_path, controller_path, strategy, v0):
        from fmpy import read_model_description
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
        from libcosimpy._internal import libcosimc

        def vrs(path):
            return {v.name: v.valueReference for v in read_model_description(path).modelVariables}

        self.pv, self.cv = vrs(plant_path), vrs(controller_path)
        self.ex = CosimExecution.from_step_size(1_000_000_000)  # 1 s in ns
        self.p = self.ex.add_local_slave(CosimLocalSlave(fmu_path=plant_path, instance_name="plant"))
        self.c = self.ex.add_local_slave(CosimLocalSlave(fmu_path=controller_path, instance_name="controller"))
        if self.p < 0 or self.c < 0:
            raise RuntimeError("libcosim could not load the FMUs")
        for name in PLANT_TO_CONTROLLER:
            if self.ex.connect_real_variables(self.p, self.pv[name], self.c, self.cv[name]) != 0:
                raise RuntimeError(f"libcosim: cannot connect {name}")
        if self.ex.connect_real_variables(self.c, self.cv["em_torque_cmd"], self.p, self.pv["em_torque_cmd"]) != 0:
            raise RuntimeError("libcosim: cannot connect em_torque_cmd")
        for k, v in protocol_parameters(strategy).items():
            ok = (self.ex.integer_initial_value(self.c, self.cv[k], v) if k == "seed"
                  else self.ex.string_initial_value(self.c, self.cv[k], v))
            if not ok:
                raise RuntimeError(f"libcosim: cannot set {k}")
        if not self.ex.real_initial_value(self.p, self.pv["speed_ref"], v0):
            raise RuntimeError("libcosim: cannot set speed_ref")
        self.obs = CosimObserver.create_last_value()
        self.ex.add_observer(self.obs)
        self.man = CosimManipulator.create_override()
        self.ex.add_manipulator(self.man)
        # connect_real_variables returns the C status (0: success), the others a bool.
        # libcosimpy builds a ctypes function on every CosimManipulator.slave_real_values call; bind the C function
        # once, as a careful libcosimpy user would, so that the figure is libcosim's and not that wrapper's.
        lib = libcosimc()
        self._set_real = lib.cosim_manipulator_slave_set_real
        self._set_real.restype = ctypes.c_int
        self._step = lib.cosim_execution_step
        self._step.restype = ctypes.c_int
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_int64]
        self._man_ptr = ctypes.cast(self.man.ptr(), ctypes.c_void_p)
        self._ex_ptr = ctypes.cast(self.ex._CosimExecution__ptr, ctypes.c_void_p)
        self._vr = (ctypes.c_uint32 * 1)(self.pv["speed_ref"])
        self._val = (ctypes.c_double * 1)()

    def run(self, speeds):
        """The episode: speed_ref = v(t + h) held over each step. Returns (economy, loop seconds, steps)."""
        n = len(speeds) - 1
        set_real, step, man, ex, vr, val, p = self._set_real, self._step, self._man_ptr, self._ex_ptr, self._vr, \
            self._val, self.p
        t0 = time.perf_counter()
        for k in range(n):
            val[0] = speeds[k + 1]
            if set_real(man, p, vr, 1, val) != 0 or step(ex, 1) != 0:
                raise RuntimeError(f"libcosim failed at step {k}")
        loop_s = time.perf_counter() - t0
        fuel, dist, soc = self.obs.last_real_values(self.p, [self.pv["fuel_mass"], self.pv["distance"],
                                                             self.pv["soc"]])
        return economy(fuel, dist, soc), loop_s, n


def run_libcosim(plant_path, controller_path, times, speeds, strategy, runs):
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    loops, episodes, eco, steps = [], [], None, 0
    for r in range(runs + WARMUP):
        t0 = time.perf_counter()
        sim = Libcosim(plant_path, controller_path, strategy, speeds[0])
        eco, loop_s, steps = sim.run(speeds)
        sim.ex.stop()
        del sim
        ep = time.perf_counter() - t0
        if r >= WARMUP:
            loops.append(loop_s)
            episodes.append(ep)
    return summary(loops, episodes, steps, eco)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("plant")
    ap.add_argument("controller")
    ap.add_argument("--strategy", choices=["qlearning", "ecms"], default="qlearning")
    ap.add_argument("--runs", type=int, default=11)
    ap.add_argument("--cycle", default=os.path.join(ROOT, "data", "cycles", "udds.csv"),
                    help="drive cycle CSV (time_s, speed_mps) on a 1 s grid")
    ap.add_argument("--masters", default="fmpy,fmpy_delayed,libcosim,fastsim")
    a = ap.parse_args()
    times, speeds = read_cycle(a.cycle)
    plant, controller = os.path.abspath(a.plant), os.path.abspath(a.controller)
    runs = max(1, a.runs)
    out = {"strategy": a.strategy, "cycle": a.cycle, "python": sys.version.split()[0], "masters": {},
           "errors": {}}
    try:
        import fmpy
        out["fmpy_version"] = fmpy.__version__
    except Exception:  # noqa: BLE001
        pass
    for m in a.masters.split(","):
        try:
            if m == "fmpy":
                out["masters"][m] = run_fmpy(plant, controller, times, speeds, a.strategy, runs, False)
            elif m == "fmpy_delayed":
                out["masters"][m] = run_fmpy(plant, controller, times, speeds, a.strategy, runs, True)
            elif m == "fastsim":
                sys.path.insert(0, HERE)
                import fastsim_peer

                r = fastsim_peer.hev_walk(a.cycle, runs, WARMUP)
                out["fastsim_version"] = r["version"]
                eco = {"distance_m": r["distance_m"], "cycle_met": r["cycle_met"]}
                out["masters"][m] = summary(r["walks_s"], r["episodes_s"], r["steps"], eco)
            elif m == "libcosim":
                from importlib.metadata import version

                out["libcosimpy_version"] = version("libcosimpy")
                out["masters"][m] = run_libcosim(plant, controller, times, speeds, a.strategy, runs)
            else:
                raise ValueError(f"unknown master {m}")
        except Exception as e:  # noqa: BLE001 - a benchmark reports what it could not run
            out["errors"][m] = f"{type(e).__name__}: {e}"
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    main()
