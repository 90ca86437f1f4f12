"""`cargo xtask cross-check`: the vendor tree in the FMI cross-check layout passes fmpy's validator with no
problem, another importer (fmpy) reproduces our references, and our importer's result for an FMU we did not write
(the pythonfmu plant) is the one fmpy computes."""

import os
import pathlib
import subprocess

import fmpy
import numpy as np
import pytest
from fmpy.cross_check.validate_vendor_repo import read_csv, validate_repo
from fmpy.util import read_ref_opt_file

from conftest import ROOT


@pytest.fixture(scope="module")
def vendor(tmp_path_factory):
    out = tmp_path_factory.mktemp("xc") / "vendor"
    r = subprocess.run(["cargo", "xtask", "cross-check", "--out", str(out)], cwd=ROOT, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr + r.stdout
    return out


def model_dirs(root, pattern):
    return sorted(p.parent for p in root.glob(pattern))


def test_fmpy_validator_finds_no_problem(vendor):
    fmu_count, result_count, problems = validate_repo(str(vendor))
    assert problems == []
    ours = model_dirs(vendor, "fmus/*/cs/*/hevsim/*/*/*.fmu")
    platforms = {p.parts[-4] for p in ours if p.parts[-6] == "2.0"}
    assert {"linux64"} <= platforms
    # Every platform our FMI 2.0 FMUs have binaries for, both models each; plus the pythonfmu plant.
    assert len([p for p in ours if p.parts[-6] == "2.0"]) == 2 * len(platforms)
    assert fmu_count == len(ours) + 1
    assert result_count == 1
    for d in ours:
        m = d.name
        for f in [f"{m}.fmu", f"{m}_in.csv", f"{m}_ref.csv", f"{m}_ref.opt", f"{m}_cc.log", "ReadMe.md"]:
            assert (d / f).is_file(), d / f
        assert "0 problems" in (d / f"{m}_cc.log").read_text()
    res = model_dirs(vendor, "results/2.0/cs/linux64/hevsim/*/pythonfmu/*/ThirdPartyCar/passed")
    assert len(res) == 1
    assert (res[0] / "ThirdPartyCar_out.csv").is_file() and (res[0] / "ReadMe.md").is_file()


def simulate_like_a_cross_check(d, model):
    ref = read_csv(d / f"{model}_ref.csv")
    opt = read_ref_opt_file(d / f"{model}_ref.opt")
    res = fmpy.simulate_fmu(str(d / f"{model}.fmu"), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                            step_size=opt["StepSize"], output_interval=opt["StepSize"],
                            input=read_csv(d / f"{model}_in.csv"), output=list(ref.dtype.names[1:]))
    return res, ref


def test_fmpy_reproduces_our_references(vendor):
    """fmpy's simulate_fmu, as a cross-check importer runs it (inputs at the start of each step), gives our
    references bit for bit: hevsim run-fmu does the same calls."""
    dirs = model_dirs(vendor, "fmus/2.0/cs/linux64/hevsim/*/*/*.fmu")
    dirs += model_dirs(vendor, "fmus/3.0/cs/x86_64-linux/hevsim/*/*/*.fmu")
    for d in dirs:
        res, ref = simulate_like_a_cross_check(d, d.name)
        assert len(res) == len(ref)
        for name in ref.dtype.names:
            assert np.array_equal(res[name], ref[name]), f"{d.name} {name}"


def test_fmi3_references_are_the_fmi2_ones(vendor):
    """Our FMI 3.0 FMUs (when built) are the FMI 2.0 ones behind another interface: same inputs, same reference
    bits. fmpy's validator skips FMI 3.0 folders, so this and the test above are their check."""
    for d3 in model_dirs(vendor, "fmus/3.0/cs/*/hevsim/*/*/*.fmu"):
        m = d3.name
        (d2,) = model_dirs(vendor, f"fmus/2.0/cs/linux64/hevsim/*/{m}/*.fmu")
        for suffix in ["_in.csv", "_ref.csv", "_ref.opt"]:
            assert (d3 / f"{m}{suffix}").read_bytes() == (d2 / f"{m}{suffix}").read_bytes(), f"{d3} {suffix}"
        assert "0 problems" in (d3 / f"{m}_cc.log").read_text()


def test_our_result_for_the_pythonfmu_plant_is_fmpys(vendor):
    (d,) = model_dirs(vendor, "fmus/2.0/cs/linux64/pythonfmu/*/ThirdPartyCar/*.fmu")
    (r,) = model_dirs(vendor, "results/2.0/cs/linux64/hevsim/*/pythonfmu/*/ThirdPartyCar/passed")
    ref = read_csv(d / "ThirdPartyCar_ref.csv")
    out = read_csv(r / "ThirdPartyCar_out.csv")
    assert ref.dtype.names == out.dtype.names
    for name in ref.dtype.names:
        assert np.array_equal(out[name], ref[name]), name
    # The comparison can fail: the car moved and burned fuel.
    assert out["odometer_m"][-1] > 1000 and out["fuel_total_g"][-1] > 10
