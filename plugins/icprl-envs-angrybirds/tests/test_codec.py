"""The shot codec: canonical text, JSON form, validation, hostile input rejected fast and never run."""

import time

import numpy as np
import pytest

from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_angrybirds.codec import AngryBirdsCodec, Shot

codec = AngryBirdsCodec()


def test_is_an_action_codec():
    assert isinstance(codec, ActionCodec)


@pytest.mark.parametrize("text", [
    "[shoot(angle=45, power=0.8)]",
    "[shoot(power=0.8, angle=45)]",
    "Action: [ shoot( angle = 45 , power = .80 ) ]",
    "```\n[shoot(angle=45, power=0.8)]\n```",
    "shoot(angle=45, power=0.8)",
    "I aim high. [shoot(angle=45.2, power=0.801)]",
    '{"angle": 45, "power": 0.8}',
])
def test_parse_forms(text):
    assert codec.parse(text) == Shot(angle=45, power=0.8)


def test_format_is_canonical():
    shot = codec.parse("[shoot(angle=7, power=1)]")
    assert codec.format(shot) == "[shoot(angle=7, power=1.00)]"
    assert codec.format(codec.parse(codec.format(shot))) == codec.format(shot)


@pytest.mark.parametrize("text, message", [
    ("[shoot(angle=91, power=0.5)]", "angle must be between 0 and 90"),
    ("[shoot(angle=-5, power=0.5)]", "angle must be between 0 and 90"),
    ("[shoot(angle=45, power=1.5)]", "power must be between 0 and 1"),
    ("[shoot(angle=45)]", "exactly angle= and power="),
    ("[shoot(angle=45, power=0.5, spin=1)]", "exactly angle= and power="),
    ("[shoot(45, 0.5)]", "keyword arguments only"),
    ("[fire(angle=45, power=0.5)]", "unknown action 'fire'"),
    ("[shoot(angle=40+5, power=0.5)]", "literal number"),
    ("[shoot(angle='45', power=0.5)]", "must be a number"),
    ("[shoot(angle=True, power=0.5)]", "must be a number"),
    ("[shoot(angle=45, power=0.5)] [shoot(angle=10, power=0.5)]", "one shot"),
    ("[shoot(angle=45, power=0.5); shoot(angle=1, power=1)]", "2 statements"),
    ("[os.system('rm -rf /')]", "only shoot"),
    ("[shoot(angle=1e999, power=0.5)]", "finite"),
    ('{"angle": 45}', "exactly \"angle\" and \"power\""),
    ('{"angle": NaN, "power": 0.5}', "finite"),
    ("", "no shot found"),
    ("I don't know", "no shot found"),
])
def test_invalid_actions_say_why(text, message):
    with pytest.raises(InvalidAction, match=message):
        codec.parse(text)


HOSTILE = [
    "[__import__('os').system('touch /tmp/angrybirds_pwned')]",
    "[shoot(angle=__import__('os').system('touch /tmp/angrybirds_pwned'), power=1)]",
    "[exec(\"open('/tmp/angrybirds_pwned','w')\")]",
    "[shoot(angle=(lambda: open('/tmp/angrybirds_pwned', 'w'))(), power=1)]",
    "[shoot(angle=9" + "9" * 5000 + ", power=1)]",
    "[shoot(angle=10**10**10, power=1)]",
    "[" + "(" * 100_000 + ")" * 100_000 + "]",
    "[" + "(" * 4000 + ")" * 4000 + "]",  # under the length limit: the nesting guard stops it before ast
    "[shoot(angle=" + "(" * 12 + "1" + ")" * 12 + ", power=1)]",
    '{"angle": ' + "[" * 4000 + "]" * 4000 + ', "power": 1}',
    "[shoot(angle=" + "-" * 50_000 + "1, power=1)]",
    "A" * 1_000_000,
    "[shoot(angle=45, power=0.5)]" + " " * 1_000_000,
    '{"angle": ' + "[" * 50_000 + "]" * 50_000 + ', "power": 1}',
    '{"angle": 1e400, "power": 1}',
]


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_text_is_rejected_quickly_and_never_runs(text, tmp_path):
    start = time.perf_counter()
    with pytest.raises(InvalidAction) as err:
        codec.parse(text)
    assert time.perf_counter() - start < 1.0
    assert len(str(err.value)) < 300
    import os
    assert not os.path.exists("/tmp/angrybirds_pwned")


def test_discretized_space_and_sampling():
    space = codec.actions()
    assert len(space) == 91 * 101 == len(set(space))
    rng = np.random.default_rng(0)
    for _ in range(50):
        assert codec.sample(rng) in set(space)


def test_neighbors_are_the_perturbation_set():
    rng = np.random.default_rng(0)
    center = Shot(angle=45, power=0.5)
    around = codec.neighbors(center, 12, rng)
    assert len(around) == 8 and center not in around
    assert {(s.angle, s.power) for s in around} == {(a, p) for a in (40, 45, 50) for p in (0.4, 0.5, 0.6)} - {(45, 0.5)}
    assert all(codec.distance(center, s) == pytest.approx(1.0) for s in around)
    assert len(codec.neighbors(center, 3, rng)) == 3
    corner = codec.neighbors(Shot(angle=0, power=1.0), 12, rng)
    assert {(s.angle, s.power) for s in corner} == {(5, 1.0), (0, 0.9), (5, 0.9)}


def test_mock_follows_deephy():
    rng = np.random.default_rng(1)
    shots = [codec.parse(codec.mock(rng, [])) for _ in range(400)]
    assert min(s.power for s in shots) >= 0.5 and max(s.power for s in shots) <= 1.0
    assert min(s.angle for s in shots) <= 5 and max(s.angle for s in shots) >= 85
