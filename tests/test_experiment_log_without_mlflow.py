"""Experiment tracking asked for where MLflow is not installed: one clear error naming the extra to install,
before any run starts (ifl_hybrid/experiment_log.py, docs/experiment-log.md). Outside
tests/test_experiment_log.py, which is skipped as a whole without MLflow: this runs either way."""

from __future__ import annotations

import re
import sys

import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.data import load_trajectory, write_paper_file
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.experiment_log import resolve

NEEDS = "needs MLflow: pip install 'ifl-hybrid[tracking]'"


@pytest.fixture
def no_mlflow(monkeypatch):
    """MLflow made unimportable for the test, installed or not (None in sys.modules: `import` raises
    ImportError), its already imported submodules included."""
    for name in [m for m in sys.modules if m == "mlflow" or m.startswith("mlflow.")] + ["mlflow", "mlflow.tracking"]:
        monkeypatch.setitem(sys.modules, name, None)


def test_tracking_without_mlflow_is_a_clear_error_naming_the_extra(no_mlflow, tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with pytest.raises(ConfigError, match=re.escape(f"experiment tracking ({uri}) {NEEDS}")):
        resolve(uri)
    assert resolve(None) is None  # no tracking asked for: no MLflow needed
    assert not (tmp_path / "mlflow.db").exists()


def test_train_with_tracking_but_no_mlflow_stops_before_the_run(no_mlflow, valencia_slice, tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    write_paper_file(data / "a.csv", load_trajectory(valencia_slice / "Random_ang_vel_torq.csv").slice(0, 200))
    out = tmp_path / "run"
    code = main(["train", "--data", str(data), "--out", str(out), "--epochs", "1", "--threads", "1", "--no-progress",
                 "--tracking-uri", f"sqlite:///{tmp_path / 'mlflow.db'}"])
    err = capsys.readouterr().err
    assert code == 2 and NEEDS in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "mlflow.db").exists()  # nothing trained, nothing written
