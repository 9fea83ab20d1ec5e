"""Tables and figures of a suite run: ``cases.csv``, ``summary.md`` and the plots.

Analysis is plain numpy here; drawing is in :mod:`workbench.bench.plots`.

- Performance profile (Dolan & Moré 2002): for each instance p (a problem and one setting of
  every grid key except the compared one) and solver s, the ratio r_ps = t_ps / min_s t_ps
  (t = inf for an unsuccessful case); rho_s(tau) = |{p : r_ps <= tau}| / |P|.
- Scaling: the slope b of log t = a + b log N, least squares over each series' successful
  cases (t ~ N^b).
"""
from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..text import compact, number, short_key
from .suite import Suite, default_compare, default_scale, varying_keys

FIRST_COLUMNS = ("case_id", "problem")
RESULT_COLUMNS = (
    "status", "success", "solver_status", "iterations", "objective", "max_defect",
    "max_bound_violation", "T", "method", "duration", "max_violation", "plan_success",
    "build_s", "build_s_cold", "solve_s", "solve_s_min", "solve_s_max", "total_s", "n_timed",
    "repeats",
    "warmup", "timeout_s", "wall_s", "env_id", "error")
SKIP_COLUMNS = {"params", "env", "traceback", "suite", "stage", "file", "violations", "stderr",
                "point", "case_s", "plan_wall_s", "plan_objective", "repeats_agree"}

TIMING_NOTE = ("Timings are only comparable inside one suite run: they depend on the machine, "
               "its load, the number of parallel jobs and the thread settings below. Compare "
               "cases of this table with each other, not with another run's.")


# ---------------------------------------------------------------------------------------
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, (dict, list)):
        return json.dumps(v, separators=(",", ":"), sort_keys=True)
    return str(v)


def csv_columns(records: list[dict], grid_keys: list[str]) -> list[str]:
    cols = list(FIRST_COLUMNS) + list(grid_keys)
    cols += [c for c in RESULT_COLUMNS if any(c in r for r in records)]
    extra = []
    for r in records:
        extra += [k for k in r if k not in cols and k not in extra and k not in SKIP_COLUMNS]
    return cols + extra


def write_csv(records: list[dict], path: Path, grid_keys: list[str]) -> Path:
    cols = csv_columns(records, grid_keys)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in records:
            params = r.get("params") or {}
            w.writerow([_cell(params.get(c) if c in grid_keys and c in params else r.get(c))
                        for c in cols])
    return path


# ---------------------------------------------------------------------------------------
def _ok(r: dict) -> bool:
    return r.get("status") == "ok"


def as_expected(r: dict) -> bool:
    """The case ended otherwise than ``ok`` the way its suite's ``expect`` says it does."""
    exp = r.get("expected")
    return (isinstance(exp, dict) and r.get("status") != "ok"
            and r.get("status") == exp.get("status"))


def _status_cell(r: dict) -> str:
    s = "" if r.get("status") is None else str(r.get("status"))
    return f"{s} (expected)" if as_expected(r) else s


def _metric(r: dict, metric: str) -> float:
    v = r.get(metric)
    if not _ok(r) or v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return math.inf
    return float(v)


def _key_of(params: dict, drop: str | None) -> str:
    return json.dumps({k: v for k, v in params.items() if k != drop}, sort_keys=True, default=str)


def compare_values(records: list[dict], compare: str) -> list[str]:
    vals: list[str] = []
    for r in records:
        v = compact((r.get("params") or {}).get(compare))
        if v not in vals:
            vals.append(v)
    return vals


def performance_ratios(records: list[dict], compare: str, metric: str = "solve_s"):
    """(values, ratios (n_instances, n_values)) of the Dolan-Moré profile.

    An instance is a problem with one setting of every other grid key; it takes part when at
    least two compared values ran on it. inf: that value failed there (an instance where all
    failed is inf throughout); nan: that value was not run there (excluded by the suite),
    which leaves the instance out of that value's fraction.
    """
    values = compare_values(records, compare)
    inst: dict[tuple, dict[str, float]] = defaultdict(dict)
    for r in records:
        params = r.get("params") or {}
        inst[(str(r.get("problem")), _key_of(params, compare))][compact(params.get(compare))] \
            = _metric(r, metric)
    rows = []
    for _, d in sorted(inst.items(), key=lambda kv: kv[0]):
        if len(d) < 2:
            continue
        t = np.array([d.get(v, np.nan) for v in values])
        best = np.nanmin(t)
        if math.isfinite(best) and best > 0:
            rows.append(t / best)
        else:
            rows.append(np.where(np.isnan(t), np.nan, np.where(np.isfinite(t), 1.0, np.inf)))
    return values, (np.array(rows) if rows else np.zeros((0, len(values))))


def profile_curve(ratios: np.ndarray, tau_max: float | None = None):
    """taus (M,) and rho (M, n_values): the fraction of the instances each value ran on with
    r <= tau."""
    if ratios.size == 0:
        return np.array([1.0]), np.zeros((1, ratios.shape[1]))
    finite = ratios[np.isfinite(ratios)]
    top = tau_max or max(2.0, float(finite.max()) * 1.1 if finite.size else 2.0)
    taus = np.unique(np.concatenate([[1.0], finite[finite <= top], [top]]))
    ran = ~np.isnan(ratios)
    n = np.maximum(ran.sum(axis=0), 1)
    with np.errstate(invalid="ignore"):
        rho = np.array([((ratios <= tau) & ran).sum(axis=0) / n for tau in taus])
    return taus, rho


def scaling_series(records: list[dict], scale: str, metric: str = "solve_s",
                   name_keys: set | None = None):
    """[(problem, label, N (k,), t (k,), slope or None)] per problem and setting of the other
    keys, successful cases only (``name_keys``: the keys worth naming in labels; default:
    those that vary)."""
    name_keys = set(varying_keys(records)) if name_keys is None else name_keys
    groups: dict[tuple, list] = defaultdict(list)
    for r in records:
        params = r.get("params") or {}
        n = params.get(scale)
        t = _metric(r, metric)
        if isinstance(n, (int, float)) and n > 0 and math.isfinite(t) and t > 0:
            groups[(str(r.get("problem")), _key_of(params, scale))].append((float(n), t))
    order = list(dict.fromkeys(str(r.get("problem")) for r in records))
    out = []
    for (prob, key), pts in sorted(groups.items(), key=lambda kv: (order.index(kv[0][0]),
                                                                   kv[0][1])):
        pts.sort()
        N = np.array([p[0] for p in pts])
        t = np.array([p[1] for p in pts])
        slope = float(np.polyfit(np.log(N), np.log(t), 1)[0]) if len(set(N)) >= 2 else None
        other = json.loads(key)
        label = ", ".join(f"{short_key(k)}={compact(v)}" for k, v in other.items()
                          if k in name_keys and k != scale)
        out.append((prob, label or prob, N, t, slope))
    return out


def success_rates(records: list[dict], compare: str | None):
    """{problem: {value: fraction of its cases with status ok}}."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        v = compact((r.get("params") or {}).get(compare)) if compare else "all"
        out[str(r.get("problem"))][v].append(_ok(r))
    return {p: {v: float(np.mean(xs)) for v, xs in d.items()} for p, d in out.items()}


# ---------------------------------------------------------------------------------------
_SPECS = {"g3": ".3g", "g6": ".6g", "e": ".1e", "int": "int"}   # column kinds -> format specs


def _num(v, kind="g3") -> str:
    return number(v, _SPECS.get(kind, ".3g"))


def _md_table(header: list[str], rows: list[list[str]], bold: set[int] = frozenset()) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for i, row in enumerate(rows):
        cells = [f"**{c}**" if i in bold and c != "" else c for c in row]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def _env_lines(envs: dict) -> list[str]:
    lines = []
    for eid, env in envs.items():
        pk = env.get("packages", {})
        blas = env.get("blas", {}).get("blas", "?")
        threads = ", ".join(f"{k}={v}" for k, v in env.get("threads", {}).items()) or "unset"
        lines.append(
            f"- `{eid}`: {env.get('cpu', '?')}, {env.get('cpu_count', '?')} cores "
            f"({env.get('cpu_affinity', '?')} usable), Python {env.get('python', '?')}, "
            + ", ".join(f"{k} {v}" for k, v in pk.items() if k != "workbench")
            + f"; BLAS {blas}; threads: {threads}; {env.get('platform', '')}")
    return lines


def _case_columns(stage: str, records: list[dict]):
    """(header, field, format) of the per-problem tables."""
    if stage == "retime" or any("duration" in r for r in records):
        cols = [("status", "status", "s"), ("duration s", "duration", "g6"),
                ("max violation (rel.)", "max_violation", "e"), ("solve s", "solve_s", "g3"),
                ("total s", "total_s", "g3")]
    else:
        cols = [("status", "status", "s"), ("iter", "iterations", "int"),
                ("objective", "objective", "g6"), ("max defect", "max_defect", "e"),
                ("max bound viol.", "max_bound_violation", "e"), ("build s", "build_s", "g3"),
                ("solve s", "solve_s", "g3"), ("structure given", "structure", "s")]
    return [c for c in cols if c[1] == "status" or any(r.get(c[1]) is not None for r in records)]


def _structure_lines(records: list[dict], compare: str | None) -> list[str]:
    """What structure each compared value (a solver) was given, from the records'
    ``structure`` (:func:`.case.solver_structure`): one line per value, per problem."""
    if not compare or not any(r.get("structure") for r in records):
        return []
    out = ["Structure each solver was given (from the plan's statistics):", ""]
    for v in compare_values(records, compare):
        seen = {}
        for r in records:
            if compact((r.get("params") or {}).get(compare)) == v and r.get("structure"):
                seen.setdefault(str(r.get("problem")), str(r["structure"]))
        if seen:
            out.append(f"- {v}: " + "; ".join(f"`{p}` {s}" for p, s in seen.items()))
    return out + [""]


def headline(records: list[dict], compare: str | None, metric: str) -> tuple[list, list]:
    """Header and rows of the headline table: per compared value, success rate, wins
    (fraction of instances where it is fastest, rho(1)), median ratio to the best."""
    if not compare:
        ok = [r for r in records if _ok(r)]
        ts = [_metric(r, metric) for r in ok]
        return (["cases", "success", f"median {metric}"],
                [[str(len(records)), f"{len(ok)}/{len(records)}",
                  _num(float(np.median(ts))) if ts else ""]])
    values, ratios = performance_ratios(records, compare, metric)
    has_dur = any(r.get("duration") is not None for r in records)
    header = [short_key(compare), "cases", "success", "fastest (ρ(1))", "median time / best",
              f"median {metric}"] + (["median duration s"] if has_dur else [])
    rows = []
    for j, v in enumerate(values):
        rs = [r for r in records if compact((r.get("params") or {}).get(compare)) == v]
        ok = [r for r in rs if _ok(r)]
        col = ratios[:, j] if ratios.size else np.array([])
        col = col[~np.isnan(col)]
        fin = col[np.isfinite(col)]
        ts = [_metric(r, metric) for r in ok]
        row = [v, str(len(rs)), f"{len(ok)}/{len(rs)} ({100 * len(ok) / max(1, len(rs)):.0f} %)",
               f"{np.mean(col <= 1.0):.2f}" if col.size else "",
               f"{np.median(fin):.2f}" if fin.size else "",
               _num(float(np.median(ts))) if ts else ""]
        if has_dur:
            d = [r["duration"] for r in ok if isinstance(r.get("duration"), (int, float))]
            row.append(_num(float(np.median(d)), "g6") if d else "")
        rows.append(row)
    return header, rows


def write_summary(suite: Suite, records: list[dict], out_dir: Path, *, meta: dict,
                  envs: dict, plots: bool = True) -> Path:
    """Write ``summary.md`` (and the plots beside it) for the records of one suite run."""
    out_dir = Path(out_dir)
    metric, best_field = suite.metric, suite.best
    compare = default_compare(suite, records)
    scale = default_scale(suite, records)
    vk = varying_keys(records)
    md: list[str] = [f"# Benchmark `{suite.name}`, run `{meta.get('run_id', '')}`", ""]
    if suite.description:
        md += [suite.description, ""]
    n_ok = sum(_ok(r) for r in records)
    n_exp = sum(as_expected(r) for r in records)
    where = (f"a Dask cluster at `{meta['dask']}`" if meta.get("dask")
             else f"{meta.get('jobs', '?')} local worker process(es)")
    budget = (f" (fewer, at least one, once they took {suite.repeat_budget_s:g} s: see "
              "`n_timed` in cases.csv)" if suite.repeat_budget_s else "")
    ok_text = f"{n_ok} ok" + (f", {n_exp} ended as the suite expects: see the end" if n_exp
                              else "")
    md += [f"{len(records)} cases ({ok_text}), stage `{suite.stage}`, {suite.repeats} timed "
           f"repeat(s){budget} after {suite.warmup} warm-up(s) in a fresh process per case, "
           "time limit "
           f"{suite.timeout_s:g} s, run on {where}; started {meta.get('started', '')}.", "",
           f"> **{TIMING_NOTE}**", ""]
    if meta.get("command"):
        md += ["Made with:", "", "```", meta["command"], "```", ""]

    # headline
    header, rows = headline(records, compare, metric)
    md += ["## Headline", "", _md_table(header, rows), ""]
    md += _structure_lines(records, compare)

    # per problem; bold: the fastest successful case of each instance (the same problem and
    # setting of every key but the compared one), i.e. the winner the profile counts
    cols = _case_columns(suite.stage, records)
    for prob in dict.fromkeys(str(r.get("problem")) for r in records):
        rs = [r for r in records if str(r.get("problem")) == prob]
        keys = [k for k in vk if any(k in (r.get("params") or {}) for r in rs)]
        rows, best = [], {}
        for i, r in enumerate(rs):
            params = r.get("params") or {}
            row = [compact(params.get(k)) for k in keys]
            row += [_status_cell(r) if f == "status" else
                    ("" if r.get(f) is None else str(r.get(f))) if kind == "s"
                    else _num(r.get(f), kind) for _, f, kind in cols]
            rows.append(row)
            v = _metric(r, best_field)
            group = _key_of(params, compare) if compare in params else ""
            if math.isfinite(v) and v < best.get(group, (None, math.inf))[1]:
                best[group] = (i, v)
        md += [f"## Problem `{prob}`", "",
               _md_table([short_key(k) for k in keys] + [c[0] for c in cols], rows,
                         {i for i, _ in best.values()}), ""]
        if best:
            what = (f"the successful case with the smallest `{best_field}` among the "
                    f"{short_key(compare)}s at each setting of the other keys"
                    if compare and len(rs) > len(best) and len(best) > 1 else
                    f"the successful case with the smallest `{best_field}`")
            md += [f"Bold: {what}.", ""]

    # scaling
    if scale:
        series = [x for x in scaling_series(records, scale, metric, set(vk)) if len(x[2]) >= 2]
        if series:
            md += [f"## {metric} against {short_key(scale)}", "",
                   f"Least-squares slope b of log {metric} = a + b log {short_key(scale)} "
                   "(successful cases only).", "",
                   _md_table(["problem", "series", "points", short_key(scale), "slope"],
                             [[prob, lab, str(len(N)), f"{N.min():g}…{N.max():g}",
                               "" if s is None else f"{s:.2f}"]
                              for prob, lab, N, _, s in series]), ""]
            if plots:
                from .plots import plot_scaling
                plot_scaling(series, out_dir / "solve_time_vs_N.png", xlabel=scale,
                             ylabel=f"{metric} [s]")
                md += ["![solve time against N](solve_time_vs_N.png)", ""]
    if compare:
        values, ratios = performance_ratios(records, compare, metric)
        if plots and len(values) > 1 and ratios.shape[0] > 0:
            from .plots import plot_profiles
            taus, rho = profile_curve(ratios)
            plot_profiles(taus, rho, values, out_dir / "performance_profile.png",
                          title=f"Performance profile over {ratios.shape[0]} instances "
                                f"({metric})", label=short_key(compare))
            md += ["## Performance profile", "",
                   f"Dolan-Moré: the fraction of instances ({ratios.shape[0]}: problem × the "
                   f"other grid keys) on which each {short_key(compare)} is within a factor τ of the "
                   "fastest; failures never are.", "",
                   "![performance profile](performance_profile.png)", ""]
    rates = success_rates(records, compare)
    if plots:
        from .plots import plot_success
        plot_success(rates, out_dir / "success_rate.png", label=short_key(compare) if compare else "")
        md += ["## Success rate", "", "![success rate](success_rate.png)", ""]

    if suite.stage == "peers":
        from .peers import peer_section
        md += peer_section(records, meta.get("skipped") or [])

    bad = [r for r in records if not _ok(r)]
    if bad:
        md += ["## Cases that did not succeed", ""]
        for r in bad:
            params = ", ".join(f"{short_key(k)}={compact(v)}" for k, v in
                               (r.get("params") or {}).items())
            msg = (r.get("error") or r.get("solver_status") or "").splitlines()
            exp = r.get("expected") if isinstance(r.get("expected"), dict) else None
            note = ""
            if exp is not None:
                note = (f" (expected: {exp.get('why', '')})" if as_expected(r) else
                        f" (the suite expects {exp.get('status')} here: {exp.get('why', '')})")
            md.append(f"- `{r.get('problem')}` {params}: **{r.get('status')}**{note}"
                      + (f" — {msg[0][:300]}" if msg else ""))
        md.append("")
    md += ["## Environment", ""] + _env_lines(envs) + [""]
    path = out_dir / "summary.md"
    path.write_text("\n".join(md))
    return path


def headline_markdown(summary_path: Path) -> str:
    """The headline table of a summary.md (for the README)."""
    text = Path(summary_path).read_text().split("## Headline", 1)
    if len(text) < 2:
        return ""
    return text[1].split("\n## ", 1)[0].strip()


def load_records(path: Path) -> list[dict]:
    """Records of a ``cases.jsonl`` (last record of a case id wins)."""
    out: dict[str, dict] = {}
    if Path(path).is_file():
        for line in Path(path).read_text().splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                r = json.loads(line)
            except ValueError:   # a torn last line from a killed runner
                continue
            out[r.get("case_id", str(len(out)))] = r
    return list(out.values())

