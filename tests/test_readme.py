"""The README's example runs as written: the python block of its "An example" section, on the small
trained run of `tests/conftest.py` (its girl.json and its expert's policy in place of make train's)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _example() -> str:
    """The first ```python block after the README's "## An example" heading."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## An example", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)


def test_the_readme_example_drives_an_episode_to_its_end(run, capsys) -> None:
    code = _example()
    assert "runs/family_rules/girl.json" in code and "runs/family_rules/ddpg/ddpg_policy.pt" in code
    code = code.replace("runs/family_rules/girl.json", str(run / "girl.json"))
    code = code.replace("runs/family_rules/ddpg/ddpg_policy.pt", str(run / "expert_policy.npz"))
    namespace: dict = {}
    try:
        exec(compile(code, "README.md", "exec"), namespace)
    finally:
        if "env" in namespace:
            namespace["env"].close()
    outcome, distance, *_ = capsys.readouterr().out.split()
    assert outcome in {"stopped", "ran_stop", "timeout"}
    assert namespace["info"]["outcome"] == outcome
    assert float(distance) == round(namespace["info"]["d_final"], 2)
