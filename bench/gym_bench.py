"""Steps per second of the Gymnasium environment against the no-FMI Rust floor and an fmpy loop, in one run.

    python bench/gym_bench.py [--fmu target/fmu/HevPlant.fmu] [--cycle udds] [--episodes 5] [--json out.json]

Cases, all on the same vehicle, cycle and EM command sequence (random actions of the paper's 20, fixed seed):

rust_floor    the plant stepped along the cycle inside Rust, no Python in the loop (`hevsim._core.Env.run_torques`):
              the cost of the physics alone, the floor any binding is measured against.
single_env    `hevsim.HevEnv.step` from a Python loop (action -> observation, reward, info).
vector_N      `hevsim.HevVectorEnv(N).step` for N = 1, 16, 256: one call steps N vehicles; the time per vehicle step
              is the call's time divided by N.
fmpy_loop     what a Python environment over HevPlant.fmu does per step with fmpy (FMU2Slave with name-based
              get/set, as examples/fmpy_loop.py writes it): set the command and the reference with its slope, doStep,
              read the five outputs a learner's observation and reward need. The like-for-like reference of an env
              step (the policy decides in Python either way).
fmpy_2fmus    examples/fmpy_loop.py's loop over both FMUs (HevPlant + HevController, greedy Q-learning on a cold table,
              learning off): what `hevsim bench` times as its fmpy peer, the controller FMU deciding instead of a
              Python policy. Timed over the whole episode (with initialisation and reset).

Each case is timed over whole episodes: median of `--episodes` per case after one warm-up round, the cases run in
turn, one episode each per round, so a change in the load of a shared machine falls on all of them. The targets: the vector
env at N = 256 within 2x of the Rust floor per vehicle step; a single env step at least 20x faster than an
fmpy-loop step. Prints a table and the ratios; `--json` writes everything with the machine's description.
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

import hevsim

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "examples"))

OUTPUTS = ["vehicle_speed", "torque_demand", "soc", "fuel_rate", "battery_power"]


def machine():
    model = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": model,
        "logical_cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def interleaved(cases, episodes):
    """Median seconds per episode of each case, the cases run in turn, one episode each per round, so that a
    change in the machine's load (it is shared) falls on every case alike. One warm-up round."""
    times = {k: [] for k in cases}
    for r in range(episodes + 1):
        for k, run in cases.items():
            t = run()
            if r > 0:
                times[k].append(t)
    return {k: statistics.median(v) for k, v in times.items()}


def bench_floor(cycle, torques):
    env = hevsim.HevEnv(cycle, action_space="continuous")
    t = torques.astype(np.float64).tobytes()
    return lambda: env._core.run_torques(t)


def bench_single(cycle, actions):
    env = hevsim.HevEnv(cycle)

    def run():
        env.reset()
        step = env.step
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        return time.perf_counter() - t0

    return run


def bench_vector(cycle, actions, n):
    venv = hevsim.HevVectorEnv(n, cycle)
    batch = [np.full(n, a, dtype=np.int64) for a in actions]

    def run():
        venv.reset()
        step = venv.step
        t0 = time.perf_counter()
        for a in batch:
            step(a)
        return time.perf_counter() - t0

    return run


def bench_fmpy(fmu_path, cycle, torques):
    from fmpy_loop import Fmu

    from fmpy_loop import read_cycle

    steps = hevsim.HevEnv(cycle).spec_info["steps"]
    # the reference the env feeds: the cycle at each 1 s point and the slope to the next
    _, v = read_cycle(os.path.join(ROOT, "data", "cycles", f"{cycle}.csv"))
    plant = Fmu(fmu_path, "plant")
    vr_speed = plant.vr("speed_ref")

    def run():
        plant.start({}, float(steps))
        t0 = time.perf_counter()
        for k in range(steps):
            plant.set("em_torque_cmd", torques[k])
            plant.set("speed_ref", v[k])
            plant.slave.setRealInputDerivatives([vr_speed], [1], [v[k + 1] - v[k]])
            plant.slave.doStep(float(k), 1.0)
            [plant.get(n) for n in OUTPUTS]
        dt = time.perf_counter() - t0
        plant.slave.terminate()
        plant.slave.reset()
        return dt

    return run, plant.close


def bench_fmpy_two(fmu_dir, cycle):
    from fmpy_loop import Fmu, read_cycle, run_episode

    times, speeds = read_cycle(os.path.join(ROOT, "data", "cycles", f"{cycle}.csv"))
    plant = Fmu(os.path.join(fmu_dir, "HevPlant.fmu"), "plant")
    controller = Fmu(os.path.join(fmu_dir, "HevController.fmu"), "controller")
    params = {"strategy": "qlearning", "warm_start": "cold", "learning": "off", "seed": 1, "qtable_path": ""}

    def run():
        t0 = time.perf_counter()
        run_episode(plant, controller, times, speeds, params)
        return time.perf_counter() - t0

    def close():
        plant.close()
        controller.close()

    return run, close, len(times) - 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=os.path.join(ROOT, "target", "fmu", "HevPlant.fmu"))
    ap.add_argument("--cycle", default="udds", help="a built-in cycle (its CSV is read for the fmpy loop)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--vector", default="1,16,256", help="vector sizes")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()

    env = hevsim.HevEnv(args.cycle)
    steps = env.spec_info["steps"]
    actions = np.random.default_rng(0).integers(0, 20, size=steps)
    torques = env.torques[actions]

    sizes = [int(x) for x in args.vector.split(",") if x]
    fmpy_run, fmpy_close = bench_fmpy(args.fmu, args.cycle, torques)
    two_run, two_close, two_steps = bench_fmpy_two(os.path.dirname(args.fmu), args.cycle)
    cases = {"rust_floor": bench_floor(args.cycle, torques), "single_env": bench_single(args.cycle, actions)}
    for n in sizes:
        cases[f"vector_{n}"] = bench_vector(args.cycle, actions, n)
    cases["fmpy_loop"] = fmpy_run
    cases["fmpy_2fmus"] = two_run
    try:
        med = interleaved(cases, args.episodes)
    finally:
        fmpy_close()
        two_close()
    vehicle_steps = {k: steps for k in cases}
    for n in sizes:
        vehicle_steps[f"vector_{n}"] = steps * n
    vehicle_steps["fmpy_2fmus"] = two_steps
    per_step = {k: med[k] / vehicle_steps[k] for k in cases}

    floor = per_step["rust_floor"]
    print(f"machine: {machine()['cpu']}, {os.cpu_count()} logical CPUs (shared machine: figures vary run to run)")
    print(f"cycle {args.cycle}, {steps} steps per episode, median of {args.episodes} episodes per case, cases interleaved\n")
    print(f"{'case':<12} {'us/vehicle-step':>16} {'vehicle-steps/s':>16} {'x floor':>9}")
    for k, s in per_step.items():
        print(f"{k:<12} {s * 1e6:>16.3f} {1 / s:>16.0f} {s / floor:>9.2f}")
    ratios = {
        "single_env_speedup_vs_fmpy": per_step["fmpy_loop"] / per_step["single_env"],
        "single_env_speedup_vs_fmpy_2fmus": per_step["fmpy_2fmus"] / per_step["single_env"],
    }
    largest = f"vector_{max(sizes)}" if sizes else None
    if largest:
        ratios[f"{largest}_per_step_vs_floor"] = per_step[largest] / floor
    print()
    if largest:
        r = ratios[f"{largest}_per_step_vs_floor"]
        print(f"{largest} per vehicle step / Rust floor: {r:.2f} (target <= 2: {'met' if r <= 2 else 'not met'})")
    r = ratios["single_env_speedup_vs_fmpy"]
    print(f"fmpy-loop step / single-env step: {r:.1f} (target >= 20: {'met' if r >= 20 else 'not met'})")
    r2 = ratios["single_env_speedup_vs_fmpy_2fmus"]
    print(f"fmpy two-FMU step / single-env step: {r2:.1f} (target >= 20: {'met' if r2 >= 20 else 'not met'})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "cycle": args.cycle, "steps": steps, "episodes": args.episodes,
                       "seconds_per_vehicle_step": per_step, "ratios": ratios}, f, indent=2)


if __name__ == "__main__":
    main()
