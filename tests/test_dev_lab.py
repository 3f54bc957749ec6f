"""``dev.py lab [DIR] [Jupyter options]`` and ``dev.py check NN [DIR]``: the commands they run, without running them."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture()
def dev(monkeypatch):
    spec = importlib.util.spec_from_file_location("dev_script", ROOT / "dev.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module.os, "geteuid", lambda: 1000)
    return module


def test_lab_serves_the_solutions_by_default_and_a_handout_when_given(dev, tmp_path):
    assert dev.lab_command([])[1:] == ["lab", str(ROOT / "notebooks")]
    handout = tmp_path / "handout"
    handout.mkdir()
    assert dev.lab_command([str(handout), "--port", "8899", "--no-browser"])[1:] == [
        "lab", str(handout), "--port", "8899", "--no-browser"]
    assert dev.lab_command(["--no-browser"])[1:] == ["lab", str(ROOT / "notebooks"), "--no-browser"]
    with pytest.raises(SystemExit, match="is not a folder.*dev.py student --out handout"):
        dev.lab_command([str(tmp_path / "missing")])


def test_lab_as_root_says_how(dev, tmp_path, monkeypatch):
    monkeypatch.setattr(dev.os, "geteuid", lambda: 0)
    with pytest.raises(SystemExit, match=f"--allow-root: python3 dev.py lab {tmp_path} --allow-root"):
        dev.lab_command([str(tmp_path)])
    assert dev.lab_command([str(tmp_path), "--allow-root"])[-1] == "--allow-root"


def test_check_defaults_to_the_handout_folder_and_resolves_paths(dev, monkeypatch):
    calls = []
    monkeypatch.setattr(dev, "run", lambda args: calls.append(args) or 0)
    dev.cmd_check(["01"])
    dev.cmd_check(["01", "somewhere", "--out", "o"])
    assert calls[0][1:] == ["check", "01", str(ROOT / "handout")]
    assert calls[1][1:] == ["check", "01", str(Path("somewhere").resolve()), "--out", str(Path("o").resolve())]
