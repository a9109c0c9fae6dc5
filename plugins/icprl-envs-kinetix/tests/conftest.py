"""Shared fixtures: small hand-built levels, and the official level folder when it is available."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from icprl_envs_kinetix.build_tasks import BLUE, FIXED, GREEN, RED, LevelBuilder
from icprl_envs_kinetix.tasks import official_level_dir


def official_dir() -> Path | None:
    """The official levels: an installed kinetix-env, or $KINETIX_LEVEL_DIR (a wheel's unpacked kinetix/levels)."""
    found = os.environ.get("KINETIX_LEVEL_DIR")
    if found and Path(found, "s").is_dir():
        return Path(found)
    return official_level_dir()


@pytest.fixture
def level_dir() -> Path:
    found = official_dir()
    if found is None:
        pytest.skip("official Kinetix levels not present: install kinetix-env (--no-deps) or set KINETIX_LEVEL_DIR")
    return found


def drop_level(target_roles: tuple[int, ...]):
    """A green ball above fixed targets of the given roles, side by side under it."""
    b = LevelBuilder()
    b.ball(2.5, 2.0, 0.2, role=GREEN)
    width = 1.0 / len(target_roles)
    for k, role in enumerate(target_roles):
        b.box(2.0 + width * (k + 0.5), 1.0, width, 0.2, role=role, fixed=FIXED)
    return b.level()


@pytest.fixture
def blue_drop():
    return drop_level((BLUE,))


@pytest.fixture
def red_drop():
    return drop_level((RED,))


@pytest.fixture
def tie_drop():
    return drop_level((BLUE, RED))


@pytest.fixture
def motor_wheel():
    """A green wheel on a fixed hub, driven by one motor on binding 0 (speed 1: 6 rad/s)."""
    b = LevelBuilder()
    hub = b.box(2.5, 2.5, 0.1, 0.1, fixed=True)
    wheel = b.ball(2.5, 2.5, 0.2, role=GREEN)
    b.joint(hub, wheel, (2.5, 2.5), motor=True, speed=1.0)
    return b.level()
