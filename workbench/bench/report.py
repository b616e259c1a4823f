"""Benchmark output: results.csv, results.jsonl, summary.json, summary.md and PNG plots, all written atomically.

Accounting, per family and method:
  problems   rows (one per problem)
  valid      start and goal collision-free and within limits under our collision model
  invalid    start or goal invalid: reported with the reason, not run, not counted as failures
  errors     the problem could not even be loaded (counted as attempted and failed)
  success rate = solved / (valid + errors); a success is a plan whose executed motion verified (the quintic a
               ROS joint_trajectory_controller runs through the exported points, and the straight segments)
  times and path lengths are over the solved problems only.
  executed motion, over the solved problems: the largest deviation of the executed quintic from the checked
               straight path (rad, and its bound in mm of robot-point motion) and the smallest clearance kept
               along it (mm).
  forms        with ``--forms primitive,cloud`` each method is counted per form: summary.json names it METHOD in
               the primitive form and METHOD@FORM in another (``series_key``), and ``form_comparison`` pairs each
               problem's rows of the two forms (valid in both, solved by each, median time and path ratios).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections import Counter, OrderedDict
from pathlib import Path
from typing import Any, Iterable, Sequence

from workbench.atomic import write_atomic, write_bytes_atomic  # noqa: F401


COLUMNS = ("family", "index", "method", "valid", "success", "reason", "time_s", "iterations", "deadlocks",
           "subgoals", "path_length_rad", "min_clearance_m", "executed_deviation_rad", "executed_deviation_m",
           "executed_clearance_m", "form")  # form last: the columns before keep their places
EXECUTED = ("executed_deviation_rad", "executed_deviation_m", "executed_clearance_m")  # from the verifier


def _value(row: dict[str, Any], key: str) -> Any:
    """A row's field; the executed-motion figures may sit in the row's ``extra`` (as the runner keeps them)."""
    if key == "form":
        return row_form(row)
    if key in row or key not in EXECUTED:
        return row.get(key)
    return (row.get("extra") or {}).get(key)
METHOD_ORDER = ("full", "lookahead", "constraints", "apf", "rrtconnect", "roboplan")
FORM_ORDER = ("primitive", "cloud")
PRIMITIVE = "primitive"


def row_form(row: dict[str, Any]) -> str:
    """A row's form (rows written before forms existed are of the primitive form)."""
    return row.get("form") or PRIMITIVE


def series_key(method: str, form: str) -> str:
    """How the summary names a method in a form: the method itself in the primitive form, METHOD@FORM else."""
    return method if form == PRIMITIVE else f"{method}@{form}"


# ---------------------------------------------------------------------------------------------- files
def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return ""
        return f"{v:.6g}"
    return str(v)


def results_csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(_value(r, c)) for c in COLUMNS])
    return buf.getvalue()


def read_results_csv(path: str | Path) -> list[dict[str, Any]]:
    """The CSV back as rows with typed values (for tests and re-reporting)."""
    out = []
    with open(path, newline="", encoding="utf-8") as f:
        for rec in csv.DictReader(f):
            row: dict[str, Any] = dict(rec)
            for k in ("valid", "success"):
                row[k] = {"true": True, "false": False}.get(rec[k])
            for k in ("time_s", "path_length_rad", "min_clearance_m") + EXECUTED:
                row[k] = float(rec[k]) if rec.get(k) else None
            for k in ("iterations", "deadlocks", "subgoals"):
                row[k] = int(rec[k]) if rec[k] else None
            out.append(row)
    return out


def _jsonable(o: Any) -> Any:
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if hasattr(o, "item") and callable(o.item):  # numpy scalar
        return _jsonable(o.item())
    return o


def results_jsonl(rows: Sequence[dict[str, Any]]) -> str:
    return "".join(json.dumps(_jsonable(r), allow_nan=False) + "\n" for r in rows)


# ---------------------------------------------------------------------------------------------- summary
def reason_class(reason: str) -> str:
    """A failure reason without its per-problem details, for counting."""
    r = (reason or "").strip()
    if not r:
        return "unknown"
    if r.startswith("reached, but the dense verifier rejected"):
        return "reached, but the dense verifier rejected the path"
    if r.startswith("error loading the problem"):
        m = re.match(r"error loading the problem: (\w+)", r)
        return "error loading the problem" + (f": {m.group(1)}" if m else "")
    if r.startswith("error"):
        m = re.match(r"error: (\w+)", r)
        return "error" + (f": {m.group(1)}" if m else "")
    if r.startswith("QP infeasible"):
        return "QP infeasible"
    targets = re.findall(r"(?:^|; )(start|goal) (in collision|outside joint limits|end-effector pose unreachable)", r)
    if targets:  # an invalid problem: "start in collision (...); goal outside joint limits: ..."
        return "; ".join(f"{label} {kind}" for label, kind in targets)
    r = re.sub(r"\s*\([^()]*\d[^()]*\)", "", r)  # "(panda_link7 / can, -2.1 mm)", "(60)", "(10 s)"
    return r


def percentile(values: Sequence[float], q: float) -> float | None:
    v = sorted(values)
    if not v:
        return None
    k = (len(v) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def _stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    valid = [r for r in rows if r.get("valid") is True]
    invalid = [r for r in rows if r.get("valid") is False]
    unknown = [r for r in rows if r.get("valid") is None]
    attempted = valid + unknown
    solved = [r for r in attempted if r.get("success")]
    times = [float(r["time_s"]) for r in solved if r.get("time_s") is not None]
    lengths = [float(r["path_length_rad"]) for r in solved if r.get("path_length_rad") is not None]
    fails = Counter(reason_class(r.get("reason", "")) for r in attempted if not r.get("success"))
    executed = {k: [float(_value(r, k)) for r in solved if _value(r, k) is not None] for k in EXECUTED}
    inv = Counter(reason_class(r.get("reason", "")) for r in invalid)
    return {
        "problems": len(rows),
        "valid": len(valid),
        "invalid": len(invalid),
        "errors_before_validity": len(unknown),
        "solved": len(solved),
        "success_rate": (len(solved) / len(attempted)) if attempted else None,
        "time_median_s": percentile(times, 50),
        "time_p95_s": percentile(times, 95),
        "time_mean_s": (sum(times) / len(times)) if times else None,
        "path_length_median_rad": percentile(lengths, 50),
        "executed_measured": len(executed["executed_deviation_rad"]),  # solved rows carrying the figures
        "executed_deviation_max_rad": max(executed["executed_deviation_rad"], default=None),
        "executed_deviation_max_m": max(executed["executed_deviation_m"], default=None),
        "executed_clearance_min_m": min(executed["executed_clearance_m"], default=None),
        "executed_clearance_median_m": percentile(executed["executed_clearance_m"], 50),
        "failure_reasons": dict(fails.most_common()),
        "invalid_reasons": dict(inv.most_common()),
    }


def _ordered_methods(rows: Iterable[dict[str, Any]]) -> list[str]:
    present = list(OrderedDict.fromkeys(r["method"] for r in rows))
    return [m for m in METHOD_ORDER if m in present] + [m for m in present if m not in METHOD_ORDER]


def _ordered_forms(rows: Iterable[dict[str, Any]]) -> list[str]:
    present = list(OrderedDict.fromkeys(row_form(r) for r in rows))
    return [f for f in FORM_ORDER if f in present] + [f for f in present if f not in FORM_ORDER]


def _series_stats(rows: Sequence[dict[str, Any]], method: str, form: str) -> dict[str, Any]:
    return {"method": method, "form": form, **_stats(rows)}


def summarize(rows: Sequence[dict[str, Any]], *, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """Per family and overall, the stats of each method in each form, keyed by ``series_key``."""
    families = list(OrderedDict.fromkeys(r["family"] for r in rows))
    methods = _ordered_methods(rows)
    forms = _ordered_forms(rows)
    series = [(m, fm) for m in methods for fm in forms if any(r["method"] == m and row_form(r) == fm for r in rows)]
    per: dict[str, dict[str, Any]] = {}
    for f in families:
        per[f] = {}
        for m, fm in series:
            sel = [r for r in rows if r["family"] == f and r["method"] == m and row_form(r) == fm]
            if sel:
                per[f][series_key(m, fm)] = _series_stats(sel, m, fm)
    overall = {series_key(m, fm): _series_stats([r for r in rows if r["method"] == m and row_form(r) == fm], m, fm)
               for m, fm in series}
    summary = {"meta": meta or {}, "families": families, "methods": methods, "forms": forms,
               "series": [series_key(m, fm) for m, fm in series], "per_family": per, "overall": overall}
    if PRIMITIVE in forms and len(forms) > 1:
        summary["form_comparison"] = compare_forms(rows, families, methods, [f for f in forms if f != PRIMITIVE])
    return summary


def _paired(rows: Sequence[dict[str, Any]], method: str, form: str) -> dict[str, Any]:
    """One method's rows of the primitive form and of ``form``, paired by problem."""
    by_form: dict[str, dict[tuple[str, str], dict[str, Any]]] = {PRIMITIVE: {}, form: {}}
    for r in rows:
        if r["method"] == method and row_form(r) in by_form:
            by_form[row_form(r)][(r["family"], str(r["index"]))] = r
    pairs = [(p, by_form[form][k]) for k, p in by_form[PRIMITIVE].items() if k in by_form[form]]
    both_valid = [(p, c) for p, c in pairs if p.get("valid") is True and c.get("valid") is True]
    both_solved = [(p, c) for p, c in both_valid if p.get("success") and c.get("success")]

    def ratios(key: str) -> list[float]:
        return [float(c[key]) / float(p[key]) for p, c in both_solved
                if p.get(key) and c.get(key) is not None and math.isfinite(float(p[key]))]

    return {
        "problems": len(pairs),
        "valid_both": len(both_valid),
        "invalid_in_form_only": sum(1 for p, c in pairs if p.get("valid") is True and c.get("valid") is False),
        "solved_primitive": sum(1 for p, _ in both_valid if p.get("success")),
        "solved_form": sum(1 for _, c in both_valid if c.get("success")),
        "solved_both": len(both_solved),
        "time_ratio_median": percentile(ratios("time_s"), 50),  # form / primitive, over problems both solved
        "path_length_ratio_median": percentile(ratios("path_length_rad"), 50),
    }


def compare_forms(rows: Sequence[dict[str, Any]], families: Sequence[str], methods: Sequence[str],
                  forms: Sequence[str]) -> dict[str, Any]:
    """Each method in each of ``forms`` against the primitive form, problem by problem, per family and overall:
    {"per_family": {family: {METHOD@FORM: figures}}, "overall": {METHOD@FORM: figures}}."""
    out: dict[str, Any] = {"per_family": {}, "overall": {}}
    for fm in forms:
        for m in methods:
            key = series_key(m, fm)
            for f in families:
                sel = [r for r in rows if r["family"] == f]
                figures = _paired(sel, m, fm)
                if figures["problems"]:
                    out["per_family"].setdefault(f, {})[key] = {"method": m, "form": fm, **figures}
            figures = _paired(rows, m, fm)
            if figures["problems"]:
                out["overall"][key] = {"method": m, "form": fm, **figures}
    return out


def _fmt_time(s: float | None) -> str:
    if s is None:
        return "–"
    if s < 1e-3:
        return f"{s * 1e6:.0f} µs"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def _fmt_mm(v: float | None) -> str:
    return "–" if v is None else f"{v * 1e3:.2f} mm"


def _fmt(v: float | None, spec: str = ".2f") -> str:
    return "–" if v is None else format(v, spec)


def _ordered_forms_of(summary: dict[str, Any]) -> list[str]:
    return list(summary.get("forms") or [PRIMITIVE])


def _label(key: str, s: dict[str, Any], with_form: bool) -> str:
    """The method cell (and the form cell) of a table row."""
    return f"{s.get('method', key)} | {s.get('form', PRIMITIVE)}" if with_form else key


def _ratio(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


def _form_comparison_lines(summary: dict[str, Any]) -> list[str]:
    """Each method in a form against the primitive form, problem by problem."""
    comparison = summary["form_comparison"]
    lines = ["Each form against the primitive form, problem by problem: the problems valid in both forms (and "
             "those valid only as primitives: a cloud's voxels reach up to a voxel diagonal beyond the surface), how "
             "many each form solved of those, and over the problems both solved the median ratio of planning time "
             "and of path length (form / primitive).", "",
             "| family | method | form | valid in both | invalid in the form only | solved primitive / form | "
             "solved by both | median time ratio | median path length ratio |",
             "|---|---|---|---|---|---|---|---|---|"]
    blocks = [(f, c) for f, c in comparison["per_family"].items()]
    if len(summary["families"]) > 1:
        blocks.append(("**all**", comparison["overall"]))
    for f, per in blocks:
        for c in per.values():
            lines.append(f"| {f} | {c['method']} | {c['form']} | {c['valid_both']} / {c['problems']} | "
                         f"{c['invalid_in_form_only']} | {c['solved_primitive']} / {c['solved_form']} | "
                         f"{c['solved_both']} | {_ratio(c['time_ratio_median'])} | "
                         f"{_ratio(c['path_length_ratio_median'])} |")
    return lines


def summary_markdown(summary: dict[str, Any], *, floor_md: str | None = None) -> str:
    meta = summary.get("meta", {})
    lines = ["# Benchmark summary", ""]
    if meta:
        for k in ("command", "time_limit_s", "workers", "cluster", "started", "elapsed_s", "host", "parameters",
                  "git_head", "source_sha256"):
            if meta.get(k) not in (None, "", [], {}):
                v = meta[k]
                if k == "elapsed_s":
                    v = f"{v:.0f} s"
                lines.append(f"- {k.replace('_', ' ')}: `{v}`" if k == "command" else f"- {k.replace('_', ' ')}: {v}")
        cloud = meta.get("cloud")
        if cloud:
            lines.append(f"- cloud form: obstacles' surfaces sampled at {cloud['density_per_m2']:g} points per m^2, "
                         f"voxel edge {cloud['resolution_m']:g} m, clouds in {cloud['folder']}")
        lines.append("")
    lines += ["Success rate over valid problems (start and goal collision-free under our collision model); "
              "times (planning only: the stepper run, or OMPL solve + simplify) and path lengths (joint space) "
              "over solved problems.", ""]
    with_form = _ordered_forms_of(summary) != [PRIMITIVE]  # a form column once a form other than primitive ran
    form_head, form_rule = (" form |", "---|") if with_form else ("", "")
    header = (f"| family | method |{form_head} valid / problems | solved | success rate | median time | p95 time | "
              "median path length |")
    lines += [header, "|---|---|" + form_rule + "---|---|---|---|---|---|"]
    for f in summary["families"]:
        for m, s in summary["per_family"][f].items():
            rate = "–" if s["success_rate"] is None else f"{100 * s['success_rate']:.1f} %"
            valid = f"{s['valid']} / {s['problems']}"
            if s["errors_before_validity"]:
                valid += f" (+{s['errors_before_validity']} not loadable)"
            lines.append(f"| {f} | {_label(m, s, with_form)} | {valid} | {s['solved']} | {rate} | "
                         f"{_fmt_time(s['time_median_s'])} | {_fmt_time(s['time_p95_s'])} | "
                         f"{_fmt(s['path_length_median_rad'])} rad |")
    if len(summary["families"]) > 1:
        for m, s in summary["overall"].items():
            rate = "–" if s["success_rate"] is None else f"{100 * s['success_rate']:.1f} %"
            lines.append(f"| **all** | {_label(m, s, with_form)} | {s['valid']} / {s['problems']} | {s['solved']} | "
                         f"{rate} | {_fmt_time(s['time_median_s'])} | {_fmt_time(s['time_p95_s'])} | "
                         f"{_fmt(s['path_length_median_rad'])} rad |")
    if summary.get("form_comparison"):
        lines += [""] + _form_comparison_lines(summary)
    lines += ["", "Executed motion over the solved problems: what a ROS joint_trajectory_controller runs from the "
              "exported points (the quintic of each interval), as verified: its largest deviation from the "
              "checked straight path (mrad; bound in mm of robot-point motion) and the clearance it keeps.", "",
              f"| family | method |{form_head} solved | measured | largest deviation executed vs checked path | "
              "smallest clearance kept | median clearance kept |", "|---|---|" + form_rule + "---|---|---|---|---|"]
    rows_exec = [(f, m, s) for f in summary["families"] for m, s in summary["per_family"][f].items()]
    if len(summary["families"]) > 1:
        rows_exec += [("**all**", m, s) for m, s in summary["overall"].items()]
    for f, m, s in rows_exec:
        dev, dev_m = s.get("executed_deviation_max_rad"), s.get("executed_deviation_max_m")
        lines.append(f"| {f} | {_label(m, s, with_form)} | {s['solved']} | {s.get('executed_measured', 0)} | "
                     + ("–" if dev is None else f"{dev * 1e3:.2f} mrad (<= {dev_m * 1e3:.2f} mm)") + " | "
                     + _fmt_mm(s.get("executed_clearance_min_m")) + " | "
                     + _fmt_mm(s.get("executed_clearance_median_m")) + " |")
    lines += ["", "## Failure reasons", ""]
    for f in summary["families"]:
        lines.append(f"### {f}")
        lines.append("")
        any_line = False
        for m, s in summary["per_family"][f].items():
            if s["failure_reasons"]:
                any_line = True
                reasons = "; ".join(f"{n} × {r}" for r, n in s["failure_reasons"].items())
                lines.append(f"- {m}: {reasons}")
        if not any_line:
            lines.append("- none")
        for form in _ordered_forms_of(summary):  # every method of a form sees the same invalid problems
            inv = Counter()
            n_inv = 0
            for s in summary["per_family"][f].values():
                if s.get("form", PRIMITIVE) != form:
                    continue
                n_inv = max(n_inv, s["invalid"])
                if not inv:
                    inv.update(s["invalid_reasons"])
            if n_inv:
                lines.append(f"- invalid{f' in the {form} form' if with_form else ''} (not run, apart from failures): "
                             f"{n_inv} problems: " + "; ".join(f"{n} × {r}" for r, n in inv.most_common()))
        lines.append("")
    if floor_md:
        lines += [floor_md.strip(), ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- plots
_COLORS = {"full": "#1f77b4", "lookahead": "#9467bd", "constraints": "#ff7f0e", "apf": "#2ca02c", "rrtconnect": "#d62728", "roboplan": "#8c564b"}


def _series(summary: dict[str, Any]) -> list[str]:
    """The plotted series: each method in each form (summaries written before forms: the methods)."""
    return list(summary.get("series") or summary["methods"])


def _series_style(summary: dict[str, Any], key: str) -> dict[str, Any]:
    """A method's colour; a form other than primitive hatched."""
    s = summary["overall"].get(key, {})
    style: dict[str, Any] = {"color": _COLORS.get(s.get("method", key))}
    if s.get("form", PRIMITIVE) != PRIMITIVE:
        style.update(hatch="//", edgecolor="white")
    return style


def _savefig(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())


def plot_success(summary: dict[str, Any], path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    families, methods = summary["families"], _series(summary)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(families) * max(1, len(methods)) / 2), 3.8))
    width = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        xs, ys = [], []
        for i, f in enumerate(families):
            s = summary["per_family"][f].get(m)
            if s is None or s["success_rate"] is None:
                continue
            xs.append(i + (k - (len(methods) - 1) / 2) * width)
            ys.append(100 * s["success_rate"])
        bars = ax.bar(xs, ys, width=width * 0.95, label=m, **_series_style(summary, m))
        for b, y in zip(bars, ys):
            ax.text(b.get_x() + b.get_width() / 2, y + 1, f"{y:.0f}", ha="center", va="bottom", fontsize=7)
    labels = []
    for f in families:
        n = max((s["valid"] for s in summary["per_family"][f].values()), default=0)
        labels.append(f"{f}\n({n} valid)")
    ax.set_xticks(range(len(families)), labels)
    ax.set_ylim(0, 109)
    ax.set_ylabel("success rate over valid problems (%)")
    ax.set_title("Success rate per family" + (", method and form" if _ordered_forms_of(summary) != [PRIMITIVE]
                                                            else ""))
    ax.legend(fontsize=8, ncols=len(methods), loc="upper center", bbox_to_anchor=(0.5, -0.18), frameon=False)
    ax.grid(axis="y", alpha=0.3)
    path = Path(path)
    _savefig(fig, path)
    plt.close(fig)
    return path


def plot_times(rows: Sequence[dict[str, Any]], summary: dict[str, Any], path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    import numpy as np

    families, methods = summary["families"], _series(summary)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(families) * max(1, len(methods)) / 2), 3.8))
    width = 0.8 / max(1, len(methods))
    rng = np.random.default_rng(0)
    handles = {}
    for k, m in enumerate(methods):
        for i, f in enumerate(families):
            t = [r["time_s"] for r in rows if r["family"] == f and series_key(r["method"], row_form(r)) == m
                 and r.get("success") and r.get("valid") is not False and r.get("time_s")]
            if not t:
                continue
            x = i + (k - (len(methods) - 1) / 2) * width
            style = _series_style(summary, m)
            colour, other_form = style["color"], "hatch" in style  # another form: dashed box, hollow markers
            line = {"color": colour or "grey", "linestyle": "--" if other_form else "-"}
            ax.boxplot([t], positions=[x], widths=width * 0.8, showfliers=False, manage_ticks=False,
                       medianprops={"color": "black"}, boxprops=line, whiskerprops=line, capprops=line)
            h = ax.scatter(x + rng.uniform(-0.3, 0.3, len(t)) * width, t, s=5, alpha=0.45, label=m,
                           **({"facecolors": "none", "edgecolors": colour} if other_form else {"color": colour}))
            handles.setdefault(m, h)
    ax.set_yscale("log")
    ax.set_xticks(range(len(families)), families)
    ax.set_xlim(-0.6, len(families) - 0.4)
    ax.set_ylabel("planning time of solved problems (s, log)")
    ax.set_title("Planning time distribution")
    if handles:
        ax.legend(list(handles.values()), list(handles), fontsize=8, ncols=len(handles), loc="upper center",
                  bbox_to_anchor=(0.5, -0.12), frameon=False, markerscale=3)
    ax.grid(axis="y", alpha=0.3, which="both")
    path = Path(path)
    _savefig(fig, path)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------- all at once
def write_report(out: str | Path, rows: Sequence[dict[str, Any]], *, meta: dict[str, Any] | None = None,
                 floor: dict[str, Any] | None = None, plots: bool = True) -> dict[str, Path]:
    """Every output file into ``out``; returns {name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    files["results.csv"] = write_atomic(out / "results.csv", results_csv(rows))
    files["results.jsonl"] = write_atomic(out / "results.jsonl", results_jsonl(rows))
    summary = summarize(rows, meta=meta)
    floor_md = None
    if floor is not None:
        from workbench.bench.floor import floor_markdown

        summary["floor"] = floor
        floor_md = floor_markdown(floor)
        files["floor.json"] = write_atomic(out / "floor.json", json.dumps(_jsonable(floor), indent=1,
                                                                          allow_nan=False))
        files["floor.md"] = write_atomic(out / "floor.md", floor_md)
    files["summary.json"] = write_atomic(out / "summary.json", json.dumps(_jsonable(summary), indent=1,
                                                                          allow_nan=False))
    files["summary.md"] = write_atomic(out / "summary.md", summary_markdown(summary, floor_md=floor_md))
    if plots and rows:
        files["success_rate.png"] = plot_success(summary, out / "success_rate.png")
        files["time_distribution.png"] = plot_times(rows, summary, out / "time_distribution.png")
    return files
