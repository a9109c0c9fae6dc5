from icprl_core import hookimpl


@hookimpl
def icprl_register_environments(register):
    register("toss", dict)
