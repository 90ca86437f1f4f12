"""The FMI 3.0 FMUs (target/fmu/fmi3) in fmpy: valid, simulated by simulate_fmu, and driven in one loop together with
the FMI 2.0 pair over UDDS to the same bits; plus the FMI 3.0 specifics (instantiation token, no Event Mode, the
out arguments of fmi3DoStep, `time`, `der(speed_ref)`, FMU state)."""

import struct
import sys

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from conftest import FMU_DIR, ROOT, read_cycle

sys.path.insert(0, str(ROOT / "examples"))
import fmpy_loop  # noqa: E402

PLANT_OUTPUTS = ["vehicle_speed", "torque_demand", "soc", "fuel_rate", "battery_power", "engine_torque",
                 "engine_speed", "em_torque", "em_speed", "gear", "fuel_mass", "distance"]


def fmu3_path(name):
    p = FMU_DIR / "fmi3" / f"{name}.fmu"
    if not p.exists():
        pytest.fail(f"{p} is missing: build it with `cargo xtask fmus`")
    return p


def fmu2_path(name):
    return FMU_DIR / f"{name}.fmu"


def bits(x):
    return struct.pack("<d", x)


@pytest.mark.parametrize("name", ["HevPlant", "HevController"])
def test_validate_fmu_reports_no_problems(name):
    assert validate_fmu(str(fmu3_path(name))) == []


@pytest.mark.parametrize("name", ["HevPlant", "HevController"])
def test_description_is_fmi3_co_simulation_of_the_same_table(name):
    md3 = read_model_description(str(fmu3_path(name)))
    md2 = read_model_description(str(fmu2_path(name)))
    assert md3.fmiVersion == "3.0" and md3.coSimulation is not None and md3.modelExchange is None
    assert md3.coSimulation.modelIdentifier == name
    assert md3.guid != md2.guid
    v3 = {v.name: v for v in md3.modelVariables}
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for v in md2.modelVariables:
        w = v3[v.name]
        assert (w.valueReference, w.type, w.causality, w.variability, w.unit, w.start) == (
            v.valueReference, types[v.type], v.causality, v.variability, v.unit, v.start), v.name
    assert v3["time"].causality == "independent"
    extra = set(v3) - {v.name for v in md2.modelVariables}
    assert extra == ({"time", "der(speed_ref)"} if name == "HevPlant" else {"time"})
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]


def reference_input():
    t, v = read_cycle("udds")
    sig = np.zeros(len(t), dtype=[("time", np.float64), ("speed_ref", np.float64), ("em_torque_cmd", np.float64)])
    sig["time"], sig["em_torque_cmd"] = t, 20.0
    sig["speed_ref"][:-1], sig["speed_ref"][-1] = v[1:], v[-1]
    return t, sig


def test_simulate_fmu_plant_udds_equals_the_fmi2_plant_bit_for_bit():
    t, sig = reference_input()
    kw = dict(stop_time=t[-1], step_size=1.0, output_interval=1.0, input=sig, output=PLANT_OUTPUTS)
    r3 = simulate_fmu(str(fmu3_path("HevPlant")), **kw)
    r2 = simulate_fmu(str(fmu2_path("HevPlant")), **kw)
    assert len(r3) == len(t) and r3["fuel_mass"][-1] > 100
    for name in PLANT_OUTPUTS:
        assert r3[name].tobytes() == r2[name].tobytes(), name


def test_simulate_fmu_controller_runs_ecms():
    r = simulate_fmu(str(fmu3_path("HevController")), stop_time=10.0, step_size=1.0, output_interval=1.0,
                     start_values={"strategy": "ecms"}, output=["em_torque_cmd", "run_kind"])
    assert len(r) == 11 and (r["run_kind"] == 4).all()


def lockstep(pairs, times, speeds, controller_parameters):
    """One UDDS episode of every (plant, controller) pair in the same loop; asserts at every communication point
    that all pairs exchange the same bits, and returns each pair's final fuel mass and SOC."""
    stop = times[-1]
    for plant, controller in pairs:
        plant.start({}, stop)
        controller.start(dict(controller_parameters[id(controller)]), stop)
    for k in range(len(times) - 1):
        t, h = times[k], times[k + 1] - times[k]
        exchanged = []
        for plant, controller in pairs:
            values = [plant.get(n) for n in fmpy_loop.PLANT_TO_CONTROLLER]
            for n, x in zip(fmpy_loop.PLANT_TO_CONTROLLER, values):
                controller.set(n, x)
            controller.step(t, h)
            cmd = controller.get("em_torque_cmd")
            plant.set("em_torque_cmd", cmd)
            plant.set_reference(speeds[k], (speeds[k + 1] - speeds[k]) / h)
            plant.step(t, h)
            exchanged.append([bits(x) for x in values + [cmd]])
        assert all(e == exchanged[0] for e in exchanged), f"the pairs differ at t = {t}"
    out = []
    for plant, controller in pairs:
        for n in fmpy_loop.PLANT_TO_CONTROLLER:
            controller.set(n, plant.get(n))
        controller.slave.terminate()
        plant.slave.terminate()
        out.append((bits(plant.get("fuel_mass")), bits(plant.get("soc")), bits(controller.get("episode_return"))))
        plant.slave.reset()
        controller.slave.reset()
    return out


@pytest.fixture(scope="module")
def pairs():
    p2 = (fmpy_loop.Fmu(str(fmu2_path("HevPlant")), "plant2"),
          fmpy_loop.Fmu(str(fmu2_path("HevController")), "controller2"))
    p3 = (fmpy_loop.Fmu3(str(fmu3_path("HevPlant")), "plant3"),
          fmpy_loop.Fmu3(str(fmu3_path("HevController")), "controller3"))
    yield p2, p3
    for f in p2 + p3:
        f.close()


@pytest.mark.parametrize("strategy", ["ecms", "qlearning"])
def test_fmi2_and_fmi3_pairs_give_the_same_fuel_and_soc_bits(pairs, tmp_path, strategy):
    times, speeds = fmpy_loop.read_cycle(ROOT / "data" / "cycles" / "udds.csv")
    p2, p3 = pairs
    params = {}
    for i, (_, controller) in enumerate((p2, p3)):
        params[id(controller)] = {"strategy": strategy, "seed": 7, "qtable_path": str(tmp_path / f"q{i}.json")}
    (fuel2, soc2, ret2), (fuel3, soc3, ret3) = lockstep([p2, p3], times, speeds, params)
    assert fuel2 == fuel3 and soc2 == soc3 and ret2 == ret3
    assert struct.unpack("<d", fuel3)[0] > 100
    if strategy == "qlearning":
        assert (tmp_path / "q0.json").read_bytes() == (tmp_path / "q1.json").read_bytes()


class Slave3:
    """A bare FMU3Slave with its log, for the FMI 3.0 specifics."""

    def __init__(self, tmp_path, name="HevPlant", token=None, event_mode=False):
        import zipfile
        fmu = fmu3_path(name)
        self.md = read_model_description(str(fmu))
        d = tmp_path / f"unzip-{name}"
        if not d.exists():
            with zipfile.ZipFile(fmu) as z:
                z.extractall(d)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.s = FMU3Slave(guid=token or self.md.guid, unzipDirectory=str(d), modelIdentifier=name,
                           instanceName="inst")
        self.s.instantiate(eventModeUsed=event_mode,
                           logMessage=lambda env, status, cat, msg: self.messages.append(msg.decode()))

    def text(self):
        return "\n".join(self.messages)


def test_wrong_token_and_event_mode_are_refused_with_a_message(tmp_path):
    with pytest.raises(Exception, match="Failed to instantiate"):
        Slave3(tmp_path, token="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        Slave3(tmp_path, event_mode=True)


def test_step_mode_out_arguments_time_and_input_derivative(tmp_path):
    f = Slave3(tmp_path)
    s, vr = f.s, f.vr
    s.enterInitializationMode(startTime=2.0, stopTime=10.0)
    s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.enterStepMode()
    assert "no Event Mode" in f.text()
    assert s.getFloat64([vr["time"]]) == [2.0]
    with pytest.raises(FMICallException):
        s.setFloat64([vr["time"]], [3.0])
    s.setFloat64([vr["speed_ref"], vr["der(speed_ref)"]], [0.0, 1.5])
    assert s.getFloat64([vr["der(speed_ref)"]]) == [1.5]
    assert s.doStep(2.0, 1.0) == (False, False, False, 3.0)
    assert s.getFloat64([vr["time"]]) == [3.0]
    state = s.getFMUState()
    blob = s.serializeFMUState(state)
    s.doStep(3.0, 1.0)
    after = s.getFloat64([vr["vehicle_speed"], vr["fuel_mass"]])
    restored = s.deserializeFMUState(blob)
    s.setFMUState(restored)
    s.freeFMUState(restored)
    assert s.getFloat64([vr["time"], vr["der(speed_ref)"]]) == [3.0, 1.5]
    s.doStep(3.0, 1.0)
    assert s.getFloat64([vr["vehicle_speed"], vr["fuel_mass"]]) == after
    s.freeFMUState(state)
    with pytest.raises(FMICallException):
        s.doStep(4.0, 7.0)  # past stopTime
    assert "stopTime" in f.text()
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("name", ["HevPlant", "HevController"])
def test_fmi3_fmus_carry_the_three_platforms(name):
    import fmpy
    import zipfile
    fmu = fmu3_path(name)
    # fmpy 0.3.32 reports x86_64-linux and x86_64-windows by their FMI 2.0 names and does not look for ARM Linux.
    assert sorted(fmpy.supported_platforms(str(fmu))) == ["linux64", "win64"]
    with zipfile.ZipFile(fmu) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
    assert binaries == [f"binaries/aarch64-linux/{name}.so", f"binaries/x86_64-linux/{name}.so",
                        f"binaries/x86_64-windows/{name}.dll"]


def needed_libraries(elf):
    """The DT_NEEDED entries of a 64-bit little-endian ELF shared object, read without tools."""
    def u(off, n):
        return int.from_bytes(elf[off:off + n], "little")
    assert elf[:4] == b"\x7fELF" and elf[4] == 2 and elf[5] == 1
    shoff, shentsize, shnum = u(0x28, 8), u(0x3A, 2), u(0x3C, 2)
    sections = [(u(shoff + i * shentsize + 4, 4), u(shoff + i * shentsize + 0x18, 8),
                 u(shoff + i * shentsize + 0x20, 8), u(shoff + i * shentsize + 0x28, 4)) for i in range(shnum)]
    dyn = next(s for s in sections if s[0] == 6)  # SHT_DYNAMIC; its sh_link is the string table
    strtab = sections[dyn[3]][1]
    out = []
    for off in range(dyn[1], dyn[1] + dyn[2], 16):
        tag, val = u(off, 8), u(off + 8, 8)
        if tag == 1:  # DT_NEEDED
            end = elf.index(b"\0", strtab + val)
            out.append(elf[strtab + val:end].decode())
    return out


@pytest.mark.parametrize("name", ["HevPlant", "HevController"])
def test_aarch64_binary_needs_only_glibc_and_the_gcc_unwinder(name):
    import zipfile
    with zipfile.ZipFile(fmu3_path(name)) as z:
        elf = z.read(f"binaries/aarch64-linux/{name}.so")
    assert int.from_bytes(elf[0x12:0x14], "little") == 183  # EM_AARCH64
    assert sorted(needed_libraries(elf)) == ["libc.so.6", "libgcc_s.so.1", "libm.so.6"]


@pytest.mark.parametrize("name", ["HevPlant", "HevController"])
def test_fmutool_check_is_clean(name):
    """fmu-manipulation-toolbox's conformity (XSD) and semantic checks of FMI 3.0, nothing logged above INFO."""
    import os
    import pathlib
    import subprocess
    exe = pathlib.Path(os.sys.executable).parent / "fmutool"
    r = subprocess.run([str(exe), "-input", str(fmu3_path(name)), "-check"], capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    levels = [line.split("|", 1)[0].strip() for line in out.splitlines() if "|" in line]
    assert all(lv == "INFO" for lv in levels), out
    assert "seems to be compliant with FMI-3.0" in out, out
    assert "No semantic error against the FMI-3 standard" in out, out
