"""A physics evaluation's report: its episodes aggregated the way paper Tables 1-3 report
them (success with a Wilson 95 % interval, per-stage geodesic error against the expert's
target for the state the policy saw, failure reasons, predict time), and its files."""

from __future__ import annotations

from pathlib import Path

from riemann.evaluation.networks import StageNetwork
from riemann.files import write_json, write_text
from riemann.metrics import count_failures, summary, wilson_interval
from riemann.sim import STAGES
from riemann.tables import markdown_table, write_csv


def aggregate(
    task: str, networks: dict[str, StageNetwork], settings: list[str], episodes: list[dict]
) -> dict:
    """Per setting: success and its Wilson interval, each stage's errors (over the episodes
    that reached the stage), failure reasons and predict time."""
    report = {
        "task": task,
        "checkpoints": {s: str(n.path) for s, n in networks.items()},
        "settings": {},
    }
    for setting in settings:
        eps = [e for e in episodes if e["setting"] == setting]
        wins = sum(e["success"] for e in eps)
        lo, hi = wilson_interval(wins, len(eps))
        stages = {}
        for stage in STAGES[task]:
            rows = [s for e in eps for s in e["stages"] if s["stage"] == stage]
            stages[stage] = {
                "acted_by": "network" if stage in networks else "expert",
                "reached": len(rows),
                "succeeded": sum(r["success"] for r in rows),
                "geodesic": summary([r["geodesic"] for r in rows]),
                "translation_error": summary([r["translation_error"] for r in rows]),
                "rotation_error_deg": summary([r["rotation_error_deg"] for r in rows]),
                "predict_s": summary([t for e in eps for t in e["predict_s"].get(stage, ())]),
            }
            dirs = [r["direction_error_deg"] for r in rows if r.get("direction_error_deg")]
            if dirs:
                stages[stage]["direction_error_deg"] = summary(dirs)
        report["settings"][setting] = {
            "episodes": len(eps),
            "successes": wins,
            "success_rate": wins / len(eps),
            "wilson95": [lo, hi],
            "stages": stages,
            "failures": count_failures([e["reason"] for e in eps if not e["success"]]),
            "predict_s": summary([t for e in eps for ts in e["predict_s"].values() for t in ts]),
            "seeds": [e["seed"] for e in eps],
        }
    return report


def _mean_median(summary: dict) -> tuple[str, str]:
    """A summary's mean and median, or "-" where no episode gave a value (a stage none
    reached)."""
    if not summary["n"]:
        return "-", "-"
    return f"{summary['mean']:.3f}", f"{summary['median']:.3f}"


def report_rows(report: dict) -> tuple[list[str], list[list]]:
    """The report as one row per setting: success, interval, each stage's D_geo."""
    stages = STAGES[report["task"]]
    header = ["setting", "success", "95 % interval"]
    for stage in stages:
        header += [f"{stage} D_geo mean", f"{stage} D_geo median", f"{stage} acted by"]
    header += ["predict s (median)", "failures"]
    rows = []
    for setting, r in report["settings"].items():
        lo, hi = r["wilson95"]
        row = [
            setting,
            f"{r['successes']}/{r['episodes']} ({r['success_rate']:.2f})",
            f"[{lo:.2f}, {hi:.2f}]",
        ]
        for stage in stages:
            g = r["stages"][stage]["geodesic"]
            row += [*_mean_median(g), r["stages"][stage]["acted_by"]]
        fails = "; ".join(f"{k} ({v})" for k, v in r["failures"].items()) or "none"
        row += [_mean_median(r["predict_s"])[1], fails]
        rows.append(row)
    return header, rows


def _replaced_note(replaced: dict[str, list[int]]) -> str:
    """A sentence per setting whose seeds were replaced
    (:func:`~riemann.evaluation.episodes.episode_seeds`)."""
    notes = [
        f" {setting}: seed{'s' if len(ks) > 1 else ''} {', '.join(map(str, ks))} "
        f"{'have' if len(ks) > 1 else 'has'} no feasible layout; the next seed"
        f"{'s' if len(ks) > 1 else ''} past the range ran instead."
        for setting, ks in replaced.items()
    ]
    return "".join(notes)


def write_report(report: dict, out: Path) -> None:
    """``evaluation.json`` (everything), ``evaluation.csv`` and ``evaluation.md`` (the rows)."""
    header, rows = report_rows(report)
    write_json(out / "evaluation.json", report)
    write_csv(out / "evaluation.csv", header, rows)
    ckpts = ", ".join(f"{s}: `{p}`" for s, p in report["checkpoints"].items())
    text = (
        f"# {report['task']}: physics evaluation\n\n"
        f"{report['episodes_per_setting']} test episodes per setting (seeds "
        f"{report['first_seed']} on), {report['n_points']}-point clouds. Checkpoints: {ckpts}; "
        "the expert acts in the other stages. D_geo of a stage is measured against the "
        "expert's target for the state the policy saw, over the episodes that reached it."
        + _replaced_note(report.get("replaced") or {})
        + "\n\n"
        + markdown_table(header, rows)
        + "\n"
    )
    write_text(out / "evaluation.md", text)
