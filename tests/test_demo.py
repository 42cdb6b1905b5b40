"""`make demo` end to end (one epoch), and the README's Python snippet."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_demo_end_to_end(tmp_path):
    from ifl_hybrid.demo import run_demo

    report = run_demo(tmp_path / "demo", seed=0, epochs=1, fed_rounds=1).read_text()
    for heading in ("## Dataset", "## Analytic baseline", "## Learned models", "## Federated hybrid", "## Tracking"):
        assert heading in report
    for png in ("baseline.png", "learned.png", "tracking/tracking.png", "runs/fed-fedavg/learning_curve.png",
                "runs/fed-fedcubenq/learning_curve.png"):
        assert (tmp_path / "demo" / png).stat().st_size > 1000
    assert re.search(r"^\| fedcubenq \| 1 \| [0-9.]+ \|", report, flags=re.M)
    # the tracking table has every feedforward, and the oracle tracks far better than PD only
    rows = dict(re.findall(r"^\| (pd|prior|brnn|hybrid|plant) \| ([0-9.]+) \|", report, flags=re.M))
    assert set(rows) == {"pd", "prior", "brnn", "hybrid", "plant"}
    assert float(rows["plant"]) < 0.1 * float(rows["pd"])


def test_readme_snippet_runs(valencia_full, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert code is not None
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    readme_path = "../shared/data/baxter-real-valencia2023/"  # the README's path: the full set beside the checkout
    assert readme_path in code.group(1)
    snippet = code.group(1).replace(readme_path, f"{valencia_full}/")  # the same place unless $IFL_HYBRID_SHARED_DATA
    scope: dict[str, object] = {}
    exec(compile(snippet, "README.md", "exec"), scope)  # the README's own snippet
    tau = scope["tau_prior"]
    assert tau.shape[1] == 7 and tau.shape[0] > 1000  # type: ignore[attr-defined]
