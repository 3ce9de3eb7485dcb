"""The README's further Python examples run and print what the README says."""

from __future__ import annotations

import pytest
from repo_paths import README


def test_readme_python_examples_beyond_the_first_run(capsys):
    import re

    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 3
    spaces = []
    for block in blocks[1:]:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README
        spaces.append(namespace)
    own, rhc = spaces[0], spaces[1]
    assert own["result"].method == "full" and own["result"].status.value == "optimal"
    assert own["result"].cost == pytest.approx(19.01, abs=1e-3) and own["check"].value >= 0.1 - 1e-6
    assert rhc["run"].ok and "planned" in [s.status for s in rhc["run"].steps[14:17]]
    assert "full optimal 19.01 0.1" in capsys.readouterr().out
