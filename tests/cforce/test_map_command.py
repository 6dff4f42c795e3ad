"""``cforce map``: files written, JSON summary, bad usage exits with code 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cforce.cli import main


def test_map_writes_depth_c_obstacle_and_pictures(tmp_path, capsys) -> None:
    out = tmp_path / "map"
    code = main(
        [
            "map",
            "--scene",
            "default",
            "--out",
            str(out),
            "--grid",
            "6",
            "6",
            "6",
            "--cache-dir",
            str(tmp_path / "cache"),
            "--agreement",
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    names = {p.split("/")[-1] for p in summary["written"]}
    assert names == {
        "depth.npz",
        "depth.png",
        "c_obstacle.npz",
        "c_obstacle_3d.png",
        "c_obstacle_slices.png",
    }
    for p in summary["written"]:
        assert (out / p.split("/")[-1]).stat().st_size > 0
    with np.load(out / "c_obstacle.npz", allow_pickle=False) as npz:
        occupied = npz["occupied"]
        assert occupied.shape == (6, 6, 6) and occupied.dtype == bool
        assert int(occupied.sum()) == summary["occupied_cells"] > 0
        assert npz["clearance"].shape == (6, 6, 6)
    with np.load(out / "depth.npz", allow_pickle=False) as npz:
        assert npz["depth"].shape == (120, 160)
        assert np.isfinite(npz["depth"]).sum() == summary["pixels_seen"][0]
    assert summary["agreement"]["agreement_outside_band"] == 1.0
    assert list((tmp_path / "cache").glob("atlas-*.npz"))


def test_map_fuses_two_cameras(tmp_path, capsys) -> None:
    out = tmp_path / "two"
    code = main(
        [
            "map",
            "--scene",
            "two_cameras",
            "--out",
            str(out),
            "--grid",
            "5",
            "5",
            "5",
            "--cache-dir",
            str(tmp_path / "cache"),
            "--fuse",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "camera(s) [0, 1]" in text
    assert (out / "depth_0.png").is_file() and (out / "depth_1.npz").is_file()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--camera", "3"], "1 camera"),
        (["--grid", "4", "4"], "3 numbers"),
        (["--eps", "-0.1"], "eps"),
    ],
)
def test_bad_usage_exits_with_code_2(tmp_path, capsys, extra, message) -> None:
    code = main(["map", "--scene", "default", "--out", str(tmp_path / "x"), *extra])
    assert code == 2
    assert message in capsys.readouterr().err


def test_unknown_scene_names_the_shipped_ones(tmp_path, capsys) -> None:
    assert main(["map", "--scene", "nowhere", "--out", str(tmp_path)]) == 2
    assert "default" in capsys.readouterr().err


def test_map_with_the_sensor_model_sees_invalid_pixels(tmp_path, capsys) -> None:
    args = [
        "map",
        "--scene",
        "default",
        "--grid",
        "5",
        "5",
        "5",
        "--cache-dir",
        str(tmp_path / "c"),
    ]
    assert main([*args, "--out", str(tmp_path / "a"), "--sensor", "--json"]) == 0
    occupied = json.loads(capsys.readouterr().out)
    assert occupied["sensor"] and occupied["pixels_invalid"][0] > 0  # 1 % dropouts (NaN)
    assert (
        main([*args, "--out", str(tmp_path / "b"), "--sensor", "--invalid", "free", "--json"]) == 0
    )
    free = json.loads(capsys.readouterr().out)
    # invalid pixels count as obstacles at the camera unless declared free
    assert occupied["occupied_cells"] > free["occupied_cells"]
