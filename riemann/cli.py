"""``riemann COMMAND ...``: one entry point for the project's command-line fronts.

The project's modules with a command line of their own (``python -m riemann.fit``,
``python -m riemann.bench.rigid``, ...) sit at three depths of the package; a user should not
need to know where each one lives. Each command here is that module's own ``main(argv)`` and
parser, run unchanged, so ``python -m riemann.X`` keeps working and there is one parser per
command to maintain. The table below is the only place that lists them. A command's module
is imported only when the command runs: ``riemann --help`` must not pay for torch,
Lightning or SAPIEN.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import importlib
import sys
import textwrap
import warnings
from collections.abc import Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """A module's command line: ``python -m <module>`` runs ``<entry>.main(argv)``."""

    module: str
    summary: str  # one line for ``riemann --help``, from the module's docstring
    entry: str = ""  # the module holding ``main`` where it is not ``module`` itself

    @property
    def main_module(self) -> str:
        return self.entry or self.module


COMMANDS: dict[str, Command] = {
    "fit": Command("riemann.fit", "train a policy (LightningCLI; no arguments: the mug pick)"),
    "demos": Command("riemann.demos", "generate simulated demonstrations with the expert"),
    "evaluate": Command(
        "riemann.evaluate", "a trained policy in physics, or on demonstration files"
    ),
    "reproduce": Command(
        "riemann.reproduce", "the paper's Tables 1-3: demos, one policy per stage, physics"
    ),
    "predict": Command("riemann.predict", "one pose from a checkpoint and a scene cloud"),
    "serve": Command("riemann.serve", "poses over HTTP for a robot process"),
    "ingest": Command("riemann.ingest", "a user's recordings (or the authors' demos) as demos"),
    "follow": Command("riemann.follow", "follow a moving object in the simulator"),
    "register": Command(
        "riemann.policy.templates",
        "write the registration template of a checkpoint's demos into it",
    ),
    "oracle": Command("riemann.sim.oracle", "the scripted expert's actions executed in physics"),
    "bench": Command(
        "riemann.bench",
        "where inference and training time goes, per backbone",
        entry="riemann.bench.cli",
    ),
    "bench-rigid": Command(
        "riemann.bench.rigid", "equivariance on the simulator's scenes turned as a whole"
    ),
    "bench-server": Command("riemann.bench.server", "the predict server under load"),
    "bench-parity": Command("riemann.bench.parity", "can so2 learn what tp learns"),
    "sim-timing": Command("riemann.sim.timing", "the simulator's observation and step times"),
}


def usage() -> str:
    """The help of ``riemann`` itself: every command and its one line."""
    width = max(map(len, COMMANDS))
    lines = [
        "usage: riemann COMMAND [ARGS ...]",
        "",
        "RiEMann: SE(3)-equivariant robot manipulation from scene point clouds.",
        "Each command is a module's own command line: `riemann COMMAND --help` shows its",
        "options.",
        "",
        "commands:",
    ]
    for name, command in COMMANDS.items():
        lines.append(f"  {name:<{width}}  {command.summary}")
    # the modules not named riemann.COMMAND, each kept on one line with its command
    other = [f"{n}\xa0({c.module})" for n, c in COMMANDS.items() if c.module != f"riemann.{n}"]
    modules = f"`python -m riemann.COMMAND` runs the same, except {', '.join(other)}."
    return (
        "\n".join([*lines, "", *textwrap.wrap(modules, 88, break_on_hyphens=False)]).replace(
            "\xa0", " "
        )
        + "\n"
    )


@contextlib.contextmanager
def named(prog: str, module: str) -> Iterator[None]:
    """Run a module's parser under the name ``prog`` instead of ``python -m <module>``.

    The fronts name themselves (``prog="python -m riemann.evaluate"``), or take
    ``sys.argv[0]`` where they give no name; for the time of the call, both say ``prog``.
    ``sys.argv`` itself stays the real command line: Lightning's DDP launcher starts the
    other ranks by running it again.
    """
    own = f"python -m {module}"
    init = argparse.ArgumentParser.__init__

    def renamed(self: argparse.ArgumentParser, *args: object, **kwargs: object) -> None:
        if not args and kwargs.get("prog") in (None, own):
            kwargs["prog"] = prog
        init(self, *args, **kwargs)  # type: ignore[arg-type]

    argparse.ArgumentParser.__init__ = renamed  # type: ignore[method-assign]
    try:
        with warnings.catch_warnings():
            # riemann.fit passes its argv explicitly, as every front here is given it
            warnings.filterwarnings("ignore", message="LightningCLI's args parameter")
            yield
    finally:
        argparse.ArgumentParser.__init__ = init  # type: ignore[method-assign]


def run(name: str, argv: list[str]) -> int:
    """Run command ``name`` with ``argv``; its exit status (0 where ``main`` returns data)."""
    command = COMMANDS[name]
    main = importlib.import_module(command.main_module).main
    # riemann.fit's LightningCLI adds its own "fit" subcommand after the program's name.
    prog = "riemann" if name == "fit" else f"riemann {name}"
    with named(prog, command.module):
        result = main(argv)
    return result if isinstance(result, int) and not isinstance(result, bool) else 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), end="", file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        close = difflib.get_close_matches(name, COMMANDS, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        print(
            f"riemann: unknown command '{name}'{hint}; choose from {', '.join(COMMANDS)}\n"
            "`riemann --help` lists them.",
            file=sys.stderr,
        )
        return 2
    return run(name, rest)


if __name__ == "__main__":
    sys.exit(main())
