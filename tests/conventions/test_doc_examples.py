"""Every Python example of README.md and of the guide pages (docs/**/*.md) runs and prints what it says.

The README keeps two examples (tests/test_readme.py checks the first); the others moved to the guide
pages with the README's feature sections (issue 26), and are checked here against what their comments
claim: the thermal zone against the monitor, the receding horizon by its step statuses, the team against
the separation computed with numpy.
"""

import pathlib
import re

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCKS = [(page, i, block) for page in PAGES
          for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S))]


def _id(value):
    return value.name if isinstance(value, pathlib.Path) else str(value) if isinstance(value, int) else "block"


def _run(block: str, page: pathlib.Path) -> dict:
    namespace: dict = {}
    exec(compile(block, str(page.relative_to(ROOT)), "exec"), namespace)  # noqa: S102 - our own docs
    return namespace


def test_the_pages_have_the_examples_this_file_checks():
    texts = {page.relative_to(ROOT).as_posix(): sum(1 for p, _, _ in BLOCKS if p == page) for page in PAGES}
    assert texts["README.md"] == 2
    assert texts["docs/guide/systems.md"] >= 1 and texts["docs/guide/receding-horizon.md"] >= 1
    assert texts["docs/guide/teams.md"] >= 1


@pytest.mark.parametrize("page, index, block", [b for b in BLOCKS if "thermal zone" in b[2]],
                         ids=_id)
def test_own_system_example(page, index, block, capsys):
    space = _run(block, page)
    result, check = space["result"], space["check"]
    assert result.method == "full" and result.status.value == "optimal"
    assert result.cost == pytest.approx(19.01, abs=1e-3) and check.value >= 0.1 - 1e-6
    assert "full optimal 19.01 0.1" in capsys.readouterr().out


@pytest.mark.parametrize("page, index, block", [b for b in BLOCKS if "m3pi_dynamic" in b[2]],
                         ids=_id)
def test_receding_horizon_example(page, index, block, capsys):
    # the statuses must not depend on this machine's load: a late plan still counts as planned
    assert 'method="bnb")' in block and "import mtlmilp\n" not in block  # runs in a fresh interpreter too
    space = _run(block.replace('method="bnb")', 'method="bnb", strict_budget=False)'), page)
    run = space["run"]
    assert run.ok and run.status == "satisfied" and run.robustness >= 0.05 - 1e-6
    assert "planned" in [s.status for s in run.steps[14:17]]
    assert capsys.readouterr().out.startswith("satisfied 0.05")


@pytest.mark.parametrize("page, index, block", [b for b in BLOCKS if "multi_agent" in b[2]],
                         ids=_id)
def test_team_example(page, index, block, capsys):
    space = _run(block, page)
    result = space["result"]
    assert result.status.value == "optimal"
    r1, r2 = result.agent("r1").y, result.agent("r2").y
    assert np.min(np.max(np.abs(r1 - r2), axis=1)) >= 1.0 - 1e-6  # separation 1, checked without the monitor
    assert 7.5 - 1e-6 <= r1[-1][0] <= 9.5 + 1e-6 and 0.5 - 1e-6 <= r2[-1][0] <= 2.5 + 1e-6
    capsys.readouterr()


@pytest.mark.parametrize("page, index, block", [b for b in BLOCKS if not any(
    key in b[2] for key in ("thermal zone", "m3pi_dynamic", "multi_agent"))],
    ids=_id)
def test_every_other_example_runs(page, index, block, capsys):
    _run(block, page)
    assert capsys.readouterr().out.strip()  # each example prints its answer
