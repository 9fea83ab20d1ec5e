"""Building blocks of ``report.html``: escaping, value text, data URIs, a figure as PNG,
key-value tables, and the equations of motion as mathtext images."""
from __future__ import annotations

import base64
import html as _html
import io
import json
from typing import Iterable, Mapping

import numpy as np
from matplotlib.figure import Figure

from ..compute.memo import memo

from ..text import readable, safe

PNG_DPI = 100


# -- small formatting helpers -----------------------------------------------------------
def esc(x) -> str:
    """``str(x)`` for HTML: control characters (C0 but newline and tab, DEL, C1) written as
    ``\\xNN`` text, then ``& < > " '`` escaped."""
    return _html.escape(safe(x, lines=True), quote=True)


def script_json(data, default=None) -> str:
    """``data`` as compact JSON that is safe inside a ``<script>`` element (``</`` and
    ``<!--`` broken up); NaN refused; ``default``: as :func:`json.dumps`'s."""
    return (json.dumps(data, separators=(",", ":"), allow_nan=False, default=default)
            .replace("</", "<\\/").replace("<!--", "<\\!--"))


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def figure_png(fig: Figure, dpi: int = PNG_DPI, **kw) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, **kw)
    return buf.getvalue()


def _kv_table(d: Mapping, order: Iterable[str] = (), cls: str = "kv") -> str:
    if not d:
        return '<p class="muted">none</p>'
    keys = [k for k in order if k in d] + [k for k in d if k not in set(order)]
    rows = []
    for k in keys:
        v = d[k]
        if isinstance(v, Mapping):
            cell = _kv_table(v, cls="kv inner") if len(v) <= 40 else f"<pre>{esc(_json(v))}</pre>"
        elif isinstance(v, str) and ("\n" in v or len(v) > 160):
            cell = f"<pre>{esc(v)}</pre>"
        else:
            cell = esc(readable(v))
        rows.append(f"<tr><th>{esc(k)}</th><td>{cell}</td></tr>")
    return f'<table class="{cls}">' + "".join(rows) + "</table>"


def _json(v) -> str:
    return json.dumps(v, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def _yaml(v) -> str:
    import yaml

    from ..plain import to_plain
    return yaml.safe_dump(to_plain(v), sort_keys=False, default_flow_style=None, width=100)


# -- equations of motion ----------------------------------------------------------------
STANDARD_FORM = (r"$M(q)\,\ddot{q} + C(q,\dot{q})\,\dot{q} + g(q) + \partial F/\partial\dot{q}"
                 r" = B\,u + J(q)^{T} f_{env}$")


def mathtext_png(tex: str, fontsize: int = 15) -> bytes | None:
    """A LaTeX line rendered with matplotlib's mathtext, or None if mathtext can't parse it."""
    s = tex.strip()
    if not s:
        return None
    if not (s.startswith("$") and s.endswith("$")):
        s = f"${s}$"

    def render():
        try:
            fig = Figure(figsize=(0.01, 0.01))
            fig.text(0, 0, s, fontsize=fontsize)
            return figure_png(fig, dpi=100, bbox_inches="tight", pad_inches=0.04,
                              transparent=True)
        except Exception:       # mathtext covers a subset of LaTeX; the source is shown too
            return None
    # the same lines every run of a model: kept between runs (0.1-0.2 s a line)
    return memo("mathtext_png", (s, fontsize), render, libraries=("matplotlib",))


def split_latex(line: str, width: int = 150) -> list[str]:
    """Break a long equation at top-level `` + `` / `` - `` / `` = `` (outside braces and
    \\left…\\right) into pieces of about ``width`` characters of source, for display as
    continued lines (mathtext has no multi-line environments)."""
    cuts, depth, i = [], 0, 0
    while i < len(line):
        if line.startswith("\\left", i):
            depth += 1
            i += 5
            continue
        if line.startswith("\\right", i):
            depth -= 1
            i += 6
            continue
        c = line[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif depth == 0 and c in "+-=" and i > 0 and line[i - 1] == " " and line[i + 1:i + 2] == " ":
            cuts.append(i)
        i += 1
    pieces, start, last = [], 0, 0
    for c in cuts + [len(line)]:
        if c - start > width and last > start:
            pieces.append(line[start:last].strip())
            start = last
        last = c
    pieces.append(line[start:].strip())
    return [p for p in pieces if p]


def _equations_html(model) -> str:
    parts = []
    latex = getattr(model, "latex", None)
    if latex:
        lines = [ln.strip() for ln in latex.replace("\\\\\n", "\\\\").split("\\\\") if ln.strip()]
        rendered, ok = [], True
        for ln in lines:
            pieces = split_latex(ln)
            imgs = [mathtext_png(p) for p in pieces]
            ok = ok and all(img is not None for img in imgs)
            rendered.append((ln, pieces, imgs))
        if ok:
            blocks = []
            for ln, pieces, imgs in rendered:
                blocks.append('<div class="eqline">' + "".join(
                    f'<img class="eq{" cont" if k else ""}" alt="{esc(p)}" '
                    f'src="{data_uri(img, "image/png")}">'
                    for k, (p, img) in enumerate(zip(pieces, imgs))) + "</div>")
            parts.append('<div class="eqs">' + "".join(blocks) + "</div>")
        parts.append("<details" + ("" if ok else " open") +
                     "><summary>LaTeX source (derived with sympy from the energies)</summary>"
                     f"<pre class=\"tex\">{esc(latex)}</pre></details>")
    else:
        img = mathtext_png(STANDARD_FORM)
        if img is not None:
            parts.append(f'<div class="eqs"><img class="eq" alt="standard form" '
                         f'src="{data_uri(img, "image/png")}"></div>')
        else:
            parts.append("<pre>M(q) q̈ + C(q, q̇) q̇ + g(q) + ∂F/∂q̇ = B u + J(q)ᵀ f_env</pre>")
        src = getattr(model, "source", {}) or {}
        how = ("serial-chain algorithms (RNEA / CRBA)" if ("urdf" in src or "chain" in src
               or src.get("builtin") == "n_link_planar") else "the Euler–Lagrange equations")
        parts.append(f'<p class="muted">The terms are CasADi expressions built by {esc(how)};'
                     " this model was not written as energies, so no symbolic form is printed."
                     "</p>")
    B = getattr(model, "B", None)
    if B is not None and not (B.shape[0] == B.shape[1] and np.allclose(B, np.eye(B.shape[0]))):
        rows = "".join("<tr>" + "".join(f"<td>{readable(x)}</td>" for x in row) + "</tr>"
                       for row in np.asarray(B))
        parts.append(f'<p>Input matrix B (nq × nu, underactuated when nu &lt; nq):</p>'
                     f'<table class="matrix">{rows}</table>')
    return "".join(parts)
