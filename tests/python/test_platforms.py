"""The platforms fmpy sees in each FMU: linux64 and win64, as `cargo xtask fmus` packs them when the Windows toolchain
is present (`cargo xtask test` installs it), and a modelDescription.xml that names the binaries' model identifier."""

import zipfile

import fmpy
import pytest


@pytest.mark.parametrize("name", ["plant_fmu", "controller_fmu"])
def test_fmpy_finds_linux64_and_win64(name, request):
    fmu = request.getfixturevalue(name)
    assert sorted(fmpy.supported_platforms(str(fmu))) == ["linux64", "win64"]
    md = fmpy.read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
    assert binaries == [f"binaries/linux64/{ident}.so", f"binaries/win64/{ident}.dll"]
