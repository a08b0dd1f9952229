"""Trained policies evaluated in physics: test episodes of every setting with the networks
acting in their stages (:mod:`riemann.evaluation.networks`), logged as they finish so a
rerun resumes (:mod:`riemann.evaluation.episodes`), and reported as paper Tables 1-3 do
(:mod:`riemann.evaluation.reports`).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from pathlib import Path

from tqdm import tqdm

from riemann.evaluation.episodes import (
    EpisodeRunner,
    episode_seeds,
    evaluation_fingerprint,
    load_done,
    prune_log,
)
from riemann.evaluation.networks import (
    check_test_seeds,
    corrects_hold,
    load_stage_networks,
    stage_settings,
)
from riemann.evaluation.reports import aggregate, write_report
from riemann.sim import SETTINGS, STAGES, TEST_SEED_START


def evaluate_in_physics(
    task: str,
    checkpoints: dict[str, str | Path],
    settings: Iterable[str] = SETTINGS,
    episodes: int = 20,
    seed: int = TEST_SEED_START,
    out: str | Path | None = None,
    n_points: int = 8192,
    figures: str | Path | None = None,
    env_options: dict | None = None,
    turns: int | None = None,
    refine: Collection[str] | None = None,
    in_hand: bool | None = None,
    modes: int | None = None,
) -> dict:
    """Run ``episodes`` test episodes (seeds ``seed ..``) of every setting with the networks
    acting in their stages and the expert in the others; returns the report.

    With ``out``, finished episodes go to ``out/episodes.jsonl`` (a rerun skips them) and
    the report to ``out/evaluation.{json,csv,md}``. With ``figures``, the first episode of
    each setting is drawn (``figures/<task>_<setting>.png``). ``env_options`` go to
    :func:`riemann.sim.make` (e.g. ``{"instance": "flat"}``, a paper Table 6 mug).
    Each stage's first prediction is made as its checkpoint records, ``turns``, the stages
    to ``refine``, ``in_hand`` and ``modes`` given overriding it
    (:func:`~riemann.evaluation.networks.stage_settings`).
    """
    settings = list(settings)
    for s in settings:
        if s not in SETTINGS:
            raise ValueError(f"unknown setting {s!r}; expected some of {', '.join(SETTINGS)}")
    if not checkpoints:
        raise ValueError(f"no checkpoint given; give STAGE=CKPT for some of {STAGES[task]}")
    networks = load_stage_networks(task, checkpoints)
    seeds = range(seed, seed + episodes)
    check_test_seeds(seeds, networks)
    env_options = dict(env_options or {})
    unknown = set(refine or ()) - set(STAGES[task])
    if unknown:
        raise ValueError(f"refine: {task} has no stage {sorted(unknown)[0]!r}")
    policies = {stage: net.policy for stage, net in networks.items()}
    # each stage's settings (a bad turn count fails here, before any episode runs)
    made = {s: stage_settings(n, s, turns, refine, in_hand, modes) for s, n in policies.items()}
    refined = sorted(s for s in policies if made[s].refine and policies[s].template is not None)
    refined += [f"{s}:held" for s in refined if corrects_hold(policies[s], made[s])]
    stage_turns = {s: v.turns for s, v in made.items()}
    stage_modes = {s: v.modes for s, v in made.items() if v.modes > 1}
    fingerprint = evaluation_fingerprint(
        task, networks, n_points, env_options, stage_turns, refined, stage_modes
    )
    log = None if out is None else Path(out) / "episodes.jsonl"
    records = {}
    if log is not None:
        records, n_lines = load_done(log, fingerprint)
        prune_log(log, records, n_lines)

    run = EpisodeRunner(
        task,
        policies,
        dict(turns=turns, refine=refine, in_hand=in_hand, modes=modes),
        dict(n_points=n_points, **env_options),
        fingerprint,
        log,
        None if figures is None else Path(figures),
        seed,
    )
    used = {s: [] for s in settings}
    with tqdm(total=len(settings) * episodes, desc=f"evaluate {task}", unit="episode") as bar:
        for setting in settings:
            for k in episode_seeds(setting, seeds, records, run):
                used[setting].append(k)
                bar.update()
    chosen = [records[(s, k)] for s in settings for k in used[s]]
    report = aggregate(task, networks, settings, chosen)
    report["replaced"] = {  # the seeds of the range with no feasible layout
        s: sorted(k for k in seeds if "infeasible" in records[(s, k)])
        for s in settings
        if any("infeasible" in records[(s, k)] for k in seeds)
    }
    report.update(
        episodes_per_setting=episodes,
        first_seed=seed,
        n_points=n_points,
        env_options=env_options,
        turns=stage_turns,
        modes=stage_modes,
        refined=refined,
        wall_s=sum(e["wall_s"] for e in chosen),
    )
    if out is not None:
        write_report(report, Path(out))
    return report
