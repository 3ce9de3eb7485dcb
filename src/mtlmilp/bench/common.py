"""What every benchmark suite shares: the options of ``mtlmilp bench`` and a suite's result."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .methods import MethodSpec, available, method_specs, spec_named

__all__ = ["BenchOptions", "DEFAULT_METHODS", "SuiteResult"]

#: Each suite's default methods.
DEFAULT_METHODS: dict[str, tuple[str, ...]] = {
    "table1": ("full-rob", "full", "critical", "bnb"),
    "scaling": ("bnb", "full", "full-rob", "critical"),
    "stlpy": ("bnb", "full"),
    "multiagent": ("bnb", "full", "full-gurobi"),
}


@dataclass(frozen=True)
class BenchOptions:
    """What ``mtlmilp bench`` was asked for; ``None`` means the suite's default."""

    out: Path = Path("bench-out")
    repeats: int | None = None
    methods: tuple[str, ...] | None = None
    solvers: tuple[str, ...] = ("highs",)
    time_limit: float | None = None
    quick: bool = False
    horizon: int | None = None
    peer: bool = False
    scheduler: str | None = None
    workers: int | None = None

    def executor_setting(self) -> dict[str, str]:
        """The ``executor`` entry of a suite's settings line (empty when the solves ran in this process)."""
        if self.scheduler is None:
            return {}
        where = self.scheduler + (f", {self.workers} workers" if self.workers and self.scheduler == "local" else "")
        return {"executor": f"{where} (one task per solve, hard wall limit per task)"}

    def specs(self, suite: str) -> tuple[list[MethodSpec], list[str]]:
        if self.methods is None and any("-" in label for label in DEFAULT_METHODS[suite]):
            # a suite whose defaults name their solvers (multiagent: full-gurobi where the licence allows)
            return available([spec_named(label) for label in DEFAULT_METHODS[suite]])
        return available(method_specs(self.methods or DEFAULT_METHODS[suite], self.solvers))


@dataclass
class SuiteResult:
    """What a suite produced: the Markdown body, the CSV rows and the figures to save."""

    name: str
    title: str
    markdown: str
    rows: list[dict[str, Any]]
    settings: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)  # file name -> matplotlib Figure
    elapsed_s: float = 0.0
