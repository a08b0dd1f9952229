"""``python -m riemann.reproduce --task mug_on_rack`` (or ``--task all``): paper Tables 1-3.

For each task, as its preset ``conf/tasks/<task>.yaml`` says: simulate the demonstrations
(cached under ``--data``), train one policy per stage (``riemann.fit`` in a subprocess, so
each stage's peak memory is its own), ship the best checkpoint to
``results/checkpoints/<task>/<stage>.ckpt``, evaluate it in physics on the five settings
(:func:`riemann.rollout.evaluate_in_physics`, figures in ``results/figures/<task>/``), and
write ``results/tables/table{1_success,2_geodesic,3_cost}.{md,csv}`` from every task
evaluated so far, beside the paper's numbers.

``--user-mesh FILE`` evaluates the task's stages (shipped, or trained as above) with the
mesh as the target object instead, on the preset's settings and seeds, under
``results/user_mesh/<file name>/``; the tables stay as they are.

``--policy pointnet2`` does the same for the non-equivariant baseline with the recipes of
the preset's ``baselines`` section, on the same demos and test seeds; its checkpoints,
evaluations and figures go under ``results/baselines/pointnet2/``, and its rows join the
same tables (beside the paper's PerAct row).

Resumable: a stage whose checkpoint is shipped is not trained again, an interrupted
training resumes from its ``last.ckpt``, and the evaluation skips the episodes it has
finished. ``--retrain`` trains every stage afresh, ``--retrain place`` that stage alone
(its old run is removed first: a finished run left there would be "resumed" as it is).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import torch
import yaml

from riemann import paper
from riemann.files import atomic_write, write_json, write_text
from riemann.policy import POLICIES
from riemann.policy.config import CONF_DIR, resolve_config_path
from riemann.policy.settings import CHECKPOINT_KEY as SETTINGS_KEY
from riemann.policy.settings import PredictionSettings
from riemann.policy.templates import write_checkpoint_entries
from riemann.runs import fit_in_subprocess
from riemann.sim import SETTINGS, STAGES, TASKS, TEST_SEED_START
from riemann.tables import markdown_table, write_csv

RESULTS = Path("results")
POLICY = "riemann"  # the policy of the preset's ``stages``; ``baselines`` name the others
# A second row of RiEMann's: its shipped stages read once and unrefined, the paper's method
# as the paper describes it (the first row is the shipped configuration the presets say).
NETWORK_ALONE = "riemann-network"
NETWORK_ALONE_SETTINGS = PredictionSettings(turns=1, refine=False, in_hand=False, modes=1)
# The recipes of conf/recipe/ by the kind of stage a preset names, applied in order: the
# grasp of an object, and what a place onto a receiver or a turn changes in it.
RECIPE_KINDS = {"grasp": ("grasp",), "place": ("grasp", "place"), "turn": ("grasp", "turn")}


@dataclass(frozen=True)
class TaskPreset:
    """``conf/tasks/<task>.yaml``: the recipes (``riemann.fit`` configs, applied in order)
    of each stage for one policy, the demonstrations and the evaluation."""

    task: str
    recipes: dict[str, tuple[Path, ...]]
    demo_setting: str = "T"
    demo_episodes: int = 10
    settings: tuple[str, ...] = SETTINGS
    episodes: int = 20
    seed: int = TEST_SEED_START
    # How each stage's first prediction is made (PredictionSettings), written into its
    # shipped checkpoint; a baseline's is the paper's single reading, unrefined.
    turns: int = 1  # of the scene, averaged
    refine: tuple[str, ...] | None = None  # stages refined by registration; None: every one
    in_hand: bool = True  # a refined place moved by how the object sits in the hand
    modes: tuple[tuple[str, int], ...] = ()  # phi's modes read per stage; others 1

    policy: str = POLICY

    @classmethod
    def load(cls, task: str, policy: str = POLICY) -> TaskPreset:
        """The preset of ``task`` for ``policy``: RiEMann's ``stages`` or a baseline's."""
        path = CONF_DIR / "tasks" / f"{task}.yaml"
        data = yaml.safe_load(path.read_text())
        if data.get("task") != task:
            raise ValueError(f"{path}: task must be {task!r}, got {data.get('task')!r}")
        baselines = data.get("baselines") or {}
        if policy != POLICY and policy not in baselines:
            raise ValueError(
                f"{path}: no recipes for policy {policy!r}; it has {[POLICY, *baselines]}"
            )
        key = "stages" if policy == POLICY else f"baselines.{policy}"
        stages = (data.get("stages") if policy == POLICY else baselines[policy]) or {}
        if set(stages) != set(STAGES[task]):
            raise ValueError(f"{path}: {key} must be {list(STAGES[task])}, got {list(stages)}")
        demos, evaluation = data.get("demos", {}), data.get("evaluation", {})
        if policy != POLICY:
            evaluation = {**evaluation, "turns": 1, "refine": [], "modes": {}}
        modes = evaluation.get("modes") or {}
        if not isinstance(modes, dict) or not set(modes) <= set(STAGES[task]):
            raise ValueError(f"{path}: evaluation.modes must map stages of {task} to counts")
        return cls(
            task=task,
            recipes={s: _recipe_paths(stages[s]) for s in STAGES[task]},
            policy=policy,
            demo_setting=demos.get("setting", "T"),
            demo_episodes=int(demos.get("episodes", 10)),
            settings=tuple(evaluation.get("settings", SETTINGS)),
            episodes=int(evaluation.get("episodes", 20)),
            seed=int(evaluation.get("seed", TEST_SEED_START)),
            turns=int(evaluation.get("turns", 1)),
            refine=None if "refine" not in evaluation else tuple(evaluation["refine"] or ()),
            in_hand=bool(evaluation.get("in_hand", True)),
            modes=tuple(sorted((s, int(k)) for s, k in modes.items())),
        )

    def prediction(self, stage: str) -> PredictionSettings:
        """How ``stage``'s predictions are made in this preset's table row."""
        refine = self.refine is None or stage in self.refine
        return PredictionSettings(self.turns, refine, self.in_hand, dict(self.modes).get(stage, 1))

    def fit_args(self, stage: str, data: Path) -> list[str]:
        """The ``riemann.fit`` arguments that train ``stage`` on this preset's demos."""
        return [
            *(arg for recipe in self.recipes[stage] for arg in ("--config", str(recipe))),
            f"--data.root={data}",
            f"--data.task={self.task}",
            f"--data.stage={stage}",
            f"--data.setting={self.demo_setting}",
            f"--data.episodes={self.demo_episodes}",
            "--data.synthetic_episodes=0",
        ]


def _recipe_paths(entry: str | list[str]) -> tuple[Path, ...]:
    """A stage's kind of recipe (:data:`RECIPE_KINDS`), its recipe file, or its list of
    files applied in order, as resolved paths."""
    if isinstance(entry, str) and entry in RECIPE_KINDS:
        return tuple(CONF_DIR / "recipe" / f"{name}.yaml" for name in RECIPE_KINDS[entry])
    return tuple(resolve_config_path(p) for p in ([entry] if isinstance(entry, str) else entry))


def policy_results(results: Path, policy: str) -> Path:
    """Where a policy's checkpoints, evaluations and figures go: ``results/`` for RiEMann,
    ``results/network_alone/`` for its networks alone (no checkpoints of their own),
    ``results/baselines/<policy>/`` for a baseline."""
    if policy == POLICY:
        return results
    return results / "network_alone" if policy == NETWORK_ALONE else results / "baselines" / policy


def _checkpoint_results(results: Path, policy: str) -> Path:
    """Where the checkpoints of a row's policy lie (the network-alone row's are RiEMann's)."""
    return policy_results(results, POLICY if policy == NETWORK_ALONE else policy)


def shipped_checkpoint(task: str, stage: str, results: Path = RESULTS) -> Path:
    return results / "checkpoints" / task / f"{stage}.ckpt"


# What only resuming needs: the weight average's own copy of the last step's weights too.
TRAINING_STATE = (
    "optimizer_states",
    "lr_schedulers",
    "loops",
    "callbacks",
    "current_model_state",
    "averaging_state",
)


def ship(checkpoint: Path, target: Path) -> None:
    """Write ``checkpoint`` to ``target`` without what only resuming needs (the optimizer's
    moments are twice the weights): it loads and acts as the training checkpoint does."""
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    with atomic_write(target, binary=True) as f:
        torch.save({k: v for k, v in ckpt.items() if k not in TRAINING_STATE}, f)


def record_settings(checkpoint: Path, settings: PredictionSettings) -> None:
    """Write ``settings`` into a shipped checkpoint (atomically; untouched where it records
    them already), so that its predictions without options are its table row's."""
    recorded = torch.load(checkpoint, map_location="cpu", weights_only=True).get(SETTINGS_KEY)
    if recorded != settings.state():
        write_checkpoint_entries(checkpoint, {SETTINGS_KEY: settings.state()})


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
    ship(run.checkpoint, target)
    record = {
        "task": preset.task,
        "stage": stage,
        "policy": preset.policy,
        "recipe": " ".join(str(p) for p in preset.recipes[stage]),
        "source": str(run.checkpoint),
        "train_s": run.train_s,
        "peak_rss_gb": run.peak_rss_gb,
        "resumed": run.resumed,
        "whole_training_timed": run.whole_training_timed,
        "fit_args": list(fit_args),
    }
    write_json(record_path, record)
    return record


def retrain_stages(preset: TaskPreset, names: Iterable[str] | None) -> set[str]:
    """The stages ``--retrain`` names (None: no flag; empty: every stage), checked against
    the task's, so that a typo fails before any training."""
    if names is None:
        return set()
    names = set(names) or set(preset.recipes)
    unknown = names - set(preset.recipes)
    if unknown:
        raise ValueError(
            f"--retrain: {preset.task} has no stage {', '.join(sorted(unknown))}; "
            f"expected one of {', '.join(preset.recipes)}"
        )
    return names


def reproduce_task(
    preset: TaskPreset,
    data: Path,
    work: Path,
    results: Path,
    retrain: Iterable[str] | None = None,
    episodes: int | None = None,
    fit_args: tuple[str, ...] = (),
) -> dict:
    """Demos, training of every stage, evaluation in physics: one task's rows. The stages
    ``retrain`` names (:func:`retrain_stages`) are trained afresh even if shipped."""
    retrain = retrain_stages(preset, retrain)
    training = {
        s: train_stage(preset, s, data, work, results, s in retrain, fit_args)
        for s in preset.recipes
    }
    checkpoints = {s: shipped_checkpoint(preset.task, s, results) for s in preset.recipes}
    for stage, path in checkpoints.items():
        record_settings(path, preset.prediction(stage))
    report = _evaluate(preset, checkpoints, results, episodes)  # as each checkpoint records
    report["training"] = training
    if preset.policy == POLICY:
        evaluate_network_alone(preset, checkpoints, report, results, episodes)
    return report


def evaluate_network_alone(
    preset: TaskPreset,
    checkpoints: dict[str, Path],
    shipped: dict,
    results: Path,
    episodes: int | None = None,
) -> dict:
    """RiEMann's second row: the shipped stages read once, unrefined, on the same episodes.
    Where the shipped configuration is that already (the faucet's), its report is the row."""
    out = policy_results(results, NETWORK_ALONE)
    settings = {s: preset.prediction(s) for s in checkpoints}
    if all(not p.refine and p.turns == 1 and p.modes == 1 for p in settings.values()):
        write_json(out / "eval" / preset.task / "evaluation.json", shipped)
        return shipped
    a = NETWORK_ALONE_SETTINGS
    return _evaluate(
        preset,
        checkpoints,
        out,
        episodes,
        turns=a.turns,
        refine=(),
        in_hand=a.in_hand,
        modes=a.modes,
    )


def _evaluate(
    preset: TaskPreset, checkpoints: dict[str, Path], root: Path, episodes: int | None, **options
) -> dict:
    """The preset's physics evaluation of ``checkpoints``, its report and figures under
    ``root``; ``options`` go to :func:`riemann.rollout.evaluate_in_physics` (settings that
    override the checkpoints', the scene's ``env_options``)."""
    from riemann.rollout import evaluate_in_physics

    return evaluate_in_physics(
        preset.task,
        checkpoints,
        preset.settings,
        episodes or preset.episodes,
        preset.seed,
        out=root / "eval" / preset.task,
        figures=root / "figures" / preset.task,
        **options,
    )


def evaluate_user_mesh(
    preset: TaskPreset, mesh: Path, results: Path, episodes: int | None = None
) -> dict:
    """The preset's evaluation of its shipped stages (in the policy's ``results``) with
    ``mesh`` as the target object, under ``results/user_mesh/<mesh name>/``, each stage as
    its checkpoint records."""
    checkpoints = {s: shipped_checkpoint(preset.task, s, results) for s in preset.recipes}
    root = results / "user_mesh" / mesh.stem
    return _evaluate(preset, checkpoints, root, episodes, env_options={"user_mesh": str(mesh)})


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


def table_rows(reports: dict[tuple[str, str], dict], results: Path) -> dict[str, tuple[list, list]]:
    """Tables 1-3 as (header, rows), each policy's row beside the paper's row it is
    compared with (:data:`riemann.paper.COMPARED_ROW`)."""
    t1 = [
        "task",
        "policy (paper row)",
        *(f"{s} {who}" for s in SETTINGS for who in ("ours [95 %]", "paper")),
    ]
    t2 = [
        "task",
        "policy (paper row)",
        "stage",
        *(f"{s} {who}" for s in SETTINGS for who in ("ours mean (median)", "paper")),
    ]
    t3 = [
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
    t1b = ["task", "policy", "stage", *SETTINGS]
    rows1, rows1b, rows2, rows3 = [], [], [], []
    for (policy, task), rep in sorted(
        reports.items(),
        key=lambda kv: (kv[0][1], kv[0][0] not in (POLICY, NETWORK_ALONE), kv[0][0]),
    ):
        row_name, paper_success, paper_geodesic = paper.COMPARED_ROW.get(policy, ("-", {}, {}))
        who = f"{policy} ({row_name})"
        cells = []
        for s in SETTINGS:
            r = rep["settings"].get(s)
            ours = (
                "-"
                if r is None
                else (f"{r['success_rate']:.2f} [{r['wilson95'][0]:.2f}, {r['wilson95'][1]:.2f}]")
            )
            cells += [ours, _paper_cell(paper_success, task, s, "{:.2f}")]
        rows1.append([task, who, *cells])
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
            rows2.append([task, who, stage, *cells])
            rows1b.append(
                [
                    task,
                    policy,
                    stage,
                    *(_stage_success(rep["settings"].get(s), stage) for s in SETTINGS),
                ]
            )
            shipped = shipped_checkpoint(task, stage, _checkpoint_results(results, policy))
            record = shipped.with_suffix(".json")
            train = json.loads(record.read_text()) if record.exists() else {}
            predict = [
                r["stages"][stage]["predict_s"]["median"]
                for r in rep["settings"].values()
                if r["stages"][stage]["predict_s"]["n"]
            ]
            rows3.append(
                [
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
            )
    return {
        "table1_success": (t1, rows1),
        "table1b_stage_success": (t1b, rows1b),
        "table2_geodesic": (t2, rows2),
        "table3_cost": (t3, rows3),
    }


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
    (written before :class:`riemann.callbacks.TrainingClock`) timed only its own part, and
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.reproduce", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--task", required=True, choices=[*TASKS, "all"])
    ap.add_argument(
        "--policy",
        default=POLICY,
        choices=sorted(POLICIES),
        help="riemann, or a baseline with recipes in the task presets (pointnet2)",
    )
    ap.add_argument("--data", type=Path, default=Path("data"), help="demonstration root")
    ap.add_argument(
        "--work",
        type=Path,
        default=Path("outputs/reproduce"),
        help="training runs (logs, every checkpoint)",
    )
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--episodes", type=int, help="test episodes per setting (preset: 20)")
    ap.add_argument(
        "--retrain",
        nargs="*",
        metavar="STAGE",
        help="train afresh even if shipped: the stages named, or every stage if none is",
    )
    ap.add_argument(
        "--tables-only", action="store_true", help="rewrite results/tables/ from results/eval/"
    )
    ap.add_argument(
        "--user-mesh",
        type=Path,
        metavar="FILE",
        help="evaluate with this mesh as the target object (metres, the task's object frame: "
        "riemann.assets), under results/user_mesh/; the tables stay",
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
    presets = [] if args.tables_only else [TaskPreset.load(t, args.policy) for t in tasks]
    for preset in presets:  # every task's stages checked before any work
        try:
            retrain_stages(preset, args.retrain)
        except ValueError as e:
            ap.error(str(e))
    if args.user_mesh is not None and not args.user_mesh.is_file():
        ap.error(f"--user-mesh: {args.user_mesh}: no such file")
    results = policy_results(args.results, args.policy)
    work = args.work if args.policy == POLICY else args.work / "baselines" / args.policy
    if args.user_mesh is not None:
        from riemann.rollout import report_rows

        for preset in presets:
            retrain = retrain_stages(preset, args.retrain)
            for stage in preset.recipes:  # shipped, or trained now
                fit = tuple(args.fit_arg)
                train_stage(preset, stage, args.data, work, results, stage in retrain, fit)
            try:
                report = evaluate_user_mesh(preset, args.user_mesh, results, args.episodes)
            except ValueError as e:  # the expert cannot use the mesh (MeshFileError)
                ap.error(str(e))
            print(markdown_table(*report_rows(report)))
        return 0
    for preset in presets:
        t0 = time.perf_counter()
        reproduce_task(
            preset,
            args.data,
            work,
            results,
            args.retrain,
            args.episodes,
            tuple(args.fit_arg),
        )
        print(f"{preset.task}: {(time.perf_counter() - t0) / 60:.1f} min in this run")
    for path in write_tables(args.results):
        print(path.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
