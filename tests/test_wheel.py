"""The wheel carries models/: load_arm() works from outside the source tree."""

import subprocess
import sys
import zipfile

import pytest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory, pytestconfig):
    out = tmp_path_factory.mktemp("dist")
    root = pytestconfig.rootpath
    subprocess.run(
        [
            sys.executable,
            "-m",
            "build",
            "--wheel",
            "--no-isolation",
            "--outdir",
            str(out),
            str(root),
        ],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("*.whl")
    return path


def test_wheel_holds_the_models(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    for f in ["softarm/softarm.urdf", "softarm/actuators.toml", "softarm/README.md"]:
        assert f"cforce/_models/{f}" in names
    assert "cforce/py.typed" in names and "safe_brachistochrone/py.typed" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), names


def test_installed_wheel_loads_the_arm_from_anywhere(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    where = repr(str(target))
    code = (
        "import safe_brachistochrone, cforce.resources as r;"
        "arm = safe_brachistochrone.load_arm();"
        f"assert safe_brachistochrone.__file__.startswith({where}), safe_brachistochrone.__file__;"
        f"assert str(r.models_dir()).startswith({where});"
        "print(arm.model.nq, len(arm.collision_model.geometryObjects))"
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    res = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(target)!r}); {code}"],
        cwd=elsewhere,
        check=True,
        capture_output=True,
        text=True,
    )
    assert res.stdout.split() == ["3", "4"]
