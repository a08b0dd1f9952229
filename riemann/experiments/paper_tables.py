"""Paper Tables 1-3 from every evaluation under ``results/``, each row beside the paper's.

Table 1 is success in physics with Wilson intervals (1b: each stage's successes over the
episodes that reached it), Table 2 the SE(3) geodesic distance per stage, Table 3 the cost:
predict time, training memory and minutes. Each policy's row stands beside the paper's row
it is compared with (:data:`riemann.experiments.paper.COMPARED_ROW`).
"""

from __future__ import annotations

import json
from pathlib import Path

from riemann.experiments import paper
from riemann.experiments.presets import (
    NETWORK_ALONE,
    POLICY,
    RESULTS,
    checkpoint_results,
    policy_results,
    shipped_checkpoint,
)
from riemann.files import write_text
from riemann.sim import SETTINGS, STAGES, TASKS
from riemann.tables import markdown_table, write_csv


def _load_reports(results: Path) -> dict[tuple[str, str], dict]:
    """Every evaluated (policy, task): RiEMann's under ``results/``, the baselines' under
    ``results/baselines/<policy>/``."""
    baselines = results / "baselines"
    policies = [POLICY, NETWORK_ALONE]
    if baselines.is_dir():
        policies += sorted(d.name for d in baselines.iterdir() if d.is_dir())
    reports = {}
    for policy in policies:
        for task in TASKS:
            path = policy_results(results, policy) / "eval" / task / "evaluation.json"
            if path.exists():
                reports[policy, task] = json.loads(path.read_text())
    return reports


def _recipe_name(record: dict) -> str:
    """``grasp``, or ``grasp+turn`` for a stage trained on two recipes; with
    `` (+ --fit-arg)`` where extra ``riemann.fit`` arguments changed it (its record has them)."""
    name = "+".join(Path(p).stem for p in record.get("recipe", "?").split())
    return f"{name} (+ --fit-arg)" if record.get("fit_args") else name


Rows = tuple[list, list]  # (header, rows)
Evaluated = list[tuple[tuple[str, str], dict]]  # ((policy, task), report), in table order


def table_rows(reports: dict[tuple[str, str], dict], results: Path) -> dict[str, Rows]:
    """Tables 1-3 as (header, rows), each policy's row beside the paper's row it is
    compared with (:data:`riemann.experiments.paper.COMPARED_ROW`): within a task,
    RiEMann's rows first, then the baselines'."""
    evaluated = sorted(
        reports.items(),
        key=lambda kv: (kv[0][1], kv[0][0] not in (POLICY, NETWORK_ALONE), kv[0][0]),
    )
    return {
        "table1_success": success_table(evaluated),
        "table1b_stage_success": stage_success_table(evaluated),
        "table2_geodesic": geodesic_table(evaluated),
        "table3_cost": cost_table(evaluated, results),
    }


def _compared(policy: str) -> tuple[str, dict, dict]:
    """The paper's row compared with ``policy``'s: its name, success and geodesic numbers."""
    return paper.COMPARED_ROW.get(policy, ("-", {}, {}))


def success_table(evaluated: Evaluated) -> Rows:
    """Table 1: per task and policy, each setting's success [95 % interval] and the paper's."""
    header = [
        "task",
        "policy (paper row)",
        *(f"{s} {who}" for s in SETTINGS for who in ("ours [95 %]", "paper")),
    ]
    rows = []
    for (policy, task), rep in evaluated:
        row_name, paper_success, _ = _compared(policy)
        cells = []
        for s in SETTINGS:
            r = rep["settings"].get(s)
            ours = (
                "-"
                if r is None
                else (f"{r['success_rate']:.2f} [{r['wilson95'][0]:.2f}, {r['wilson95'][1]:.2f}]")
            )
            cells += [ours, _paper_cell(paper_success, task, s, "{:.2f}")]
        rows.append([task, f"{policy} ({row_name})", *cells])
    return header, rows


def stage_success_table(evaluated: Evaluated) -> Rows:
    """Table 1b: per task, policy and stage, its successes over the episodes that reached it."""
    header = ["task", "policy", "stage", *SETTINGS]
    rows = [
        [task, policy, stage, *(_stage_success(rep["settings"].get(s), stage) for s in SETTINGS)]
        for (policy, task), rep in evaluated
        for stage in STAGES[task]
    ]
    return header, rows


def geodesic_table(evaluated: Evaluated) -> Rows:
    """Table 2: per task, policy and stage, D_geo mean (median) where the network acted,
    and the paper's."""
    header = [
        "task",
        "policy (paper row)",
        "stage",
        *(f"{s} {who}" for s in SETTINGS for who in ("ours mean (median)", "paper")),
    ]
    rows = []
    for (policy, task), rep in evaluated:
        row_name, _, paper_geodesic = _compared(policy)
        for stage in STAGES[task]:
            cells = []
            for s in SETTINGS:
                r = rep["settings"].get(s)
                g = None if r is None else r["stages"][stage]
                ours = (
                    "-"
                    if g is None or g["acted_by"] != "network" or not g["geodesic"]["n"]
                    else f"{g['geodesic']['mean']:.3f} ({g['geodesic']['median']:.3f})"
                )
                cells += [ours, _paper_cell(paper_geodesic, task, s, "{:.3f}")]
            rows.append([task, f"{policy} ({row_name})", stage, *cells])
    return header, rows


def cost_table(evaluated: Evaluated, results: Path) -> Rows:
    """Table 3: per task, policy and stage, how it predicts and what it cost (the training
    record shipped beside its checkpoint under ``results``)."""
    header = [
        "task",
        "policy",
        "stage",
        "recipe",
        "turns averaged",
        "refined by registration",
        "predict median s (ours, CPU)",
        "paper predict s (A40)",
        "training peak RSS GB (ours)",
        "paper training GB",
        "train min (ours)",
        "task's evaluation min (ours)",
    ]
    rows = [
        _cost_row(policy, task, stage, rep, results)
        for (policy, task), rep in evaluated
        for stage in STAGES[task]
    ]
    return header, rows


def _cost_row(policy: str, task: str, stage: str, rep: dict, results: Path) -> list:
    shipped = shipped_checkpoint(task, stage, checkpoint_results(results, policy))
    record = shipped.with_suffix(".json")
    train = json.loads(record.read_text()) if record.exists() else {}
    predict = [
        r["stages"][stage]["predict_s"]["median"]
        for r in rep["settings"].values()
        if r["stages"][stage]["predict_s"]["n"]
    ]
    return [
        task,
        policy,
        stage,
        _recipe_name(train),
        _stage_turns(rep, stage),
        "yes" if stage in rep.get("refined", ()) else "no",
        f"{sorted(predict)[len(predict) // 2]:.3f}" if predict else "-",
        f"{paper.PREDICT_SECONDS:.2f}",
        f"{train['peak_rss_gb']:.2f}" if train else "-",
        f"{paper.TRAINING_MEMORY_GB:.0f}",
        _train_minutes(train),
        f"{rep['wall_s'] / 60:.1f}",
    ]


def _stage_turns(report: dict, stage: str) -> int:
    """The turns a stage's first predictions averaged: per stage in a report, or one count
    for every stage in one written before the checkpoints recorded their settings."""
    turns = report.get("turns", 1)
    return turns.get(stage, 1) if isinstance(turns, dict) else turns


def _paper_cell(numbers: dict, task: str, setting: str, fmt: str) -> str:
    value = numbers.get(task, {}).get(setting)
    return "-" if value is None else fmt.format(value)


def _train_minutes(train: dict) -> str:
    """A stage's training minutes; a run resumed from a checkpoint that carried no clock
    (written before :class:`riemann.training.callbacks.TrainingClock`) timed only its own part, and
    says so."""
    if not train:
        return "-"
    whole = train.get("whole_training_timed", not train.get("resumed"))
    return f"{train['train_s'] / 60:.1f}" + ("" if whole else " (resumed run only)")


def _stage_success(setting: dict | None, stage: str) -> str:
    """``succeeded/reached`` of one stage: where a task fails, which stage it fails in."""
    if setting is None or not setting["stages"][stage]["reached"]:
        return "-"
    g = setting["stages"][stage]
    return f"{g['succeeded']}/{g['reached']}"


TABLE_TITLES = {
    "table1_success": "Table 1: success rate in physics (every stage by the policy)",
    "table1b_stage_success": "Table 1b: each stage's successes over the episodes that reached it",
    "table2_geodesic": "Table 2: SE(3) geodesic distance to the expert's target, per stage",
    "table3_cost": (
        "Table 3: cost (predict time on this 2-core CPU, over the turns of the scene a "
        "stage's first prediction averages; training memory)"
    ),
}


def write_tables(results: Path = RESULTS) -> list[Path]:
    """Rewrite ``results/tables/`` from every evaluated task; returns the Markdown files."""
    reports = _load_reports(results)
    written = []
    for name, (header, rows) in table_rows(reports, results).items():
        out = results / "tables" / name
        write_csv(out.with_suffix(".csv"), header, rows)
        episodes = {f"{p}/{t}": r.get("episodes_per_setting") for (p, t), r in reports.items()}
        text = (
            f"# {TABLE_TITLES[name]}\n\nMade by `python -m riemann.reproduce` (the baseline: "
            "`--policy pointnet2`). Ours: our SAPIEN benchmark, test episodes per setting "
            f"{episodes}, the same seeds for every policy, Wilson 95 % intervals; paper: the "
            "authors' simulator (a reference, not the same experiment), RiEMann's row beside "
            "ours and PerAct's (trained with augmentation) beside the baseline's.\n\n"
            + markdown_table(header, rows)
            + "\n"
        )
        written.append(write_text(out.with_suffix(".md"), text))
    return written
