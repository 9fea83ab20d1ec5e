"""What a problem asks to keep clear: :func:`collision_setup` gathers the obstacles (as
:class:`~.shapes.Shape`), the links' geometry (:func:`~.geometry.collision_model`) and the
margin, once per problem, for the planner, the checks and the report.

When the links take part: whenever the problem has a ``model.collision`` section, and, for a
URDF model, whenever the task has obstacles (a URDF names its links' collision geometry; a
real arm hits things with its elbow, not only its tool). A builtin or Lagrangian model
without ``model.collision`` keeps only its tool point out of the obstacles, as before.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..errors import ConfigError

if TYPE_CHECKING:
    from ..models.model import Model
    from .geometry import CollisionModel
    from .shapes import Shape

#: the spec a URDF model gets when the task has obstacles and the file no model.collision
DEFAULTS = {"links": {}, "ignore": [], "self": True, "min_distance": 0.01, "radius": 0.05,
            "package_dirs": [], "pieces": None}


@dataclass
class Collision:
    """``links``: the link geometry (None: only the tool point is kept clear);
    ``obstacles``: the task's obstacles; ``margin`` (m): the clearance every link keeps
    (``model.collision.min_distance``); ``tool_margin``: the tool point's (0 without link
    geometry: the tool point may touch, as it always could); ``notes``: every geometry
    fallback taken (which link, which file, what stands in), one sentence each."""

    links: "CollisionModel | None"
    obstacles: list["Shape"] = field(default_factory=list)
    margin: float = 0.0
    tool_margin: float = 0.0
    spec: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    task: object = None          # the task (start and goal: pairs touching there)
    #: pairs the planner left out of its rows, ``{"a", "b", "why"}`` (set when the plan's
    #: pairs are built, :class:`~workbench.plan.clearance.PlanCollision`)
    dropped_pairs: list = field(default_factory=list)
    #: link-obstacle pairs of a link fixed to the base (the same distance at every q), left
    #: out of planning and checks, ``{"a", "b", "why"}``
    fixed_pairs: list = field(default_factory=list)


def collision_setup(problem, model: "Model") -> Collision | None:
    """The problem's :class:`Collision`, or None when there is nothing to keep clear."""
    task = problem.task
    shapes = task.obstacle_shapes()
    given = problem.model.collision
    is_urdf = problem.model.urdf is not None
    if given is None and not (shapes and is_urdf):
        return Collision(None, shapes, task=task) if shapes else None
    spec = dict(DEFAULTS)
    if given is not None:
        spec.update(given.model_dump(by_alias=True))
        spec["links"] = {k: v.model_dump(exclude_none=True) for k, v in given.links.items()}
    from .geometry import collision_model

    urdf = model.source.get("urdf") if is_urdf else None
    cm = collision_model(model, spec if given is not None else {**spec, "self": False},
                         urdf_path=urdf, package_dirs=tuple(spec["package_dirs"]),
                         problem_dir=problem.base_dir)
    if cm is None:
        if given is not None:
            raise ConfigError("this model has no links to give geometry to (a URDF model or "
                              "a builtin chain has them; a Lagrangian model has only its tool)",
                              "model.collision")
        return Collision(None, shapes, task=task) if shapes else None
    from .. import limits

    n = len(cm.owner) * len(shapes) + len(cm.self_pairs)
    limits.check("collision.pairs", n, "model.collision",
                 f"pairs to keep apart ({len(cm.owner)} link capsules x {len(shapes)} "
                 f"obstacles + {len(cm.self_pairs)} self pairs)")
    margin = float(spec["min_distance"])
    return Collision(cm, shapes, margin, margin, spec, list(cm.notes), task)
