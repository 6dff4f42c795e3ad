"""Every documentation example runs headless (small settings via SAFE_COEXISTENCE_QUICK)."""

import os
import subprocess
import sys

import pytest

EXAMPLES = sorted(
    p
    for p in __import__("pathlib")
    .Path(__file__)
    .parents[1]
    .joinpath("docs", "examples")
    .glob("plot_*.py")
)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", SAFE_COEXISTENCE_QUICK="1")
    res = subprocess.run(
        [sys.executable, str(path)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert list(tmp_path.glob("*.png")), "an example should save at least one figure"
