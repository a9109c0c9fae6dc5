"""Plugin discovery through installed entry points: install, uninstall, broken, blocked, duplicate names."""

from venvs import PluginVenv


def names(listing, kind):
    return {item["name"]: item for item in listing[kind]}


def test_list_json_has_the_builtins_with_distribution_and_version(plugin_venv: PluginVenv):
    listing = plugin_venv.listing()
    assert set(listing) == {"environments", "policies", "world_models", "scoring_strategies", "executors",
                            "annotators", "broken"}
    assert names(listing, "policies")["mock"]["distribution"] == "icprl"
    assert {"perturbation", "lcb"} <= set(names(listing, "scoring_strategies"))
    assert "oracle" in names(listing, "world_models") and "local" in names(listing, "executors")
    toss = names(listing, "environments")["toss"]
    assert (toss["distribution"], toss["version"]) == ("icprl-testenv", "0.3.0")


def test_a_plugin_appears_after_install_and_is_gone_after_uninstall(fresh_venv: PluginVenv):
    assert "toss" not in names(fresh_venv.listing(), "environments")
    fresh_venv.install("icprl-testenv")
    listing = fresh_venv.listing()
    assert "toss" in names(listing, "environments") and "optimist" in names(listing, "scoring_strategies")
    fresh_venv.uninstall("icprl-testenv")
    listing = fresh_venv.listing()
    assert "toss" not in names(listing, "environments") and "optimist" not in names(listing, "scoring_strategies")


def test_a_broken_plugin_is_listed_with_its_error_named_by_an_unknown_name_and_the_others_still_run(fresh_venv: PluginVenv, tmp_path):
    fresh_venv.install("icprl-testenv")
    fresh_venv.install("icprl-broken")
    listing = fresh_venv.listing()
    broken = names(listing, "broken")["broken"]
    assert broken["distribution"] == "icprl-broken" and "broken on purpose" in broken["error"]
    result = fresh_venv.icprl("bench", "--env", "toss", "--tasks", "2", "--out", str(tmp_path / "run"), check=True)
    assert "toss: S.R.@1" in result.stdout
    text = fresh_venv.icprl("list").stdout
    assert "broken plugins:" in text and "broken on purpose" in text
    unknown = fresh_venv.icprl("bench", "--env", "its-env", "--tasks", "1", "--out", str(tmp_path / "other"))
    assert unknown.returncode != 0  # the env a user asks for may be the broken plugin's: the line says why it is gone
    assert "unknown environment 'its-env'" in unknown.stderr and "failed to load: broken (icprl-broken" in unknown.stderr


def test_disable_plugins_blocks_them_by_name(plugin_venv: PluginVenv):
    listing = plugin_venv.listing(env={"ICPRL_DISABLE_PLUGINS": "testenv, lcb_missing,mock"})
    assert "toss" not in names(listing, "environments")
    assert "mock" not in names(listing, "policies")
    assert "oracle" in names(listing, "world_models")


def test_two_plugins_registering_one_name_is_an_error_naming_both(fresh_venv: PluginVenv):
    fresh_venv.install("icprl-testenv")
    fresh_venv.install("icprl-dupe")
    result = fresh_venv.icprl("list")
    assert result.returncode != 0
    assert "icprl-testenv" in result.stderr and "icprl-dupe" in result.stderr and "'toss'" in result.stderr


def test_a_third_party_strategy_is_usable_by_name(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    plugin_venv.icprl("bench", "--env", "toss", "--tasks", "3", "--world-model", "oracle", "--strategy", "optimist",
                      "--samples", "8", "--out", str(out), check=True)
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["toss"]["strategy"] == "optimist" and summary["toss"]["world_model"] == "oracle"


def test_a_plugin_object_can_be_registered_in_process():
    import icprl_testenv.plugin as toss_plugin

    from icprl_core.plugins import Registry

    reg = Registry()
    reg.register_plugin(toss_plugin, "testenv", "icprl-testenv")
    assert reg.get("environments", "toss").distribution == "icprl-testenv"
    assert "optimist" in reg.names("scoring_strategies")
    env = reg.make_environment("toss")
    assert env.task_ids("test")
