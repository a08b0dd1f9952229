"""The ``riemann`` entry point: its help, each command's own help, and unknown commands."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from riemann import cli

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = Path(sys.executable).with_name("riemann")


def riemann(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "riemann.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_help_lists_every_command_and_imports_none_of_them():
    probe = (
        "import sys; from riemann import cli; cli.main(['--help']); "
        "print(sorted({'torch', 'lightning', 'sapien', 'riemann.fit'} & set(sys.modules)))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert proc.stdout.startswith("usage: riemann COMMAND")
    for name, command in cli.COMMANDS.items():
        assert re.search(rf"^  {re.escape(name)} +{re.escape(command.summary)}$", proc.stdout, re.M)
    assert proc.stdout.strip().splitlines()[-1] == "[]"  # no heavy module imported


def test_help_through_python_m_riemann_cli():
    proc = riemann("--help")
    assert proc.returncode == 0
    assert all(name in proc.stdout for name in cli.COMMANDS)


def test_unknown_command_exits_2_and_names_it():
    proc = riemann("evalute", "--task", "mug_on_rack")
    assert proc.returncode == 2
    assert "unknown command 'evalute'" in proc.stderr
    assert "did you mean 'evaluate'" in proc.stderr
    assert proc.stdout == ""


def test_no_command_exits_2_with_the_usage():
    proc = riemann()
    assert proc.returncode == 2
    assert proc.stderr.startswith("usage: riemann COMMAND")


@pytest.mark.skipif(not SCRIPT.exists(), reason="the package is not installed: pip install -e .")
def test_installed_script_runs_a_command():
    proc = subprocess.run(
        [str(SCRIPT), "register", "--help"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: riemann register")


@pytest.mark.parametrize("name", list(cli.COMMANDS))
def test_every_command_shows_its_own_help_under_its_name(name, capsys):
    argv, init = sys.argv, argparse.ArgumentParser.__init__
    with pytest.raises(SystemExit) as stop:
        cli.main([name, "--help"])
    assert stop.value.code in (0, None)
    out = capsys.readouterr().out
    usage = "usage: riemann [options] fit" if name == "fit" else f"usage: riemann {name} "
    assert out.startswith(usage), out[:200]
    assert "python -m riemann" not in out.splitlines()[0]
    # the renaming lasts for the call only, and the command line stays as it was
    assert sys.argv is argv and argparse.ArgumentParser.__init__ is init


def test_a_command_returns_its_exit_status(monkeypatch):
    """A front's ``main`` that returns an int is the exit status; one that returns data, 0."""
    import types

    fake = types.ModuleType("riemann_fake_front")
    fake.main = lambda argv: {"fine": argv} if argv else 3
    monkeypatch.setitem(sys.modules, "riemann_fake_front", fake)
    monkeypatch.setitem(cli.COMMANDS, "fake", cli.Command("riemann_fake_front", "a stand-in"))
    assert cli.main(["fake"]) == 3
    assert cli.main(["fake", "--x"]) == 0


def test_a_command_sees_the_real_command_line(monkeypatch):
    """Lightning's DDP launcher starts the other ranks by running ``sys.argv`` again."""
    import types

    seen = []
    fake = types.ModuleType("riemann_fake_front")
    fake.main = lambda argv: seen.append(list(sys.argv))
    monkeypatch.setitem(sys.modules, "riemann_fake_front", fake)
    monkeypatch.setitem(cli.COMMANDS, "fake", cli.Command("riemann_fake_front", "a stand-in"))
    monkeypatch.setattr(sys, "argv", ["/venv/bin/riemann", "fake", "--trainer.devices", "2"])
    assert cli.main() == 0
    assert seen == [["/venv/bin/riemann", "fake", "--trainer.devices", "2"]]


def fronts() -> set[str]:
    """Every module of the package that runs under ``python -m``."""
    found = set()
    for path in (ROOT / "riemann").rglob("*.py"):
        text = path.read_text()
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if path.name == "__main__.py":
            found.add(name.removesuffix(".__main__"))
        elif re.search(r"^if __name__ == .__main__.:", text, re.M):
            found.add(name)
    return found - {"riemann", "riemann.cli"}


def test_every_front_is_a_command():
    assert fronts() == {c.module for c in cli.COMMANDS.values()}
