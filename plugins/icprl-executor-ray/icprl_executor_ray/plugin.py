"""Registers the executor `ray`. Imports nothing heavy: ray loads when the executor is built."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy


@hookimpl
def icprl_register_executors(register):
    register("ray", lazy("icprl_executor_ray.executor:RayExecutor"))
