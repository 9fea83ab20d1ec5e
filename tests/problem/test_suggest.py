"""A key typo is answered with the close known keys ("did you mean 'duration'?") at every
level of the schema: the top level, a section, a nested mapping, a list item, a mapping form
of a number (task.duration), the model section, a suite file; a --set typo too."""
from __future__ import annotations

import pytest

from workbench.errors import ConfigError
from workbench.problem import load_problem, problem_from_dict

from support import PROBLEMS, make

CASES = {
    "top level": (make(taks={}), r"^\(top level\): unknown key 'taks'; did you mean 'task'"),
    "section": (make(task__duraton=2.0),
                r"^task: unknown key 'duraton'; did you mean 'duration'\?"),
    "nested": (make(track={"gains": {"kpp": 1}}),
               r"^track\.gains: unknown key 'kpp'; did you mean 'kp'"),
    "list item": (make(task__waypoints=[{"t": 1, "q": 0, "toll": 0}]),
                  r"^task\.waypoints\[0\]: unknown key 'toll'; did you mean 'tol'\?"),
    "shape in a list": (make(task__obstacles=[{"circle": {"center": [0, 1], "radius": 0.1,
                                                          "radus": 1}}]),
                        r"^task\.obstacles\[0\]\.circle: unknown key 'radus'; "
                        r"did you mean 'radius'"),
    "free duration": (make(task__duration={"free": True, "mx": 3}),
                      r"^task\.duration: unknown key 'mx'; did you mean 'max'"),
    "model section": ({**make(), "model": {"builtin": "two_link_planar", "parms": {}}},
                      r"^model: unknown key 'parms'; did you mean 'params'"),
    "refine": (make(plan={"refine": {"tool": 1e-6}}),
               r"^plan\.refine: unknown key 'tool'; did you mean 'tol'"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_a_key_typo_gets_did_you_mean(name):
    raw, pattern = CASES[name]
    with pytest.raises(ConfigError, match=pattern):
        problem_from_dict(raw, resolve=False)


def test_a_far_key_lists_what_the_mapping_takes():
    with pytest.raises(ConfigError, match=r"^track\.gains: unknown key 'zzz' \(expected one "
                                          r"of kp, kd\)"):
        problem_from_dict(make(track={"gains": {"zzz": 1}}), resolve=False)


def test_a_set_typo_gets_did_you_mean():
    with pytest.raises(ConfigError, match=r"task: unknown key 'duraton'; did you mean 'duration'"):
        load_problem(PROBLEMS / "two_link_swingup.yaml", overrides={"task.duraton": "2"},
                     resolve=False)


def test_a_suite_key_typo_gets_did_you_mean(tmp_path):
    from workbench.bench.suite import load_suite
    f = tmp_path / "s.yaml"
    msd = PROBLEMS / "mass_spring_damper.yaml"
    f.write_text(f"name: s\nrepeat: 2\nproblems: [{{file: {msd}}}]\n")
    with pytest.raises(ConfigError, match=r"unknown key 'repeat'; did you mean 'repeats'"):
        load_suite(f)
