"""Every registry member is a choice the problem file accepts, and every choice the problem file
offers has a registry member (the names are those of :mod:`workbench.choices`)."""
from __future__ import annotations

import typing
from pathlib import Path

import pytest
import yaml

from workbench import choices
from workbench.checks import CHECKS
from workbench.errors import ConfigError
from workbench.plan.solvers import SOLVERS
from workbench.plan.transcriptions import TRANSCRIPTIONS
from workbench.problem import problem_from_dict
from workbench.problem.schema import ChecksSpec, PlanSpec, ReportSpec, RetimeSpec, TrackSpec
from workbench.report.plots import PLOT_FUNCTIONS
from workbench.retime.methods import METHODS
from workbench.track.controllers import CONTROLLERS

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _literal(annotation) -> tuple:
    """The choices of a ``Literal[...]`` (or of ``list[Literal[...]]``)."""
    if typing.get_origin(annotation) is list:
        (annotation,) = typing.get_args(annotation)
    assert typing.get_origin(annotation) is typing.Literal, annotation
    return typing.get_args(annotation)


# key -> (registry, the schema's model, its field, the names)
CASES = {
    "plan.method": (TRANSCRIPTIONS, PlanSpec, "method", choices.PLAN_METHODS),
    "plan.solver": (SOLVERS, PlanSpec, "solver", choices.PLAN_SOLVERS),
    "retime.method": (METHODS, RetimeSpec, "method", choices.RETIME_METHODS),
    "track.controller": (CONTROLLERS, TrackSpec, "controller", choices.TRACK_CONTROLLERS),
    "report.plots": (PLOT_FUNCTIONS, ReportSpec, "plots", choices.PLOTS),
}


@pytest.mark.parametrize("key", CASES)
def test_schema_choices_are_the_registry(key):
    registry, spec, field, names = CASES[key]
    offered = _literal(spec.model_fields[field].annotation)
    assert set(registry) == set(offered), key     # no member refused, no choice without one
    assert tuple(registry) == tuple(offered) == names


@pytest.mark.parametrize("key", CASES)
def test_every_member_is_accepted_and_an_unknown_name_refused(key):
    registry, spec, field, _ = CASES[key]
    many = field == "plots"
    for name in registry:
        kwargs = {field: [name] if many else name}
        if spec is PlanSpec and name == "radau":
            kwargs["degree"] = 3
        assert getattr(spec(**kwargs), field) == ([name] if many else name)
    section, _, sub = key.partition(".")
    raw = yaml.safe_load((PROBLEMS / "two_link_swingup.yaml").read_text())
    raw.setdefault(section, {})[sub] = ["no_such_name"] if many else "no_such_name"
    with pytest.raises(ConfigError) as err:
        problem_from_dict(raw, resolve=False)
    text = str(err.value)
    assert key in text, text                       # the message names the key ...
    for name in registry:                          # ... and the choices
        assert name in text, (name, text)


def test_checks_are_the_fields_of_the_checks_section():
    fields = [f for f in ChecksSpec.model_fields if f != "press_settle"]
    assert tuple(fields) == CHECKS == choices.CHECKS


def test_a_registry_that_disagrees_is_refused():
    choices.check_registry("plan.solver", {"ipopt": 1, "fatrop": 2, "sqp": 3}, choices.PLAN_SOLVERS)
    with pytest.raises(RuntimeError, match="plan.solver.*'extra'"):
        choices.check_registry("plan.solver", {"ipopt": 1, "fatrop": 2, "sqp": 3, "extra": 4},
                               choices.PLAN_SOLVERS)
