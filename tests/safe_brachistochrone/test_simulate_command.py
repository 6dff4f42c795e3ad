"""The ``safe-brachistochrone simulate`` command: summary, JSON, plot, bad input."""

from __future__ import annotations

import json

import numpy as np

from safe_brachistochrone.cli import main


def test_simulate_json_summary(capsys):
    assert main(["simulate", "--duration", "1.5", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["joint_model"] == "mckibben"
    assert info["target_rad"] == [0.6, -0.5, 0.9]
    assert info["max_final_error_rad"] < 0.05  # 1.5 s: most of the way (the 3 s default settles)
    assert np.all(np.array(info["overshoot_pct"]) < 5.0)
    assert len(info["max_abs_torque_Nm"]) == 3 and info["real_time_factor"] > 0


def test_simulate_text_and_plot(tmp_path, capsys):
    path = tmp_path / "motion.png"
    code = main(
        [
            "simulate",
            "--joint-model",
            "vsa",
            "--duration",
            "0.5",
            "--target",
            "0.2,-0.1,0.3",
            "--stiffness",
            "0.68",
            "--plot",
            str(path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "vsa joints at 68% stiffness" in out and "elbow_pitch" in out
    assert path.stat().st_size > 10_000


def test_simulate_bad_input(capsys):
    assert main(["simulate", "--target", "0.1,0.2"]) == 2
    assert "--target needs 3 angles" in capsys.readouterr().err
    assert main(["simulate", "--target", "0,5,0"]) == 2
    assert "outside the joint limits" in capsys.readouterr().err
