"""The Ray driver of `hevsim sweep --ray ADDRESS`.

`hevsim sweep` writes a job file (the cluster address, the files to send, the points to run, the output folder)
and runs ``python -m hevsim_ray JOB``. See :mod:`hevsim_ray.driver`.
"""

from .driver import run_job

__all__ = ["run_job"]
