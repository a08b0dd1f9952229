"""``python -m riemann.reproduce --task mug_on_rack`` (or ``--task all``): paper Tables 1-3.

For each task, as its preset ``conf/tasks/<task>.yaml`` says: simulate the demonstrations
(cached under ``--data``), train one policy per stage (``riemann.fit`` in a subprocess, so
each stage's peak memory is its own), ship the best checkpoint to
``results/checkpoints/<task>/<stage>.ckpt``, evaluate it in physics on the five settings
(:func:`riemann.evaluation.physics.evaluate_in_physics`, figures in
``results/figures/<task>/``), and write
``results/tables/table{1_success,2_geodesic,3_cost}.{md,csv}`` from every task evaluated so
far, beside the paper's numbers.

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
import sys
import time
from pathlib import Path

from riemann.experiments.paper_tables import write_tables
from riemann.experiments.presets import POLICY, RESULTS, TaskPreset, policy_results
from riemann.experiments.reproduction import reproduce_task, retrain_stages
from riemann.policy import POLICIES
from riemann.sim import TASKS
from riemann.tables import markdown_table


def parser() -> argparse.ArgumentParser:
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
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = parser()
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
    common = (args.data, work, results, args.retrain, args.episodes, tuple(args.fit_arg))
    if args.user_mesh is not None:
        from riemann.evaluation.reports import report_rows

        for preset in presets:
            try:
                report = reproduce_task(preset, *common, user_mesh=args.user_mesh)
            except ValueError as e:  # the expert cannot use the mesh (MeshFileError)
                ap.error(str(e))
            print(markdown_table(*report_rows(report)))
        return 0
    for preset in presets:
        t0 = time.perf_counter()
        reproduce_task(preset, *common)
        print(f"{preset.task}: {(time.perf_counter() - t0) / 60:.1f} min in this run")
    for path in write_tables(args.results):
        print(path.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
