"""The README's library example runs as written, and its set-up lines name real commands."""

import re
import subprocess
import sys


def test_library_example_runs(pytestconfig, tmp_path):
    text = (pytestconfig.rootpath / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README should hold a library example"
    env_code = f"import os; os.environ['CFORCE_CACHE_DIR'] = {str(tmp_path / 'cache')!r}\n"
    res = subprocess.run(
        [sys.executable, "-c", env_code + "\n".join(blocks)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    lines = res.stdout.splitlines()
    T, success, sigma_min = lines[-2].split()
    assert success == "True" and 0.2 <= float(T) < 1.0
    T_rest, rest_of_plan, steps = lines[-1].split()  # the re-solve: the rest of the optimum
    assert abs(float(T_rest) / float(rest_of_plan) - 1) < 1e-5 and int(steps) <= 2


def test_setup_lines_run_the_main_job_and_the_tests(pytestconfig):
    lines = (pytestconfig.rootpath / "README.md").read_text().splitlines()
    first = [l for l in lines if l.startswith("python3 -m venv")]
    assert len(first) == 2
    assert "pip install . &&" in first[0] and "safe-brachistochrone reproduce" in first[0]
    assert "pip install '.[test]'" in first[1]
    test_command = first[1].split(" && ")[-1]
    assert test_command.startswith(".venv/bin/pytest"), test_command
    ci = (pytestconfig.rootpath / ".ci" / "run").read_text().splitlines()
    assert any("pip install '.[test]'" in line for line in ci)
    assert test_command in ci  # CI runs the README's test command, as a line of its own
