"""The collision inputs are bounded (issue 16's rule, workbench/limits.py): the number of
obstacles, the pairs kept apart and the size of a collision mesh are refused past their
limits with a message naming the key."""
from __future__ import annotations

import copy
from pathlib import Path

import pytest

from workbench.errors import ConfigError
from workbench.problem import problem_from_dict

DATA = Path(__file__).resolve().parents[1] / "data" / "collision"
PLANAR = {"model": {"builtin": "two_link_planar", "collision": {"radius": 0.05}},
          "task": {"start": {"q": [0.0, 0.0]}, "goal": {"q": [1.6, 0.0]}, "duration": 2.0,
                   "obstacles": [{"circle": {"center": [1.0, 0.9], "radius": 0.1}}]},
          "plan": {"intervals": 6}}
ARM = {"model": {"urdf": str(DATA / "arm.urdf"), "tip": "tcp", "base": "mount",
                 "collision": {"package_dirs": [str(DATA / "pkgs")]}},
       "task": {"start": {"q": [0.3, 0.4, 0.3, 0.0, 0.0]}, "goal": {"q": [-0.3, 0.6, 0.2, 0.2, 0.0]},
                "duration": 2.0, "obstacles": [{"sphere": {"center": [0.6, 0.6, 0.6], "radius": 0.05}}]},
       "plan": {"intervals": 6}}


def test_too_many_obstacles_are_refused_at_load_naming_the_key():
    raw = copy.deepcopy(PLANAR)
    raw["task"]["obstacles"] = [{"circle": {"center": [5.0 + k, 5.0], "radius": 0.1}}
                                for k in range(201)]
    with pytest.raises(ConfigError, match=r"task.obstacles.*201.*limit 200") as e:
        problem_from_dict(raw)
    assert "task.obstacles" in str(e.value)


def test_too_many_pairs_are_refused_naming_model_collision(monkeypatch):
    p = problem_from_dict(copy.deepcopy(ARM))
    assert p.collision() is not None           # under the default limit
    monkeypatch.setenv("WORKBENCH_LIMIT_COLLISION_PAIRS", "5")
    with pytest.raises(ConfigError, match=r"model.collision.*pairs to keep apart.*over the limit 5"):
        problem_from_dict(copy.deepcopy(ARM)).collision()      # checked at load


def test_a_collision_mesh_over_the_size_limit_is_refused_before_loading(monkeypatch):
    monkeypatch.setenv("WORKBENCH_LIMIT_COLLISION_MESH_BYTES", "10")
    with pytest.raises(ConfigError, match=r"model.urdf.*link1.stl.*size in bytes.*limit 10"):
        problem_from_dict(copy.deepcopy(ARM)).collision()
