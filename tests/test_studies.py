"""Every script in studies/ runs, for a second of simulated time (they must not rot)."""
import glob
import os
import runpy
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDIES = sorted(p for p in glob.glob(os.path.join(ROOT, "studies", "*.py"))
                 if os.path.basename(p) != "common.py")
ARGS = {"realistic_seeds.py": ["realistic", "2"],      # two runs of the batch
        "calibration.py": ["realistic_ideal_calibration", "1"],   # one seed
        "twin_nine_bounds.py": ["2", "--workers", "1"]}          # two seeds


@pytest.mark.parametrize("path", STUDIES, ids=os.path.basename)
def test_study_runs_for_a_second(path, monkeypatch, capsys):
    name = os.path.basename(path)
    if name.startswith("twin_"):
        pytest.importorskip("mujoco")
    monkeypatch.setattr(sys, "argv", [path, *ARGS.get(name, []), "--duration", "1"])
    monkeypatch.syspath_prepend(os.path.dirname(path))
    runpy.run_path(path, run_name="__main__")
    out = capsys.readouterr().out
    assert len(out.splitlines()) >= 3, out
    assert "Traceback" not in out
