"""The URDF reader: pinocchio parses the file, :mod:`.chain` builds the CasADi dynamics.

``pin.buildModelFromUrdf`` (no geometry — meshes are not shipped) gives the kinematic tree
with fixed joints already merged: per moving joint its placement in the parent joint frame
(``jointPlacements``), the body's spatial inertia in the joint frame (``inertias``), the joint
type, and the limits.  Each joint becomes a :class:`~.chain.Joint`; the motion subspace
(axis) is read from pinocchio's local joint Jacobian, so aligned (RX/RY/RZ, PX/PY/PZ,
RUBX/…) and unaligned joints are handled alike.  Continuous joints (pinocchio's
``RevoluteUnbounded*``, nq = 2 as (cos θ, sin θ)) become one angle θ.

``<dynamics damping="d" friction="f_c">`` (pinocchio's ``model.damping`` / ``friction``) is the
joint's dissipation: viscous damping as the Rayleigh function F = ½ Σ dᵢ q̇ᵢ² (∂F/∂q̇ = D q̇)
and Coulomb friction f_c sign(q̇), smooth (f_c tanh(q̇ / ε), ε = :data:`~.chain.FRICTION_EPS`)
in the model's Functions; see :func:`load_urdf`.  pinocchio's own algorithms (rnea, aba)
leave both out.
"""
from __future__ import annotations

import os
from functools import partial
from typing import Mapping

import numpy as np

from .. import limits
from ..errors import ConfigError
from .bodies import Chain, Inertia, Joint
from .chain import FRICTION_EPS, chain_model, joint_positions
from .model import Model
from .sanity import check_model, link_inertia_problems

# pinocchio joint model short names → (our type)
_PIN_TYPES = {
    "JointModelRX": "revolute", "JointModelRY": "revolute", "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelRUBX": "continuous", "JointModelRUBY": "continuous",
    "JointModelRUBZ": "continuous", "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic", "JointModelPY": "prismatic", "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
}
_PIN_NAMES = {
    "JointModelFreeFlyer": "floating", "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical", "JointModelSphericalZYX": "spherical",
    "JointModelTranslation": "translation", "JointModelHelical": "helical",
    "JointModelHelicalUnaligned": "helical", "JointModelUniversal": "universal",
}


def _finite_or_inf(x: float, sign: float) -> float:
    x = float(x)
    return sign * np.inf if (not np.isfinite(x) or abs(x) >= 1e300) else x


def _rate_limit(x: float) -> float:
    # URDF velocity/effort 0 (or missing) means "not given": unlimited
    x = float(x)
    return np.inf if (not np.isfinite(x) or x <= 0 or x >= 1e300) else x


def _joint_kind(pm, i: int) -> str:
    short = pm.joints[i].shortname()
    if short in _PIN_TYPES:
        return _PIN_TYPES[short]
    kind = _PIN_NAMES.get(short, short)
    raise ConfigError(f"joint '{pm.names[i]}' has unsupported type '{kind}' ({short}); "
                      "supported: revolute, continuous, prismatic, fixed")


#: largest length (m) a URDF may give: origins, collision sizes (1e6 m = 1000 km)
MAX_LENGTH = limits.MAX_MAGNITUDE
#: largest |angle| (rad) of an origin's rpy (16 turns; beyond it the angle is noise)
MAX_ANGLE = limits.MAX_ANGLE
#: largest mass (kg) and |inertia entry| (kg m^2) of a link
MAX_MASS = limits.MAX_MASS


def _xml_numbers(el, attr: str, n: int, where: str, key: str) -> np.ndarray | None:
    text = el.get(attr)
    if text is None:
        return None
    try:
        v = np.array([float(x) for x in text.split()], float)
    except ValueError:
        v = np.array([])
    if v.size != n or not np.all(np.isfinite(v)):
        raise ConfigError(f"{where} {attr}={_short(text)}: expected {n} finite number"
                          f"{'s' if n > 1 else ''}", key)
    return v


def _short(text: str, k: int = 40) -> str:
    text = repr(text)
    return text if len(text) <= k else text[:k] + "...'"


def _check_origin(el, where: str, key: str) -> None:
    o = el.find("origin")
    if o is None:
        return
    xyz = _xml_numbers(o, "xyz", 3, f"{where} <origin>", key)
    if xyz is not None and np.max(np.abs(xyz)) > MAX_LENGTH:
        raise ConfigError(f"{where} <origin xyz={_short(o.get('xyz'))}>: each coordinate must "
                          f"be within +-{MAX_LENGTH:g} m", key)
    rpy = _xml_numbers(o, "rpy", 3, f"{where} <origin>", key)
    if rpy is not None and np.max(np.abs(rpy)) > MAX_ANGLE:
        raise ConfigError(f"{where} <origin rpy={_short(o.get('rpy'))}>: each angle must be "
                          f"within +-{MAX_ANGLE:g} rad", key)


def _check_geometry(g, where: str, key: str) -> None:
    """A ``<collision>``'s shape: sizes finite, > 0 (a capsule's length >= 0) and at most
    :data:`MAX_LENGTH`; a mesh's scale finite, non-zero and at most :data:`MAX_LENGTH`."""
    kind = g.tag
    attrs = {"sphere": [("radius", 1)], "box": [("size", 3)],
             "cylinder": [("radius", 1), ("length", 1)],
             "capsule": [("radius", 1), ("length", 1)], "mesh": [("scale", 3)]}.get(kind, [])
    for attr, n in attrs:
        v = _xml_numbers(g, attr, n, f"{where} <{kind}>", key)
        if v is None:
            continue
        elem = f"{where} <{kind} {attr}={_short(g.get(attr))}>"
        if kind == "mesh":
            if np.any(v == 0) or np.max(np.abs(v)) > MAX_LENGTH:
                raise ConfigError(f"{elem}: each scale must be non-zero and within "
                                  f"+-{MAX_LENGTH:g}", key)
            continue
        low_ok = np.all(v >= 0) if (kind == "capsule" and attr == "length") else np.all(v > 0)
        if not low_ok or np.max(v) > MAX_LENGTH:
            rel = ">= 0" if (kind == "capsule" and attr == "length") else "> 0"
            raise ConfigError(f"{elem}: must be {rel} and at most {MAX_LENGTH:g} m", key)


def check_urdf_xml(path, key: str = "urdf") -> None:
    """Read the URDF's XML (not pinocchio) and refuse what would crash or poison the model,
    naming the link or joint and its element: a file over the limit ``urdf.bytes`` (before
    reading it), more links + joints than the limit ``urdf.elements``; a non-finite number or one beyond :data:`MAX_LENGTH` (origins,
    collision sizes, mesh scales), :data:`MAX_ANGLE` (rpy) or :data:`MAX_MASS` (mass,
    inertia); a collision shape of size <= 0."""
    import xml.etree.ElementTree as ET

    path = os.fspath(path)
    name = os.path.basename(path)
    try:
        limits.check("urdf.bytes", os.path.getsize(path), key, f"{name}: size in bytes")
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ConfigError(f"cannot read URDF {path}: {exc}", key) from None
    links, joints = root.findall("link"), root.findall("joint")
    limits.check("urdf.elements", len(links) + len(joints), key,
                 f"{name}: links + joints ({len(links)} + {len(joints)})")
    for le in links:
        lw = f"{name}: link '{le.get('name')}'"
        ie = le.find("inertial")
        if ie is not None:
            _check_origin(ie, f"{lw} <inertial>", key)
            me = ie.find("mass")
            if me is not None:
                m = _xml_numbers(me, "value", 1, f"{lw} <mass>", key)
                if m is not None and abs(m[0]) > MAX_MASS:
                    raise ConfigError(f"{lw} <mass value={_short(me.get('value'))}>: must be "
                                      f"at most {MAX_MASS:g} kg", key)
            ine = ie.find("inertia")
            if ine is not None:
                for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
                    v = _xml_numbers(ine, a, 1, f"{lw} <inertia>", key)
                    if v is not None and abs(v[0]) > MAX_MASS:
                        raise ConfigError(f"{lw} <inertia {a}={_short(ine.get(a))}>: must be "
                                          f"within +-{MAX_MASS:g} kg m^2", key)
        for k, ce in enumerate(le.findall("collision")):
            cw = f"{lw} <collision> {k + 1}"
            _check_origin(ce, cw, key)
            ge = ce.find("geometry")
            if ge is not None and len(ge):
                _check_geometry(ge[0], cw, key)
    for je in joints:
        jw = f"{name}: joint '{je.get('name')}'"
        _check_origin(je, jw, key)
        ax = je.find("axis")
        if ax is not None:
            v = _xml_numbers(ax, "xyz", 3, f"{jw} <axis>", key)
            if v is not None and np.max(np.abs(v)) > MAX_LENGTH:
                raise ConfigError(f"{jw} <axis xyz={_short(ax.get('xyz'))}>: each component "
                                  f"must be within +-{MAX_LENGTH:g}", key)


def pin_model(path) -> "object":
    """pinocchio's model of the URDF at ``path`` (ConfigError if missing or unreadable, or
    refused by :func:`check_urdf_xml` before pinocchio reads it)."""
    import pinocchio as pin

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"URDF file not found: {path}")
    check_urdf_xml(path)
    try:
        return pin.buildModelFromUrdf(path)
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError on bad XML
        raise ConfigError(f"cannot read URDF {path}: {exc}") from exc


def _lock(pm, lock: Mapping[str, float]):
    import pinocchio as pin

    if not lock:
        return pm
    qref = pin.neutral(pm)
    ids = []
    for jname, val in lock.items():
        if not pm.existJointName(jname):
            movers = [pm.names[i] for i in range(1, pm.njoints)]
            raise ConfigError(f"lock: unknown joint '{jname}' (joints: {', '.join(movers)})",
                              "lock")
        jid = pm.getJointId(jname)
        kind = _joint_kind(pm, jid)
        iq = pm.joints[jid].idx_q
        v = float(val)
        if kind == "continuous":
            qref[iq], qref[iq + 1] = np.cos(v), np.sin(v)
        else:
            qref[iq] = v
        ids.append(jid)
    return pin.buildReducedModel(pm, sorted(ids), qref)


def urdf_chain(pm, base: str | None = None, mass_scale: float = 1.0, damping: bool = True,
               friction: bool = True) -> Chain:
    """Convert a (reduced) pinocchio model into a :class:`Chain`.

    ``damping`` / ``friction``: keep the URDF's ``<dynamics>`` values on the joints (False:
    0).  Not scaled by ``mass_scale``.

    Frames of the chain: every pinocchio frame, as (body, R, p) in its parent joint's frame.
    With ``base`` (a link fixed to the URDF root), all placements on the root are expressed
    relative to that link instead.
    """
    import pinocchio as pin

    for i in range(1, pm.njoints):
        _joint_kind(pm, i)      # raise on the first unsupported joint
    base_M = pin.SE3.Identity()
    base_name = pm.names[0]
    if base is not None:
        if not pm.existFrame(base):
            raise ConfigError(f"unknown base link '{base}' ({_few_frames(pm, base)})", "base")
        fb = frame_of(pm, base)
        if fb.parentJoint != 0:
            raise ConfigError(f"base link '{base}' moves with joint "
                              f"'{pm.names[fb.parentJoint]}'; the base must be the URDF root "
                              "or a link fixed to it", "base")
        base_M = fb.placement
        base_name = base
    bMo = base_M.inverse()
    data = pm.createData()
    q0 = pin.neutral(pm)
    pin.computeJointJacobians(pm, data, q0)
    joints = []
    for i in range(1, pm.njoints):
        kind = _joint_kind(pm, i)
        jm = pm.joints[i]
        Jloc = pin.getJointJacobian(pm, data, i, pin.ReferenceFrame.LOCAL)
        S = np.asarray(Jloc[:, jm.idx_v]).reshape(6)    # (v; ω) in pinocchio's order
        axis = S[:3] if kind == "prismatic" else S[3:]
        X = pm.jointPlacements[i]
        if pm.parents[i] == 0:
            X = bMo * X
        I = pm.inertias[i]
        inert = Inertia(I.mass, np.asarray(I.lever), np.asarray(I.inertia)).scaled(mass_scale)
        iq, iv = jm.idx_q, jm.idx_v
        if kind == "continuous":
            lo, hi = -np.inf, np.inf
        else:
            lo = _finite_or_inf(pm.lowerPositionLimit[iq], -1.0)
            hi = _finite_or_inf(pm.upperPositionLimit[iq], 1.0)
        d = _dissipation(pm.damping[iv], pm.names[i], "damping") if damping else 0.0
        fc = _dissipation(pm.friction[iv], pm.names[i], "friction") if friction else 0.0
        joints.append(Joint(pm.names[i], kind, axis, np.asarray(X.rotation),
                            np.asarray(X.translation), inert, parent=pm.parents[i] - 1,
                            lower=lo, upper=hi, velocity=_rate_limit(pm.velocityLimit[iv]),
                            effort=_rate_limit(pm.effortLimit[iv]), damping=d, friction=fc))
    chain = Chain(joints, base_name=base_name)
    for f in pm.frames:
        Xf = f.placement if f.parentJoint != 0 else bMo * f.placement
        chain.frames.setdefault(f.name, (int(f.parentJoint) - 1, np.asarray(Xf.rotation),
                                         np.asarray(Xf.translation)))
    return chain


def _dissipation(x, joint: str, key: str) -> float:
    x = float(x)
    if not (np.isfinite(x) and x >= 0):
        raise ConfigError(f"joint '{joint}': <dynamics {key}=\"{x:g}\"> must be a finite "
                          "number >= 0 (dissipation takes energy out)", "urdf")
    return x


def frame_of(pm, name: str):
    """The frame ``name`` of a pinocchio model: its link (BODY) frame where a joint or another
    frame has the same name (pinocchio's getFrameId raises on the ambiguity: SO-100's
    ``gripper`` is a link and a joint), else the one frame of that name."""
    import pinocchio as pin
    if pm.existFrame(name, pin.FrameType.BODY):
        return pm.frames[pm.getFrameId(name, pin.FrameType.BODY)]
    return next(f for f in pm.frames if f.name == name)


def _few_frames(pm, wanted: str | None = None, k: int = 60) -> str:
    """The frames a name may take: the closest matches to ``wanted`` first, then the links
    and the other frames (up to ``k``, then a count)."""
    import difflib

    import pinocchio as pin

    links = [f.name for f in pm.frames if f.type == pin.FrameType.BODY]
    rest = [f.name for f in pm.frames if f.type != pin.FrameType.BODY and f.name != "universe"]
    names = list(dict.fromkeys(links + rest))
    close = difflib.get_close_matches(wanted, names, n=3, cutoff=0.5) if wanted else []
    more = f", ... ({len(names)} in all)" if len(names) > k else ""
    head = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    return head + "available frames: " + ", ".join(names[:k]) + more


def load_urdf(path, tip: str, base: str | None = None, lock: Mapping[str, float] | None = None,
              gravity=(0.0, 0.0, -9.81), mass_scale: float = 1.0,
              name: str | None = None, damping: bool = True, friction: bool = True,
              friction_eps: float = FRICTION_EPS) -> Model:
    """Read a URDF into a :class:`Model` (CasADi SX dynamics of the moving joints).

    ``tip``: link or frame name of the tool (its origin is the model's fk, its rotation
    ``tip_R``).  ``base``: the URDF root link (default) or a link fixed to it; positions and
    ``gravity`` (3,) are in its frame.  ``lock``: ``{joint: value}`` joints held fixed
    (pinocchio's ``buildReducedModel``; their bodies merge into the parents).  ``mass_scale``
    multiplies every mass and rotational inertia (for model-error studies).

    Limits: URDF lower/upper (continuous: ±inf) → q bounds, velocity → dq_max, effort →
    tau_max (0 or missing → inf); ddq, dddq unlimited.  Joint types: revolute, continuous,
    prismatic (any axis); any other raises ConfigError naming the joint.

    Dissipation from ``<dynamics damping="d" friction="f_c">`` (per joint, default 0):
    ``damping`` (default True) adds the Rayleigh dissipation F = ½ Σ dᵢ q̇ᵢ², ∂F/∂q̇ = D q̇;
    ``friction`` (default True) adds Coulomb friction as f_c tanh(q̇ / ε) with ε =
    ``friction_eps`` rad/s (m/s for prismatic joints; default :data:`~.chain.FRICTION_EPS`
    = 0.01) in the model's Functions, and keeps f_c (``Model.coulomb``) for the tracking
    plant, which applies the exact f_c sign(q̇).  False leaves the term out (the problem
    file's ``model.damping`` / ``model.friction``).
    """
    path = os.fspath(path)
    pm = pin_model(path)
    if mass_scale <= 0 or not np.isfinite(mass_scale):
        raise ConfigError(f"mass_scale must be positive, got {mass_scale}", "mass_scale")
    pm = _lock(pm, dict(lock or {}))
    limits.check("model.joints", pm.nv, "model.urdf",
                 f"{os.path.basename(path)}: moving joints",
                 " (the symbolic dynamics grow as the cube of the count)")
    if not isinstance(tip, str) or not pm.existFrame(tip):
        raise ConfigError(f"unknown tip frame '{tip}' in {path} ({_few_frames(pm, tip)})", "tip")
    chain = urdf_chain(pm, base=base, mass_scale=mass_scale, damping=damping, friction=friction)
    import pinocchio as pin
    links = {}
    for f in pm.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint > 0:
            links.setdefault(int(f.parentJoint) - 1, f.name)
    bad = link_inertia_problems(chain, links)
    if bad:
        raise ConfigError("; ".join(bad) + " (not the inertia of a body)", "urdf")
    robot = name or os.path.splitext(os.path.basename(path))[0]
    src = {"urdf": path, "tip": tip}
    if base is not None:
        src["base"] = base
    if lock:
        src["lock"] = {k: float(v) for k, v in lock.items()}
    if mass_scale != 1.0:
        src["mass_scale"] = float(mass_scale)
    params = {"mass_scale": float(mass_scale)}
    if not damping:
        src["damping"] = False
    elif np.any(chain.damping != 0):
        params["damping"] = chain.damping.tolist()
    if not friction:
        src["friction"] = False
    elif np.any(chain.friction != 0):
        params["friction"] = chain.friction.tolist()
        params["friction_eps"] = float(friction_eps)
    model = chain_model(chain, robot, joint_names=chain.joint_names, tip=tip,
                        gravity=gravity, source=src, params=params, friction_eps=friction_eps)
    model.joint_positions = partial(joint_positions, chain)     # for drawings
    check_model(model, paths={"model": "urdf"},
                blame=lambda: link_inertia_problems(chain, links, include_massless=True))
    return model
