"""The README is a guide that stays true: short paragraphs, commands its parsers accept,
paths that exist, and results that are ``results/tables/``'s.

Its numbers are quoted from the tables that ``riemann reproduce --task all`` writes; when the
tables are made again, the results section is updated by hand, and this test says which
cell differs."""

from __future__ import annotations

import contextlib
import csv
import io
import re
import runpy
import shlex
import sys
from functools import cache
from pathlib import Path

import pytest

from riemann import cli

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
TABLES = ROOT / "results" / "tables"
SETTINGS = ("T", "NI", "NP", "DO", "ALL")
NARRATION = re.compile(
    r"\bsession\b|\bthrowaway\b|\b20\d\d-\d\d-\d\d\b"  # sessions, probes, dates
    r"|\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"  # commit hashes
)


def text() -> str:
    return README.read_text()


def prose(markdown: str) -> list[list[str]]:
    """The paragraphs outside fenced blocks, each as its lines."""
    paragraphs, current, fenced = [], [], False
    for line in markdown.splitlines():
        if line.startswith("```"):
            fenced = not fenced
            line = ""
        if fenced or not line.strip():
            if current:
                paragraphs.append(current)
            current = []
        else:
            current.append(line)
    return paragraphs + ([current] if current else [])


def commands(markdown: str) -> list[str]:
    """The commands of the fenced ``bash`` blocks, continuation lines joined, comments cut."""
    out = []
    for block in re.findall(r"^```bash\n(.*?)^```", markdown, re.S | re.M):
        for command in block.replace("\\\n", " ").splitlines():
            command = command.split("  #")[0].strip()
            if command:
                out.extend(part.strip() for part in command.split("&&"))
    return out


def test_readme_is_short_and_its_paragraphs_too():
    lines = text().splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines (at most 300)"
    longest = max(prose(text()), key=len)
    assert len(longest) <= 15, f"a paragraph of {len(longest)} lines: {longest[0]!r}"


@pytest.mark.parametrize("doc", ["README.md", "docs/findings.md", "docs/registration.md"])
def test_docs_hold_no_narration(doc):
    found = NARRATION.findall((ROOT / doc).read_text())
    assert not found, f"{doc} narrates (dates, commit hashes, sessions): {found}"


def test_ci_runs_the_readmes_test_command():
    test_command = "bash scripts/setup.sh && .venv/bin/python -m pytest"
    assert test_command in text()
    assert test_command in (ROOT / ".ci" / "run").read_text()


def test_paths_the_readme_names_exist():
    tops = "docs|conf|results|riemann|sweeps|scripts|tests|notebooks|\\.ci"
    named = re.findall(rf"`((?:{tops})/[\w./-]*|[A-Z]+\.md)`", text())
    missing = [p for p in named if not (ROOT / p).exists()]
    assert named and not missing, missing


@cache
def help_of(argv: tuple[str, ...]) -> str:
    """What ``--help`` prints for ``argv`` (a ``riemann`` command or a sweep script)."""
    out = io.StringIO()
    saved = sys.argv
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        if argv[0] == "riemann":
            cli.main([argv[1], "--help"])
        else:
            sys.argv = [argv[0], "--help"]
            try:
                runpy.run_path(str(ROOT / argv[0]), run_name="__main__")
            finally:
                sys.argv = saved
    return out.getvalue()


def options(words: list[str]) -> list[str]:
    return [w.split("=")[0] for w in words if w.startswith("--")]


def test_every_readme_command_is_accepted_by_its_parser():
    checked = 0
    for command in commands(text()):
        words = shlex.split(command)
        program = words[0].removeprefix(".venv/bin/")
        if program == "riemann":
            assert words[1] in cli.COMMANDS, f"unknown command in README: {command}"
            usage = help_of(("riemann", words[1]))
            rest = words[2:]
        elif program == "python" and words[1] == "-m" and words[2].startswith("riemann"):
            name = next(n for n, c in cli.COMMANDS.items() if c.module == words[2])
            usage = help_of(("riemann", name))
            rest = words[3:]
        elif program == "python" and words[1].startswith("sweeps/"):
            usage = help_of((words[1],))
            rest = words[2:]
        elif program == "python" and words[1:3] == ["-m", "pytest"] or program == "bash":
            assert (ROOT / words[-1]).exists() or words[-1] == "pytest", command
            continue
        else:
            raise AssertionError(f"README command of no known program: {command}")
        unknown = [o for o in options(rest) if not re.search(rf"{re.escape(o)}\b", usage)]
        assert not unknown, f"{command}: {unknown} not in its --help"
        checked += 1
    assert checked >= 10


def readme_tables() -> dict[str, list[list[str]]]:
    """The results section's tables, by task: rows of cells, the header row first."""
    section = text().split("## Results at a glance")[1].split("\n## ")[0]
    tables = {}
    for task, body in re.findall(r"^\*\*(\w+)\*\*.*?\n\n((?:\|.*\n)+)", section, re.M):
        rows = [
            [c.strip() for c in line.strip().strip("|").split("|")] for line in body.splitlines()
        ]
        tables[task] = [rows[0], *rows[2:]]
    return tables


def rows_of(name: str) -> list[dict[str, str]]:
    with open(TABLES / f"{name}.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_readme_results_are_the_tables():
    table1, table2 = rows_of("table1_success"), rows_of("table2_geodesic")
    tables = readme_tables()
    assert sorted(tables) == sorted({r["task"] for r in table1})

    def row(table, task, policy):
        return next(r for r in table if r["task"] == task and r["policy (paper row)"] == policy)

    for task, (header, *rows) in tables.items():
        assert header[:7] == [
            "setting",
            "RiEMann, ours [95 %]",
            "network alone",
            "paper",
            "PointNet++, ours",
            "PerAct, paper",
            "D_geo, ours",
        ]
        ours, alone = (
            row(table1, task, "riemann (RiEMann)"),
            row(table1, task, "riemann-network (RiEMann)"),
        )
        base, first = (
            row(table1, task, "pointnet2 (PerAct)"),
            row(table2, task, "riemann (RiEMann)"),
        )
        assert [r[0] for r in rows] == list(SETTINGS)
        for s, row_ in zip(SETTINGS, rows, strict=True):
            want = [
                ours[f"{s} ours [95 %]"],
                alone[f"{s} ours [95 %]"].split(" [")[0],
                ours[f"{s} paper"],
                base[f"{s} ours [95 %]"].split(" [")[0],
                base[f"{s} paper"],
                first[f"{s} ours mean (median)"],
                first[f"{s} paper"],
            ]
            assert row_[1:] == want, (
                f"README's {task} row {s} is {row_[1:]}, results/tables/ has {want}: "
                "update the README's 'Results at a glance' from the tables"
            )
