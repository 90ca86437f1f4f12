"""The fmpy side of `cargo xtask cross-check` (run with the project's Python).

    cross_check.py reference FMU IN.csv OPT OUT.csv OUTPUTS   fmpy's simulation of FMU (the reference of an FMU
                                                             another tool exported)
    cross_check.py validate-fmu FMU LOG [strict]             fmpy.validation.validate_fmu's problems into LOG
                                                             (strict: a problem fails)
    cross_check.py verdict OUT.csv REF.csv OPT               fmpy's check of a result against its reference:
                                                             prints "passed" or the problem
"""

import sys

import fmpy
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import read_csv
from fmpy.util import read_ref_opt_file, write_csv
from fmpy.validation import validate_fmu


def reference(fmu, inputs, opt, out, outputs):
    o = read_ref_opt_file(opt)
    result = fmpy.simulate_fmu(fmu, start_time=o["StartTime"], stop_time=o["StopTime"], step_size=o["StepSize"],
                               output_interval=o["StepSize"], input=read_csv(inputs), output=outputs.split(","))
    write_csv(out, result)


def validate(fmu, log, strict=""):
    problems = validate_fmu(fmu)
    with open(log, "w") as f:
        f.write(f"fmpy {fmpy.__version__} fmpy.validation.validate_fmu: {len(problems)} problems\n")
        for p in problems:
            f.write(p + "\n")
    if problems and strict:
        sys.exit("\n".join(problems))


def verdict(out, ref, opt):
    o = read_ref_opt_file(opt)
    problem = validate_result(result=read_csv(out), reference=read_csv(ref), t_start=o["StartTime"],
                              t_stop=o["StopTime"])
    print("passed" if problem is None else problem)


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    {"reference": reference, "validate-fmu": validate, "verdict": verdict}[cmd](*args)
