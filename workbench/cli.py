"""The ``workbench`` command: a thin face over the library (the only module that prints).

    workbench validate FILE|FOLDER [--set key=value ...]
    workbench model FILE [--q ...] [--dq ...] [--latex]
    workbench run FILE [--set key=value ...] [--out DIR] [--quiet] [--json]
    workbench runs [--problem NAME] [--out DIR] [--rebuild-index]
    workbench compare RUN RUN [--out DIR]
    workbench report RUN [--out DIR]
    workbench view RUN [--out DIR]
    workbench bench SUITE.yaml [--jobs N] [--dask ADDRESS] [--resume] [--allow-custom-stages]
    workbench sweep FILE --grid key=v1,v2 [--grid ...] [--jobs N] [--dask ADDRESS]

Exit codes: 0 every check passed, 1 a check failed, 2 an invalid file or a solver failure;
bench and sweep: 0 every case or point ran (or ended as the suite's ``expect`` says), 1 one
did not (error, timeout, crash), 2 a bad file; 130 Ctrl-C, 143 SIGTERM, 141 stdout closed
(``| head``).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from .errors import ConfigError, WorkbenchError
from .progress import Progress
from .text import number, safe

DEFAULT_RESULTS = Path("results")


def _err(msg: str) -> int:
    print(f"error: {safe(msg, lines=True)}", file=sys.stderr)
    return 2


def _warn(msg: str) -> None:
    print(f"warning: {safe(msg, lines=True)}", file=sys.stderr)


def _fmt(v) -> str:
    return number(v, none="-", exact_ints=True)


def _table(rows: list[list], header: list[str]) -> str:
    cells = [header] + [[safe(_fmt(c)) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths))  # noqa: E731
    return "\n".join([line(cells[0]), line(["-" * w for w in widths])] + [line(r) for r in cells[1:]])


def _load(args):
    from .problem import load_problem, parse_set_args
    return load_problem(args.file, overrides=parse_set_args(getattr(args, "set", None)))


# -- commands ------------------------------------------------------------------------------
def cmd_validate(args) -> int:
    path = Path(args.file)
    if path.is_dir():
        return _validate_folder(args, path)
    prob = _load(args)
    model = prob.build_model()
    # the checks stage always runs: every limit the model has is checked by default
    stages = (["plan"] + [s for s in ("retime", "track") if getattr(prob, s) is not None]
              + ["checks"] + (["report"] if prob.report is not None else []))
    print(f"ok: {safe(args.file)}: model '{safe(model.name)}' (nq={model.nq}, nu={model.nu}), "
          f"stages: {' -> '.join(stages)}")
    return 0


def _validate_folder(args, folder: Path) -> int:
    """``validate FOLDER``: every ``*.yaml`` in it (not its subfolders), a problem or a bench
    suite each; exit 2 when one is invalid (each gets its line), 0 when all are valid."""
    files = sorted(p for p in folder.glob("*.yaml") if p.is_file())
    subs = sorted(p.name for p in folder.iterdir() if p.is_dir() and any(p.glob("*.yaml")))
    if not files:
        return _err(f"{folder} is a folder with no *.yaml file; name a problem file"
                    + (f" (or a subfolder: {', '.join(subs)})" if subs else ""))
    print(f"{safe(folder)} is a folder: validating its {len(files)} *.yaml file(s)"
          + (f" (not its subfolders {', '.join(safe(s) for s in subs)})" if subs else ""))
    bad = 0
    for f in files:
        try:
            from .problem import load_problem, parse_set_args
            from .problem.yaml_io import read_yaml_file
            raw = read_yaml_file(f, "file")
            from .bench.suite import is_suite, load_suite
            if is_suite(raw):
                suite = load_suite(f)
                print(f"ok: {safe(f)}: bench suite '{safe(suite.name)}' "
                      f"({len(suite.cases())} case(s))")
                continue
            prob = load_problem(f, overrides=parse_set_args(getattr(args, "set", None)))
            model = prob.build_model()
            print(f"ok: {safe(f)}: model '{safe(model.name)}' (nq={model.nq}, nu={model.nu})")
        except (ConfigError, FileNotFoundError) as exc:
            bad += 1
            msg = str(exc)
            print(f"error: {safe(f)}: {safe(msg, lines=True)}", file=sys.stderr)
    if bad:
        print(f"{bad} of {len(files)} file(s) invalid", file=sys.stderr)
        return 2
    return 0


def _parse_vec(text, n, name):
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise ConfigError(f"expected numbers, got {text!r}", f"--{name}") from None
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise ConfigError(f"expected {n} numbers, got {len(vals)}", f"--{name}")
    return np.array(vals)


def cmd_model(args) -> int:
    prob = _load(args)
    m = prob.build_model()
    q = _parse_vec(args.q, m.nq, "q")
    if q is None:
        q = np.array(prob.task.start.q) if prob.task.start.q is not None else np.zeros(m.nq)
    dq = _parse_vec(args.dq, m.nq, "dq")
    if dq is None:
        dq = np.array(prob.task.start.dq) if prob.task.start.dq is not None else np.zeros(m.nq)
    np.set_printoptions(precision=5, suppress=True, linewidth=120)
    print(f"model   {safe(m.name)}")
    print(f"nq      {m.nq}")
    print(f"nu      {m.nu}")
    print(f"joints  {safe(', '.join(m.joint_names))}")
    types, units = m.coordinate_types, m.coordinate_units
    print(f"types   {', '.join(types)}")
    print(f"B       {np.array2string(m.B, prefix='        ')}")
    lim = m.limits
    print(_table([[n, types[i], units[i], lim.q_lower[i], lim.q_upper[i], lim.dq_max[i],
                   lim.ddq_max[i]] for i, n in enumerate(m.joint_names)],
                 ["joint", "type", "unit q", "q lower", "q upper", "dq max [unit/s]",
                  "ddq max [unit/s²]"]))
    tau_units = (["N" if u == "m" else "N·m" if u == "rad" else "-" for u in units]
                 if m.nu == m.nq else ["-"] * m.nu)
    print("tau max " + ", ".join(f"{v:g} {u}" for v, u in zip(lim.tau_max, tau_units)))
    print("units: q in its unit (rad, m), M in kg·m² / kg, g and dF/ddq in N·m / N; "
          "'generalized' coordinates (energies) carry the units the energies give them")
    print(f"\nat q = {q}, dq = {dq}:")
    print("M(q) =\n" + str(np.array(m.M(q))))
    print("C(q, dq) =\n" + str(np.array(m.C(q, dq))))
    print("g(q) = " + str(np.array(m.g(q)).ravel()))
    print("dF/ddq = " + str(np.array(m.damping(dq)).ravel()))
    if m.has_tip:
        print("fk(q) = " + str(np.array(m.fk(q)).ravel()))
        print("J(q) =\n" + str(np.array(m.J(q))))
    col = prob.collision()
    if col is not None and col.links is not None:
        print("\ncollision geometry (model.collision; the plan keeps the capsules, coal checks "
              "the exact shapes):")
        print(safe(col.links.describe(), lines=True))
        if col.obstacles:
            print("obstacles: " + ", ".join(f"{safe(o.name)} ({o.kind})" for o in col.obstacles)
                  + f"; min_distance {col.margin:g} m")
    if args.latex:
        if m.latex:
            print("\nequations of motion (LaTeX):")
            print(m.latex)
        else:
            print("\n--latex: this model was not built from energies; no LaTeX form",
                  file=sys.stderr)
    return 0


def _failed_sides(name: str, c: dict) -> tuple[str, str, str]:
    """A failed check's value, the sign it broke (``<`` for a ``min_`` check, else ``>``) and
    its limit, as text (:func:`_value_vs_limit`)."""
    v, lim = _value_vs_limit(c.get("value"), c.get("limit"))
    return v, "<" if name.startswith("min_") else ">", lim


def _value_vs_limit(v, lim) -> tuple[str, str]:
    """A check's value and limit as text, with the digits it takes to tell them apart
    (1.00016 against 1, not 1 against 1)."""
    a, b = _fmt(v), _fmt(lim)
    for digits in (6, 8, 10):
        if a != b or not isinstance(v, (int, float)) or not isinstance(lim, (int, float)) \
                or v == lim:
            break
        a, b = number(v, f".{digits}g"), number(lim, f".{digits}g")
    return a, b


def _checks_table(checks: dict) -> str:
    def when(v):
        return None if v is None or (isinstance(v, float) and v != v) else v
    rows = [[k, *_value_vs_limit(c.get("value"), c.get("limit")),
             "PASS" if c.get("passed") else "FAIL",
             c.get("where", ""), when(c.get("when"))] if c.get("checked", True) else
            [k, None, None, "not checked", str(c.get("detail", "")).removeprefix("not checked: "),
             None] for k, c in checks.items()]
    return _table(rows, ["check", "value", "limit", "verdict", "where", "t [s]"])


def _starts_line(p) -> str:
    """What plan.starts found, in one line."""
    starts = getattr(p, "starts", None) or []
    optima = getattr(p, "optima", None) or []
    if len(starts) <= 1:
        which = starts[0]["start"] if starts else "linear"
        return (f"one start ({which}): other local optima not searched "
                "(--set plan.starts=8 tries a family)")
    # like with like: the other starts passed as the winner was, after their passes; the
    # optima not passed by their first solve's objective, said so
    passed = [r for r in starts if r.get("passed") and r["start"] != p.best_start]
    after = ", ".join(f"{_fmt(r['passed_objective'])} from {r['start']}"
                      + ("" if r.get("passed_success") else " (its passes failed)")
                      for r in passed[:3])
    first = ", ".join(f"{_fmt(o['objective'])} x{o['count']}" for o in optima
                      if "passed_objective" not in o and p.best_start not in o.get("starts", []))
    failed = [r for r in starts if not r.get("success")]
    why = "; ".join(f"{r['start']}: {r['status']}" for r in failed
                    if str(r.get("status", "")).startswith("refused"))
    optim = "optimum" if len(optima) == 1 else "optima"
    return (f"{len(starts)} starts, {len(optima)} distinct {optim}; best {_fmt(p.objective)} "
            f"from {p.best_start} after its passes"
            + (f"; others after theirs {after}" if after else "")
            + (f"; first solve only (not passed) {first}" if first else "")
            + (f"; {len(failed)} failed" if failed else "") + (f" ({why})" if why else ""))


def cmd_run(args) -> int:
    from .pipeline import run
    prob = _load(args)
    out = None if args.no_save else Path(args.out)
    prog = Progress(enabled=not (args.quiet or args.json))
    if prog.on:
        from .compute import codegen
        codegen.NOTICE = lambda text: print(f"  {text}", file=sys.stderr, flush=True)
    try:
        res = run(prob, out=out, progress=prog, dask=getattr(args, "dask", None))
    except KeyboardInterrupt as exc:
        from .pipeline import Terminated
        what = "terminated" if isinstance(exc, Terminated) else "interrupted"
        where = "" if args.no_save else f": the run folder is kept, marked FAILED ({what})"
        print(f"\n{what}{where}", file=sys.stderr)
        return 128 + exc.signum if isinstance(exc, Terminated) else 130
    if args.json:
        from .plain import to_plain
        print(json.dumps(to_plain(res.metrics, strict_json=True), indent=2))
        return res.exit_code
    p = res.plan
    if not args.quiet:
        if p is not None:
            print(f"plan     {p.method}: {p.status}, objective {_fmt(p.objective)}, "
                  f"{p.iterations} iterations, T = {_fmt(p.T)} s, build {p.build_s:.3f} s, "
                  f"solve {p.solve_s:.3f} s, max defect {_fmt(p.max_defect)}")
            print("starts   " + _starts_line(p))
        if res.retime_result is not None:
            r = res.retime_result
            print(f"retime   {r.method}: duration {_fmt(r.duration)} s "
                  f"(solve {r.solve_s * 1e3:.1f} ms, stage {r.total_s * 1e3:.1f} ms with "
                  f"its one-time setup)")
        if res.track_result is not None:
            st = res.track_result.stats
            print(f"track    {prob.track.controller} at {prob.track.rate:g} Hz: "
                  f"{_fmt(res.metrics['times'].get('track'))} s for the stage, tick median "
                  f"{_fmt(st.get('tick_us_median'))} µs")
            if "mpc_solve_us_p99" in st:
                print(f"mpc      {st['mpc_ticks']} solves at {st['mpc_rate_hz']:g} Hz "
                      f"({st['mpc_solver']}, {st['mpc_intervals']} x {st['mpc_step_s']:g} s): "
                      f"median {st['mpc_solve_us_median']:.0f} µs, p99 "
                      f"{st['mpc_solve_us_p99']:.0f} µs, max {st['mpc_solve_us_max']:.0f} µs"
                      f" against the {st['mpc_period_us']:.0f} µs period (p99 / period "
                      f"{st['mpc_rtf_p99']:.2f}, {st['mpc_late_ticks']} late)")
        if res.checks:
            print()
            print(_checks_table(res.checks))
        for a in res.metrics.get("assumptions") or []:
            print(f"assumes  {safe(a.get('text', ''))}")
    for w in res.metrics.get("warnings", []):
        _warn(w)
    if res.status == "error":
        print(f"error: {safe(res.error, lines=True)}", file=sys.stderr)
        if res.run_dir is not None:
            print(f"the run folder is kept, marked FAILED: {safe(res.run_dir)}",
                  file=sys.stderr)
    elif res.status == "failed":
        worst = ", ".join(
            f"{k}: {c.get('detail')}" if str(c.get("detail", "")).startswith("not evaluated")
            else "{} = {} {} {}".format(k, *_failed_sides(k, c))
            for k, c in res.failed_checks.items())
        print(f"FAILED checks: {safe(worst)}", file=sys.stderr)
    elif res.status == "passed":
        n = sum(1 for c in res.checks.values() if c.get("checked", True))
        off = len(res.checks) - n
        print(f"passed: {safe(prob.name)}: "
              + (f"all {n} check{'s' if n != 1 else ''} passed" if n
                 else "every stage succeeded (no checks)")
              + (f", {off} not checked" if off else "")
              + (f" ({safe(res.run_dir)})" if res.run_dir is not None and args.quiet else ""))
    if res.run_dir is not None and not args.quiet:
        print(f"\nwrote {safe(res.run_dir)}")
        if (res.run_dir / "report.html").exists():
            print(f"report {safe(res.run_dir / 'report.html')}")
        if res.metrics.get("report_error"):
            print(f"report error: {safe(res.metrics['report_error'], lines=True)}",
                  file=sys.stderr)
    return res.exit_code


def cmd_runs(args) -> int:
    from .results import list_runs, rebuild_index
    if args.rebuild_index:
        n = rebuild_index(Path(args.out), warn=_warn)
        print(f"rebuilt the index {safe(Path(args.out) / 'index.sqlite')} from {n} run "
              "folder(s)")
    runs = list_runs(Path(args.out), problem=args.problem, limit=args.limit, warn=_warn)
    if not runs:
        print(f"no runs in {safe(args.out)}")
        return 0
    rows = []
    for r in runs:
        checks = {k: c for k, c in (r["checks"] or {}).items() if c.get("checked", True)}
        verdict = "-" if not checks else f"{sum(bool(c.get('passed')) for c in checks.values())}" \
                                         f"/{len(checks)}"
        rows.append([r["run_id"], r["problem"], r["created"], r["status"], r["objective"],
                     r["duration"], verdict])
    print(_table(rows, ["run", "problem", "when", "status", "objective", "duration [s]",
                        "checks"]))
    return 0


def _flat(d, prefix=""):
    out = {}
    for k, v in (d or {}).items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        elif not isinstance(v, (list, tuple)):
            out[key] = v
    return out


def cmd_compare(args) -> int:
    from .compare import (comparability, differing_settings, load_side, optimum_verdict,
                          settings_lines)
    from .results import find_run, load_metrics
    root = Path(args.out)
    dirs = [find_run(root, r, warn=_warn) for r in args.runs]
    mets = [load_metrics(d) for d in dirs]
    sides = [load_side(d) for d in dirs]
    for w in comparability(mets, sides):
        _warn(w)
    keys = ["problem", "status", "plan.method", "plan.status", "plan.objective",
            "plan.iterations", "plan.T", "plan.solve_s", "plan.max_defect", "retime.duration",
            "track.controller", "times.plan", "times.retime", "times.track"]
    checks = sorted(set().union(*[set((m.get("checks") or {})) for m in mets]))
    flats = [_flat(m) for m in mets]
    rows = [[k] + [f.get(k) for f in flats] for k in keys if any(k in f for f in flats)]
    for c in checks:
        rows.append([f"check {c}"] + [
            "not asked" if f"checks.{c}.passed" not in f else
            "not checked" if f.get(f"checks.{c}.checked", True) is False else
            f"{_fmt(f.get(f'checks.{c}.value'))} ({'pass' if f.get(f'checks.{c}.passed') else 'FAIL'})"
            for f in flats])
    print(_table(rows, ["metric"] + [d.name for d in dirs]))
    differ = differing_settings(dirs)
    if differ:
        print(f"\nsettings that differ ({len(differ)}):")
        print("\n".join(safe(ln) for ln in settings_lines(differ, _fmt)))
    verdict = optimum_verdict(dirs, mets, _fmt)
    if verdict:
        print("\n" + verdict)
    from .report.compare_runs import compare_runs_plot
    out = root / "compare" / ("_vs_".join(d.name for d in dirs) + ".png")
    out.parent.mkdir(parents=True, exist_ok=True)
    for s in sides:
        if s["kind"] is not None:
            s["label"] = f"{s['label']} ({s['kind']})"
    names = list(dict.fromkeys(str(m.get("problem", "")) for m in mets))
    compare_runs_plot(sides, out, title=" vs ".join(names) + ": "
                      + " vs ".join(d.name for d in dirs))
    print(f"\nwrote {safe(out)}")
    return 0


def cmd_report(args) -> int:
    from .pipeline import rebuild_report
    from .results import find_run
    d = find_run(Path(args.out), args.run, warn=_warn)
    paths = rebuild_report(d)
    print(f"wrote {safe(paths.get('report.html', d / 'report.html'))}")
    return 0


def _can_display() -> bool:
    """Whether a graphical browser can open here: macOS and Windows always, elsewhere a
    display (``DISPLAY``, ``WAYLAND_DISPLAY``) or a ``BROWSER`` the user named. On a
    headless machine Python's ``webbrowser`` would fall back to a console browser (lynx,
    w3m), which cannot run the page's 3-D scene."""
    import os
    if sys.platform in ("darwin", "win32", "cygwin"):
        return True
    return any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "BROWSER"))


def cmd_view(args) -> int:
    """Open a run's report.html (self-contained: the 3-D scene and the plots work from a
    file:// address, offline) in the browser, rebuilding it from the saved data when it is
    missing. Where no browser can be opened, print its address instead (exit 0)."""
    import webbrowser
    from .pipeline import rebuild_report
    from .results import find_run
    ref = Path(args.run)
    if ref.is_dir() and not (ref / "metrics.json").exists():
        return _err(f"{args.run} is not a run folder (it has no metrics.json); give a run "
                    "folder or a run id from 'workbench runs'")
    d = find_run(Path(args.out), args.run, warn=_warn)
    report = d / "report.html"
    if not report.is_file():
        print(f"{safe(d)} has no report.html; rebuilding it from the saved data", file=sys.stderr)
        report = Path(rebuild_report(d).get("report.html", report))
    uri = report.resolve().as_uri()
    opened = False
    if _can_display():
        try:
            opened = bool(webbrowser.open(uri))
        except webbrowser.Error:
            opened = False
    if opened:
        print(f"opened {safe(uri)}")
    else:
        print(f"no browser could be opened here; the report is {safe(report.resolve())}\n"
              f"open it with a browser: {safe(uri)}")
    return 0


#: case and point statuses that ran to an outcome (a solver that did not converge, a check
#: that failed: the case ran); anything else (error, timeout, crashed) did not
_RAN = {"ok", "failed", "passed"}


def _not_ran(records: list[dict], expected: int, what: str) -> int:
    """Exit 1 (with a line saying which) when a case or point did not run, else 0. A case
    that ended the way its suite's ``expect`` says (an SQP timeout by design) ran: it gets
    a line of its own, with the suite's reason, and is not counted."""
    from .bench.summary import as_expected
    for r in records:
        exp = r.get("expected") if isinstance(r.get("expected"), dict) else None
        if exp is None or r.get("status") in ("ok",):
            if exp is not None:
                print(f"note: {safe(r.get('problem'))} {safe(_params(r))}: ran ok although the "
                      f"suite expects {safe(exp.get('status'))} ({safe(exp.get('why'))})",
                      file=sys.stderr)
            continue
        if as_expected(r):
            print(f"{what[:-1]} {safe(r.get('problem'))} {safe(_params(r))}: "
                  f"{safe(r.get('status'))}, as the suite expects: {safe(exp.get('why'))}",
                  file=sys.stderr)
    bad = [r for r in records if r.get("status") not in _RAN and not as_expected(r)]
    missing = max(0, expected - len(records))
    if not bad and not missing:
        return 0
    counts: dict = {}
    for r in bad:
        counts[r.get("status", "?")] = counts.get(r.get("status", "?"), 0) + 1
    parts = [f"{n} {s}" for s, n in sorted(counts.items())]
    if missing:
        parts.append(f"{missing} not recorded")
    print(f"{what}: {len(bad) + missing} of {expected} did not run ({', '.join(parts)})",
          file=sys.stderr)
    return 1


def _params(r: dict) -> str:
    from .text import compact, short_key
    return " ".join(f"{short_key(k)}={compact(v, none='None')}"
                    for k, v in (r.get("params") or {}).items())


def _log(m: str) -> None:
    print(safe(m, lines=True), file=sys.stderr)


def cmd_bench(args) -> int:
    from .bench import run_suite
    from .bench.summary import load_records
    out = run_suite(args.suite, jobs=args.jobs, dask=args.dask, resume=args.resume,
                    results_root=Path(args.out), log=_log, timeout_s=args.timeout,
                    allow_custom_stages=args.allow_custom_stages)
    summary = Path(out) / "summary.md"
    if summary.exists():
        print(safe(summary.read_text(), lines=True))
    print(f"wrote {safe(out)}")
    if args.publish:
        from .bench import publish
        print(f"published {safe(publish(out))}")
    meta = json.loads((Path(out) / "run.json").read_text())
    return _not_ran(load_records(Path(out) / "cases.jsonl"), int(meta.get("cases", 0)),
                    "cases")


def cmd_sweep(args) -> int:
    from .bench import run_sweep
    from .problem import parse_set_args
    from .bench.summary import load_records
    out = run_sweep(args.file, args.grid, jobs=args.jobs, dask=args.dask,
                    results_root=Path(args.out), log=_log,
                    overrides=parse_set_args(args.set), timeout_s=args.timeout,
                    pareto=args.pareto.split(",") if args.pareto else None,
                    metrics=args.metrics.split(",") if args.metrics else None,
                    report=args.report)
    meta = json.loads((Path(out) / "sweep.json").read_text())
    recs = load_records(Path(out) / "sweep.jsonl")
    passed = sum(1 for r in recs if r.get("passed"))
    print(f"sweep: {meta.get('points', len(recs))} point(s), {passed} passed their checks")
    for cid, note in (meta.get("off_neighbours") or {}).items():
        print(f"  off its neighbours: {safe(cid)}: {safe(note)}")
    print(f"wrote {safe(out)} (the table: sweep.md, sweep.csv)")
    return _not_ran(load_records(Path(out) / "sweep.jsonl"), int(meta.get("points", 0)),
                    "points")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="workbench", description=__doc__.split("\n")[0])
    ap.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = ap.add_subparsers(dest="cmd", required=True)

    def with_file(p):
        p.add_argument("file", help="problem file (YAML)")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a key, e.g. plan.intervals=200 (repeatable)")
        return with_allow_large(p)

    def with_allow_large(p):
        p.add_argument("--allow-large", action="store_true",
                       help="lift the size limits (docs/limits.md): large meshes, grids, files")
        return p

    p = with_file(sub.add_parser("validate", help="check a problem file (a folder: each "
                                                  "*.yaml in it)"))
    p.set_defaults(func=cmd_validate)
    p = with_file(sub.add_parser("model", help="print the model: nq, nu, joints, M, C, g"))
    p.add_argument("--q", help="joint positions (default: task.start.q)")
    p.add_argument("--dq", help="joint rates (default: task.start.dq)")
    p.add_argument("--latex", action="store_true", help="print the derived equations (energies)")
    p.set_defaults(func=cmd_model)
    p = with_file(sub.add_parser("run", help="plan, retime, track, check and report"))
    p.add_argument("--out", default=str(DEFAULT_RESULTS), help="results root (default results/)")
    p.add_argument("--no-save", action="store_true", help="write nothing")
    p.add_argument("--quiet", action="store_true", help="no progress, only the verdict")
    p.add_argument("--json", action="store_true", help="print metrics.json on stdout")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="solve the starts of plan.starts on this Dask scheduler")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("runs", help="list past runs")
    p.add_argument("--out", default=str(DEFAULT_RESULTS))
    p.add_argument("--problem")
    p.add_argument("--limit", type=int, default=50)
    p.add_argument("--rebuild-index", action="store_true",
                   help="rebuild index.sqlite from the run folders (metrics.json, FAILED)")
    p.set_defaults(func=cmd_runs)
    p = sub.add_parser("compare", help="two runs' metrics side by side, and an overlay plot")
    p.add_argument("runs", nargs=2, metavar="RUN")
    p.add_argument("--out", default=str(DEFAULT_RESULTS))
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("report", help="rebuild a run's report from its saved data")
    p.add_argument("run")
    p.add_argument("--out", default=str(DEFAULT_RESULTS))
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("view", help="open a run's report.html (its 3-D scene) in the browser")
    p.add_argument("run", help="a run folder or a run id from 'workbench runs'")
    p.add_argument("--out", default=str(DEFAULT_RESULTS), help="results root (default results/)")
    p.set_defaults(func=cmd_view)
    p = with_allow_large(sub.add_parser("bench", help="run a benchmark suite"))
    p.add_argument("suite")
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--dask", default=None, metavar="ADDRESS")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--allow-custom-stages", action="store_true",
                   help="let the suite's 'stage: module:function' import and run Python code "
                        "(a suite is then code, not data)")
    p.add_argument("--timeout", type=float, default=None, help="seconds per case")
    p.add_argument("--publish", action="store_true",
                   help="copy the summary and figures to results/bench/published/<suite>/")
    p.add_argument("--out", default=str(DEFAULT_RESULTS))
    p.set_defaults(func=cmd_bench)
    p = with_file(sub.add_parser("sweep", help="run the pipeline over a grid of overrides"))
    p.add_argument("--grid", action="append", required=True, metavar="KEY=V1,V2|A:B:N")
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--dask", default=None, metavar="ADDRESS")
    p.add_argument("--timeout", type=float, default=None, help="seconds per point")
    p.add_argument("--pareto", default=None, metavar="A,B",
                   help="two metrics or keys to draw the Pareto front of (both minimised)")
    p.add_argument("--metrics", default=None, metavar="M1,M2", help="metrics to plot")
    p.add_argument("--report", action="store_true", help="write each point's report too")
    p.add_argument("--out", default=str(DEFAULT_RESULTS))
    p.set_defaults(func=cmd_sweep)
    return ap


#: the exit status of a command whose output pipe was closed (``| head``): 128 + SIGPIPE,
#: what a shell reports for a process the signal ended
EXIT_CLOSED_PIPE = 141


def _closed_pipe() -> int:
    """Stop quietly when the reader of stdout went away (``workbench compare A B | head -1``):
    no message, stdout pointed at /dev/null so that the interpreter's last flush cannot fail
    again, exit 141."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):     # stdout is not a file descriptor (a test's capture)
        pass
    return EXIT_CLOSED_PIPE


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "allow_large", False):
        from .limits import set_allow_large
        set_allow_large()           # through the environment: bench and sweep workers see it
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()          # a closed pipe shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:
        return _closed_pipe()
    except ConfigError as exc:
        return _err(str(exc))
    except FileNotFoundError as exc:
        return _err(str(exc))
    except WorkbenchError as exc:       # a refusal or a solver failure: its message says what
        return _err(str(exc))
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", None)
        print("\nterminated" if signum else "\ninterrupted", file=sys.stderr)
        return 128 + signum if signum else 130
    except OSError as exc:
        from .results import _os_error
        return _err(f"could not read or write a file: {_os_error(exc)}")
    except Exception as exc:  # noqa: BLE001 - never a bare stack trace for the user
        logging.getLogger(__name__).debug("unexpected error", exc_info=True)
        return _err(f"unexpected {type(exc).__name__}: {exc} (run with -v for the traceback)")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
