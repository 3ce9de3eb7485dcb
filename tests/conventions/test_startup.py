"""What start-up imports: ``import mtlmilp`` and ``mtlmilp solve`` stay clear of the slow packages (issue 17).

Checked in a fresh interpreter by the names in ``sys.modules``, never by a clock.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

#: Packages that cost start-up time and that neither ``import mtlmilp`` nor a plain solve needs.
HEAVY = ("scipy", "matplotlib", "dask", "distributed", "starlette", "uvicorn", "gurobipy", "stlpy", "PIL")


def _modules_after(code: str, tmp_path) -> set[str]:
    env = {**os.environ, "MTLMILP_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, env=env, timeout=120, check=True).stdout
    return set(json.loads(out.strip().splitlines()[-1]))


def _tops(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_import_mtlmilp_imports_no_heavy_package(tmp_path):
    tops = _tops(_modules_after("import mtlmilp", tmp_path))
    assert not tops & {*HEAVY, "highspy"}, tops & {*HEAVY, "highspy"}


@pytest.mark.parametrize("scenario", ["phi1"])
def test_solve_imports_only_what_it_uses(tmp_path, scenario):
    code = ("import contextlib, io\nfrom mtlmilp.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['solve', {scenario!r}]) == 0")
    modules = _modules_after(code, tmp_path)
    assert not _tops(modules) & set(HEAVY), _tops(modules) & set(HEAVY)
    ours = {m for m in modules if m.startswith("mtlmilp.")}
    assert not {m for m in ours if m.split(".")[1] in ("campaign", "control", "bench", "plotting", "serve")}
    assert "numpy.ma" not in modules  # np.median imports it (35 ms)
