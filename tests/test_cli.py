"""The command line, through main([...]) and once through the installed console script."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmdistance.cli import EXIT_INPUT, EXIT_OK, EXIT_USAGE, main
from fmdistance.datasets import synthetic


def run(argv):
    out = io.StringIO()
    try:
        rc = main(argv, out=out)
    except SystemExit as e:  # argparse usage errors
        rc = e.code
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    return synthetic.write_demo_take(d / "walk.bvh", "walk", seed=0)


def test_profile_table_json_csv(take):
    rc, text = run(["profile", str(take), "--top", "5"])
    assert rc == EXIT_OK
    assert "120 fps (file)" in text and "lfemur.rx" in text
    rc, text = run(["profile", str(take), "-O", "json", "--variant", "quaternion"])
    data = json.loads(text)
    assert data["frames"] > 100 and len(data["energies"]) == 62
    rc, text = run(["profile", str(take), "-O", "csv"])
    assert text.splitlines()[0] == "path,channel,kind,energy,mean" and len(text.splitlines()) == 63


def test_info(take):
    rc, text = run(["info", str(take)])
    assert rc == EXIT_OK
    assert "BVH" in text and "lfemur" in text and "ZYX" in text


def test_bad_input_exit_codes(tmp_path, capsys):
    rc, _ = run(["profile", str(tmp_path / "missing.bvh")])
    assert rc == EXIT_INPUT
    assert "missing.bvh: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n}\n")
    rc, _ = run(["profile", str(bad)])
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "bad.bvh:4:" in err and "Traceback" not in err
    rc, _ = run(["profile", "x.bvh", "--fps", "-3"])
    assert rc == EXIT_USAGE
    rc, _ = run(["nonsense"])
    assert rc == EXIT_USAGE


def test_demo_runs(tmp_path):
    rc, text = run(["demo", "--out", str(tmp_path)])
    assert rc == EXIT_OK
    assert "walk" in text and "wave" in text
    assert (tmp_path / "walk.bvh").exists() and (tmp_path / "01.asf").exists()


def test_console_script_end_to_end(take, tmp_path):
    exe = shutil.which("fmdistance", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("the fmdistance console script is not installed in this environment")
    ok = subprocess.run([exe, "profile", str(take), "--top", "3"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "lfemur" in ok.stdout
    bad = subprocess.run([exe, "info", str(tmp_path / "nope.amc")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "no such file" in bad.stderr and "Traceback" not in bad.stderr
