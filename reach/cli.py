"""The ``reach`` command line: tyro subcommands, nothing else."""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass
from typing import Annotated, Union

import tyro
from tyro.conf import OmitSubcommandPrefixes, subcommand

from reach.bench.env import BenchEnvConfig
from reach.bench.sweep import BenchSweepConfig
from reach.bench.train import BenchTrainConfig
from reach.classic import ClassicConfig
from reach.demo import DemoConfig
from reach.eval.compare import CompareConfig
from reach.eval.harness import EvalConfig
from reach.eval.record import RecordConfig
from reach.eval.report import ReportConfig
from reach.eval.study import StudyConfig
from reach.sweep import SweepConfig
from reach.train import TrainConfig
from reach.vision.frames import FramesConfig


@dataclass(frozen=True)
class Bench:
    """Benchmarks: figures and ratios against peers measured in the same run."""

    which: OmitSubcommandPrefixes[
        Union[  # noqa: UP007  (tyro reads the subcommands from this Union)
            Annotated[BenchEnvConfig, subcommand("env", description=BenchEnvConfig.__doc__)],
            Annotated[BenchTrainConfig, subcommand("train", description=BenchTrainConfig.__doc__)],
            Annotated[BenchSweepConfig, subcommand("sweep", description=BenchSweepConfig.__doc__)],
        ]
    ]


Command = Union[  # noqa: UP007
    Annotated[TrainConfig, subcommand("train", description=TrainConfig.__doc__)],
    Annotated[EvalConfig, subcommand("eval", description=EvalConfig.__doc__)],
    Annotated[RecordConfig, subcommand("record", description=RecordConfig.__doc__)],
    Annotated[ReportConfig, subcommand("report", description=ReportConfig.__doc__)],
    Annotated[CompareConfig, subcommand("compare", description=CompareConfig.__doc__)],
    Annotated[StudyConfig, subcommand("study", description=StudyConfig.__doc__)],
    Annotated[SweepConfig, subcommand("sweep", description=SweepConfig.__doc__)],
    Annotated[Bench, subcommand("bench", description=Bench.__doc__)],
    Annotated[FramesConfig, subcommand("frames", description=FramesConfig.__doc__)],
    Annotated[DemoConfig, subcommand("demo", description=DemoConfig.__doc__)],
    Annotated[ClassicConfig, subcommand("classic", description=ClassicConfig.__doc__)],
]


# Each command's runner, imported only when that command runs.
RUNNERS: dict[type, str] = {
    BenchEnvConfig: "reach.bench.env:run",
    BenchTrainConfig: "reach.bench.train:run",
    BenchSweepConfig: "reach.bench.sweep:run",
    FramesConfig: "reach.vision.frames:run",
    DemoConfig: "reach.demo:run",
    TrainConfig: "reach.train:train",
    EvalConfig: "reach.eval.harness:evaluate_run",
    RecordConfig: "reach.eval.record:record_run",
    ReportConfig: "reach.eval.report:write_report",
    CompareConfig: "reach.eval.compare:run",
    StudyConfig: "reach.eval.study:run_study",
    SweepConfig: "reach.sweep:run_sweep",
    ClassicConfig: "reach.classic:run",
}


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command; errors print one line and exit 2."""
    cmd = tyro.cli(OmitSubcommandPrefixes[Command], args=argv, prog="reach")
    if isinstance(cmd, Bench):
        cmd = cmd.which
    module, function = RUNNERS[type(cmd)].split(":")
    try:
        getattr(importlib.import_module(module), function)(cmd)
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"reach: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("reach: interrupted; checkpoints are kept (--resume, or run the sweep again)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
