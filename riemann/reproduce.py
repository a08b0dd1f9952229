"""``python -m riemann.reproduce --task mug_on_rack`` (or ``--task all``): paper Tables 1-3.

For each task, as its preset ``conf/tasks/<task>.yaml`` says: simulate the demonstrations
(cached under ``--data``), train one policy per stage (``riemann.fit`` in a subprocess, so
each stage's peak memory is its own), ship the best checkpoint to
``results/checkpoints/<task>/<stage>.ckpt``, evaluate it in physics on the five settings
(:func:`riemann.rollout.evaluate_in_physics`, figures in ``results/figures/<task>/``), and
write ``results/tables/table{1_success,2_geodesic,3_cost}.{md,csv}`` from every task
evaluated so far, beside the paper's numbers.

Resumable: a stage whose checkpoint is shipped is not trained again (``--retrain`` forces
it), an interrupted training resumes from its ``last.ckpt``, and the evaluation skips the
episodes it has finished.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from riemann import paper
from riemann.files import atomic_write, write_json, write_text
from riemann.policy.config import CONF_DIR, resolve_config_path
from riemann.runs import fit_in_subprocess
from riemann.sim import SETTINGS, STAGES, TASKS, TEST_SEED_START
from riemann.tables import markdown_table, write_csv

RESULTS = Path("results")


@dataclass(frozen=True)
class TaskPreset:
    """``conf/tasks/<task>.yaml``: the recipe (a ``riemann.fit`` config) of each stage, the
    demonstrations and the evaluation."""

    task: str
    recipes: dict[str, Path]
    demo_setting: str = "T"
    demo_episodes: int = 10
    settings: tuple[str, ...] = SETTINGS
    episodes: int = 20
    seed: int = TEST_SEED_START

    @classmethod
    def load(cls, task: str) -> TaskPreset:
        path = CONF_DIR / "tasks" / f"{task}.yaml"
        data = yaml.safe_load(path.read_text())
        if data.get("task") != task:
            raise ValueError(f"{path}: task must be {task!r}, got {data.get('task')!r}")
        stages = data.get("stages") or {}
        if set(stages) != set(STAGES[task]):
            raise ValueError(f"{path}: stages must be {list(STAGES[task])}, got {list(stages)}")
        demos, evaluation = data.get("demos", {}), data.get("evaluation", {})
        return cls(
            task=task,
            recipes={s: resolve_config_path(stages[s]) for s in STAGES[task]},
            demo_setting=demos.get("setting", "T"),
            demo_episodes=int(demos.get("episodes", 10)),
            settings=tuple(evaluation.get("settings", SETTINGS)),
            episodes=int(evaluation.get("episodes", 20)),
            seed=int(evaluation.get("seed", TEST_SEED_START)),
        )

    def fit_args(self, stage: str, data: Path) -> list[str]:
        """The ``riemann.fit`` arguments that train ``stage`` on this preset's demos."""
        return [
            "--config",
            str(self.recipes[stage]),
            f"--data.root={data}",
            f"--data.task={self.task}",
            f"--data.stage={stage}",
            f"--data.setting={self.demo_setting}",
            f"--data.episodes={self.demo_episodes}",
            "--data.synthetic_episodes=0",
        ]


def shipped_checkpoint(task: str, stage: str, results: Path = RESULTS) -> Path:
    return results / "checkpoints" / task / f"{stage}.ckpt"


def train_stage(
    preset: TaskPreset,
    stage: str,
    data: Path,
    work: Path,
    results: Path,
    retrain: bool = False,
    fit_args: tuple[str, ...] = (),
) -> dict:
    """Train ``stage`` (unless shipped already) and ship its best checkpoint; returns the
    training record (seconds, peak memory, where it came from)."""
    target = shipped_checkpoint(preset.task, stage, results)
    record_path = target.with_suffix(".json")
    if target.exists() and record_path.exists() and not retrain:
        return json.loads(record_path.read_text())
    root = work / preset.task / stage
    if retrain and root.exists():
        shutil.rmtree(root)
    print(f"training {preset.task}/{stage}", flush=True)
    run = fit_in_subprocess([*preset.fit_args(stage, data), *fit_args], root)
    with atomic_write(target, binary=True) as f:
        f.write(run.checkpoint.read_bytes())
    record = {
        "task": preset.task,
        "stage": stage,
        "recipe": str(preset.recipes[stage]),
        "source": str(run.checkpoint),
        "train_s": run.train_s,
        "peak_rss_gb": run.peak_rss_gb,
        "resumed": run.resumed,
        "fit_args": list(fit_args),
    }
    write_json(record_path, record)
    return record


def reproduce_task(
    preset: TaskPreset,
    data: Path,
    work: Path,
    results: Path,
    retrain: bool = False,
    episodes: int | None = None,
    fit_args: tuple[str, ...] = (),
) -> dict:
    """Demos, training of every stage, evaluation in physics: one task's rows."""
    from riemann.rollout import evaluate_in_physics

    training = {
        s: train_stage(preset, s, data, work, results, retrain, fit_args) for s in preset.recipes
    }
    report = evaluate_in_physics(
        preset.task,
        {s: shipped_checkpoint(preset.task, s, results) for s in preset.recipes},
        preset.settings,
        episodes or preset.episodes,
        preset.seed,
        out=results / "eval" / preset.task,
        figures=results / "figures" / preset.task,
    )
    report["training"] = training
    return report


def _load_reports(results: Path) -> dict[str, dict]:
    reports = {}
    for task in TASKS:
        path = results / "eval" / task / "evaluation.json"
        if path.exists():
            reports[task] = json.loads(path.read_text())
    return reports


def table_rows(reports: dict[str, dict], results: Path) -> dict[str, tuple[list, list]]:
    """Tables 1-3 as (header, rows), ours beside the paper's."""
    t1 = ["task", *(f"{s} {who}" for s in SETTINGS for who in ("ours [95 %]", "paper"))]
    t2 = [
        "task",
        "stage",
        *(f"{s} {who}" for s in SETTINGS for who in ("ours mean (median)", "paper")),
    ]
    t3 = [
        "task",
        "stage",
        "preset",
        "predict median s (ours, CPU)",
        "paper predict s (A40)",
        "training peak RSS GB (ours)",
        "paper training GB",
        "train min (ours)",
        "task's evaluation min (ours)",
    ]
    t1b = ["task", "stage", *SETTINGS]
    rows1, rows1b, rows2, rows3 = [], [], [], []
    for task, rep in reports.items():
        cells = []
        for s in SETTINGS:
            r = rep["settings"].get(s)
            ours = (
                "-"
                if r is None
                else (f"{r['success_rate']:.2f} [{r['wilson95'][0]:.2f}, {r['wilson95'][1]:.2f}]")
            )
            cells += [ours, f"{paper.SUCCESS[task][s]:.2f}"]
        rows1.append([task, *cells])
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
                cells += [ours, f"{paper.GEODESIC[task][s]:.3f}"]
            rows2.append([task, stage, *cells])
            rows1b.append(
                [task, stage, *(_stage_success(rep["settings"].get(s), stage) for s in SETTINGS)]
            )
            record = shipped_checkpoint(task, stage, results).with_suffix(".json")
            train = json.loads(record.read_text()) if record.exists() else {}
            predict = [
                r["stages"][stage]["predict_s"]["median"]
                for r in rep["settings"].values()
                if r["stages"][stage]["predict_s"]["n"]
            ]
            rows3.append(
                [
                    task,
                    stage,
                    Path(train.get("recipe", "?")).stem,
                    f"{sorted(predict)[len(predict) // 2]:.3f}" if predict else "-",
                    f"{paper.PREDICT_SECONDS:.2f}",
                    f"{train['peak_rss_gb']:.2f}" if train else "-",
                    f"{paper.TRAINING_MEMORY_GB:.0f}",
                    f"{train['train_s'] / 60:.1f}" if train else "-",
                    f"{rep['wall_s'] / 60:.1f}",
                ]
            )
    return {
        "table1_success": (t1, rows1),
        "table1b_stage_success": (t1b, rows1b),
        "table2_geodesic": (t2, rows2),
        "table3_cost": (t3, rows3),
    }


def _stage_success(setting: dict | None, stage: str) -> str:
    """``succeeded/reached`` of one stage: where a task fails, which stage it fails in."""
    if setting is None or not setting["stages"][stage]["reached"]:
        return "-"
    g = setting["stages"][stage]
    return f"{g['succeeded']}/{g['reached']}"


TABLE_TITLES = {
    "table1_success": "Table 1: success rate in physics (RiEMann, every stage by the policy)",
    "table1b_stage_success": "Table 1b: each stage's successes over the episodes that reached it",
    "table2_geodesic": "Table 2: SE(3) geodesic distance to the expert's target, per stage",
    "table3_cost": "Table 3: cost (predict time on this 2-core CPU, training memory)",
}


def write_tables(results: Path = RESULTS) -> list[Path]:
    """Rewrite ``results/tables/`` from every evaluated task; returns the Markdown files."""
    reports = _load_reports(results)
    written = []
    for name, (header, rows) in table_rows(reports, results).items():
        out = results / "tables" / name
        write_csv(out.with_suffix(".csv"), header, rows)
        episodes = {t: r.get("episodes_per_setting") for t, r in reports.items()}
        text = (
            f"# {TABLE_TITLES[name]}\n\nMade by `python -m riemann.reproduce`. Ours: our "
            f"SAPIEN benchmark, test episodes per setting {episodes}, Wilson 95 % "
            "intervals; paper: the authors' simulator (a reference, not the same "
            "experiment).\n\n" + markdown_table(header, rows) + "\n"
        )
        written.append(write_text(out.with_suffix(".md"), text))
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.reproduce", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--task", required=True, choices=[*TASKS, "all"])
    ap.add_argument("--data", type=Path, default=Path("data"), help="demonstration root")
    ap.add_argument(
        "--work",
        type=Path,
        default=Path("outputs/reproduce"),
        help="training runs (logs, every checkpoint)",
    )
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--episodes", type=int, help="test episodes per setting (preset: 20)")
    ap.add_argument("--retrain", action="store_true", help="train even if a checkpoint is shipped")
    ap.add_argument(
        "--tables-only", action="store_true", help="rewrite results/tables/ from results/eval/"
    )
    ap.add_argument(
        "--fit-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="an extra riemann.fit argument for every stage, e.g. --fit-arg=--trainer.max_epochs=5",
    )
    args = ap.parse_args(argv)
    tasks = TASKS if args.task == "all" else (args.task,)
    for task in () if args.tables_only else tasks:
        t0 = time.perf_counter()
        preset = TaskPreset.load(task)
        reproduce_task(
            preset,
            args.data,
            args.work,
            args.results,
            args.retrain,
            args.episodes,
            tuple(args.fit_arg),
        )
        print(f"{task}: {(time.perf_counter() - t0) / 60:.1f} min in this run")
    for path in write_tables(args.results):
        print(path.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
