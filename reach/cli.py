"""The ``reach`` command line: tyro subcommands, nothing else."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import inspect
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Union

import tyro
from tyro.conf import OmitSubcommandPrefixes, subcommand

from reach.bench.env import BenchEnvConfig
from reach.bench.soak import BenchSoakConfig
from reach.bench.sweep import BenchSweepConfig
from reach.bench.train import BenchTrainConfig
from reach.classic import ClassicConfig
from reach.eval.compare import CompareConfig
from reach.eval.harness import EvalConfig
from reach.eval.record import RecordConfig
from reach.eval.report import ReportConfig
from reach.experiments.demo import DemoConfig
from reach.experiments.study import StudyConfig
from reach.experiments.sweep import SweepConfig
from reach.lifetime import RunStoppedError, WorkerError
from reach.pretrained import PretrainedConfig
from reach.runs.config import TrainConfig
from reach.training.recipes import AGENTS, parse_agent, parse_recipe, recipes_help
from reach.vision.frames import FramesConfig


def _about(cls: type) -> str:
    """A config's docstring as its subcommand's description, without the source indentation
    of its second and later lines (which the help otherwise prints)."""
    return inspect.cleandoc(cls.__doc__ or "")


BenchCommand = Union[  # noqa: UP007  (tyro reads the subcommands from this Union)
    Annotated[BenchEnvConfig, subcommand("env", description=_about(BenchEnvConfig))],
    Annotated[BenchTrainConfig, subcommand("train", description=_about(BenchTrainConfig))],
    Annotated[BenchSweepConfig, subcommand("sweep", description=_about(BenchSweepConfig))],
    Annotated[BenchSoakConfig, subcommand("soak", description=_about(BenchSoakConfig))],
]


@dataclass(frozen=True)
class Bench:
    """Benchmarks: figures and ratios against peers measured in the same run."""

    which: OmitSubcommandPrefixes[BenchCommand]


Command = Union[  # noqa: UP007
    Annotated[TrainConfig, subcommand("train", description=_about(TrainConfig) + "\n\n" + recipes_help())],
    Annotated[EvalConfig, subcommand("eval", description=_about(EvalConfig))],
    Annotated[RecordConfig, subcommand("record", description=_about(RecordConfig))],
    Annotated[ReportConfig, subcommand("report", description=_about(ReportConfig))],
    Annotated[CompareConfig, subcommand("compare", description=_about(CompareConfig))],
    Annotated[StudyConfig, subcommand("study", description=_about(StudyConfig))],
    Annotated[SweepConfig, subcommand("sweep", description=_about(SweepConfig))],
    Annotated[Bench, subcommand("bench", description=_about(Bench))],
    Annotated[FramesConfig, subcommand("frames", description=_about(FramesConfig))],
    Annotated[DemoConfig, subcommand("demo", description=_about(DemoConfig))],
    Annotated[ClassicConfig, subcommand("classic", description=_about(ClassicConfig))],
    Annotated[PretrainedConfig, subcommand("pretrained", description=_about(PretrainedConfig))],
]


# Each command's runner, imported only when that command runs.
RUNNERS: dict[type, str] = {
    BenchEnvConfig: "reach.bench.env:run",
    BenchTrainConfig: "reach.bench.train:run",
    BenchSweepConfig: "reach.bench.sweep:run",
    BenchSoakConfig: "reach.bench.soak:run",
    FramesConfig: "reach.vision.frames:run",
    DemoConfig: "reach.experiments.demo:run",
    TrainConfig: "reach.training.loop:train",
    EvalConfig: "reach.eval.harness:evaluate_run",
    RecordConfig: "reach.eval.record:record_run",
    ReportConfig: "reach.eval.report:write_report",
    CompareConfig: "reach.eval.compare:run",
    StudyConfig: "reach.experiments.study:run_study",
    SweepConfig: "reach.experiments.sweep:run_sweep",
    ClassicConfig: "reach.classic:run",
    PretrainedConfig: "reach.pretrained:run",
}


def parse(argv: list[str] | None = None) -> object:
    """The command's config that ``argv`` (the arguments after ``reach``) gives; tyro prints
    the usage and raises ``SystemExit`` for bad or missing options and for ``--help``.
    ``reach train AGENT ...`` shows and takes one agent's options, ``reach train RECIPE
    ...`` starts from the named recipe instead of the defaults."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) > 1 and argv[0] == "train" and argv[1] in AGENTS:
        return parse_agent(argv[1], argv[2:])
    if len(argv) > 1 and argv[0] == "train" and not argv[1].startswith("-"):
        try:
            return parse_recipe(argv[1], argv[2:])
        except ValueError as exc:
            print(f"reach: error: {exc}", file=sys.stderr)
            raise SystemExit(2) from None
    return tyro.cli(OmitSubcommandPrefixes[Command], args=argv, prog="reach")


def resolve_pretrained(cmd: object) -> object:
    """``cmd`` with each ``pretrained:NAME`` run (``run``, or report's ``inputs``) replaced by
    the shipped policy's folder."""
    from reach.pretrained import resolve

    if isinstance(getattr(cmd, "run", None), Path):
        return dataclasses.replace(cmd, run=resolve(cmd.run))
    if isinstance(getattr(cmd, "inputs", None), tuple):
        return dataclasses.replace(cmd, inputs=tuple(resolve(p) for p in cmd.inputs))
    return cmd


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command; errors print one line and exit 2."""
    cmd = parse(argv)
    if isinstance(cmd, Bench):
        cmd = cmd.which
    module, function = RUNNERS[type(cmd)].split(":")
    quiet = bool(getattr(cmd, "quiet", False))
    if quiet and hasattr(cmd, "progress"):
        cmd = dataclasses.replace(cmd, progress=False)
    try:
        sink = open(os.devnull, "w") if quiet else contextlib.nullcontext(sys.stdout)  # noqa: SIM115
        with sink as out, contextlib.redirect_stdout(out):
            getattr(importlib.import_module(module), function)(resolve_pretrained(cmd))
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"reach: error: {exc}", file=sys.stderr)
        return 2
    except WorkerError as exc:
        print(f"reach: error: {exc}", file=sys.stderr)
        return 1
    except RunStoppedError as exc:
        print(f"reach: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("reach: interrupted; checkpoints are kept (--resume, or run the sweep again)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
