"""The extension points of ICPRL. Every hook hands the plugin a `register` callback (or the CLI group).

`register(name, factory, **meta)`: `factory(**options)` builds the component; `name` is what users type. The meta
the core reads: `fingerprint=f`, `f(**options) -> str`, what the options resolve to (a checkpoint's digest), which a
run's provenance.json records so that `--resume` refuses a changed component (envs, policies, world models);
`trainer=` for `icprl train-wm` (world models); `gym_id=` (environments).
"""

import pluggy

hookspec = pluggy.HookspecMarker("icprl")


@hookspec
def icprl_register_environments(register):
    """Register environments: `register("phyre", PhyreEnv, gym_id="icprl/PHYRE-v0")`; `factory(**options)` → env."""


@hookspec
def icprl_register_policies(register):
    """Register policies: `register("mock", MockPolicy)`; the factory takes the `--policy-option`s as keywords."""


@hookspec
def icprl_register_world_models(register):
    """Register world models: `register("oracle", OracleWorldModel)`."""


@hookspec
def icprl_register_scoring_strategies(register):
    """Register scoring strategies: `register("lcb", LCBStrategy)`."""


@hookspec
def icprl_register_executors(register):
    """Register executors, where episodes run: `register("local", LocalExecutor)`; factory(workers=W, **options)."""


@hookspec
def icprl_register_annotators(register):
    """Register world-model data annotators: `register("template", TemplateAnnotator)`."""


@hookspec
def icprl_register_commands(cli):
    """Add subcommands to the `icprl` click group."""
