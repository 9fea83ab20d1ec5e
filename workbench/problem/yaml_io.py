"""Reading YAML: the one place every YAML text of the problem format is parsed.

PyYAML follows YAML 1.1, which reads ``5.0e4`` and ``1e-6`` as strings; engineers write them
as numbers, so the loader also resolves YAML 1.2 floats. Problem files, ``--set`` values,
bench suites and sweeps all come through :func:`yaml_load` (files through
:func:`read_yaml_file`, which checks the size before reading).

A file is data from anywhere, so the reader is bounded (see :mod:`.limits`):

* the file's size is checked before it is read (``yaml.bytes``);
* the node graph is composed first (aliases are not expanded there) and its size *with every
  alias expanded* is counted, memoised per node, before anything is constructed: an alias
  bomb (``&a [x, x, ...]``, ``&b [*a, *a, ...]``, ...) is refused in milliseconds, naming
  the key where it grows (``yaml.nodes``); a recursive alias is refused too;
* a key given twice in one mapping (a section twice, or ``{a: 1, a: 2}``) is refused with both
  line numbers (PyYAML silently keeps the last).
"""
from __future__ import annotations

import re
from pathlib import Path

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ..errors import ConfigError
from .. import limits


#: lists of the problem format whose length is a limit (:mod:`workbench.limits`), checked
#: while the YAML is composed: 10,000 obstacles are refused at the 201st, in milliseconds,
#: by ``task.obstacles``, not after the whole file by ``yaml.nodes``
LIST_LIMITS = {"task.obstacles": "task.obstacles"}


class _Yaml12Loader(yaml.SafeLoader):
    """YAML 1.2 floats; the key path of each node is tracked while it is composed, so that a
    list of :data:`LIST_LIMITS` over its limit is refused before the rest is read."""

    def __init__(self, stream):
        super().__init__(stream)
        self._paths: list[str] = []
        self._list_bounds = {p: limits.bound(k) for p, k in LIST_LIMITS.items()}

    def compose_node(self, parent, index):
        if parent is None or not self._paths:
            path = ""
        else:
            up = self._paths[-1]
            if index is None:                       # a mapping's key
                path = up + ".<key>"
            elif isinstance(index, int):            # a list's item
                bound = self._list_bounds.get(up)
                if bound is not None and index >= bound:
                    lim = limits.LIMITS[LIST_LIMITS[up]]
                    raise ConfigError(f"more than {int(bound):,} items, over the limit "
                                      f"{lim.key} ({lim.what}; the rest of the list was not "
                                      "read); " + limits.HOW.format(env=lim.env), up)
                path = f"{up}[]"
            else:
                path = _join(up, _key_text(index))
        self._paths.append(path)
        try:
            return super().compose_node(parent, index)
        finally:
            self._paths.pop()


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+][0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _key_text(node) -> str:
    return str(node.value) if isinstance(node, ScalarNode) else f"<{node.tag}>"


def _join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


class _Counter:
    """The expanded size of a composed node graph (aliases counted every time they are
    used), memoised per node so that the count itself stays linear in the file."""

    def __init__(self, bound: float | None):
        self.bound = bound
        self.sizes: dict[int, int] = {}
        self.open: set[int] = set()

    def size(self, node, path: str) -> int:
        nid = id(node)
        got = self.sizes.get(nid)
        if got is not None:
            return got
        if nid in self.open:
            raise ConfigError(f"a recursive YAML alias (line {node.start_mark.line + 1}): a "
                              "problem file is a tree", path or None)
        self.open.add(nid)
        n = 1
        if isinstance(node, SequenceNode):
            for i, child in enumerate(node.value):
                n += self.size(child, _join(path, i))
                self._over(n, path)
        elif isinstance(node, MappingNode):
            seen: dict = {}
            for knode, vnode in node.value:
                if isinstance(knode, ScalarNode) and knode.tag != "tag:yaml.org,2002:merge":
                    k = knode.value
                    mark = knode.start_mark
                    if k in seen:
                        first = seen[k]
                        where = (f"lines {first.line + 1} and {mark.line + 1}"
                                 if first.line != mark.line else
                                 f"line {mark.line + 1}, columns {first.column + 1} and "
                                 f"{mark.column + 1}")
                        raise ConfigError(f"duplicate key '{k}' ({where}); YAML would silently"
                                          " keep the last", path or None)
                    seen[k] = mark
                n += self.size(knode, path) + self.size(vnode, _join(path, _key_text(knode)))
                self._over(n, path)
        self.open.discard(nid)
        self.sizes[nid] = n
        return n

    def _over(self, n: int, path: str) -> None:
        if self.bound is not None and n > self.bound:
            lim = limits.LIMITS["yaml.nodes"]
            raise ConfigError(f"the YAML here expands to more than {int(self.bound):,} nodes "
                              "with its aliases expanded (an alias bomb?), over the limit "
                              "yaml.nodes; " + limits.HOW.format(env=lim.env),
                              path or "(top level)")


def yaml_load(text: str):
    """Parse YAML text with YAML 1.2 number rules (``5.0e4`` is a float), bounded: see the
    module docstring. Raises :class:`ConfigError` for a bound, ``yaml.YAMLError`` for bad
    YAML."""
    limits.check("yaml.bytes", len(text), None, "the YAML text's size in bytes")
    loader = _Yaml12Loader(text)
    try:
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _Counter(limits.bound("yaml.nodes")).size(node, "")
        except RecursionError:
            raise ConfigError("the YAML is nested too deeply") from None
        return loader.construct_document(node)
    finally:
        loader.dispose()


def check_link(path: Path, what: str = "problem file") -> None:
    """Refuse a file that is a symbolic link to somewhere outside its own folder tree (a
    ``problem.yaml`` linked to ``/etc/shadow``): nothing is read through it. A link to a
    file beside it or below it is followed."""
    path = Path(path)
    if not path.is_symlink():
        return
    target = path.resolve()
    home = path.absolute().parent.resolve()
    if not target.is_relative_to(home):
        raise ConfigError(f"{path} is a symbolic link to a file outside its folder; the "
                          f"{what} is not read through it (name the file itself)")


def yaml_error_text(exc: yaml.YAMLError) -> str:
    """PyYAML's message without its snippet of the file (the offending line, quoted: a
    file that is not YAML, such as a password file, is not echoed)."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    parts = [p for p in (getattr(exc, "context", None), getattr(exc, "problem", None)) if p]
    text = ", ".join(str(p) for p in parts) or type(exc).__name__
    if mark is not None:
        text += f" (line {mark.line + 1}, column {mark.column + 1})"
    return text[:300]


def read_yaml_file(path: str | Path, what: str = "problem file"):
    """Read and parse a YAML file; the size is checked before it is read, and a symbolic
    link out of the file's folder is refused (:func:`check_link`)."""
    path = Path(path)
    check_link(path, what)
    size = path.stat().st_size
    limits.check("yaml.bytes", size, None, f"{path}: the {what}'s size in bytes")
    with open(path, "rb") as fh:
        data = fh.read(int(limits.bound("yaml.bytes") or size) + 1)
    text = data.decode("utf-8", errors="replace")
    try:
        return yaml_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_error_text(exc)}") from None
