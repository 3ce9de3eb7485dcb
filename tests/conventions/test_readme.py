"""The README's Python example and quick-start commands stay true."""

import re

import mtlmilp

from repo_paths import README


def test_python_example_runs_and_solves(capsys):
    text = README.read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    result = namespace["result"]
    assert result.status is mtlmilp.Status.OPTIMAL
    assert abs(result.cost - 8.711111111) < 1e-6  # phi2's optimum, the same as `full` (tests/test_full_reference.py)
    assert result.robustness >= 0.5 - 1e-6
    assert "optimal" in capsys.readouterr().out


def test_quick_start_has_the_two_commands_and_ci_runs_the_test_one():
    text = README.read_text()
    quick = re.search(r"## Quick start.*?```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert len(quick) == 2
    assert "mtlmilp demo" in quick[0]
    test_command = quick[1].split("#")[0].split("&&")[-1].strip()
    ci = (README.parent / ".ci" / "run").read_text()
    assert test_command in ci
