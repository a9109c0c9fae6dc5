"""The distribution as pip builds it: a non-editable install must hold every shipped checkpoint file."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_holds_every_checkpoint_file_a_routed_one_s_subfolders_included(tmp_path):
    source = tmp_path / "source"  # a copy: a build in the checkout would leave build/ there, and read stale files
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "tests"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "--disable-pip-version-check", "-w", str(tmp_path / "dist"), str(source)], check=True)
    names = set(zipfile.ZipFile(next((tmp_path / "dist").glob("*.whl"))).namelist())
    files = {p.relative_to(ROOT).as_posix() for p in (ROOT / "icprl_models_torch" / "checkpoints").rglob("*")
             if p.is_file() and "__pycache__" not in p.parts}
    assert "icprl_models_torch/checkpoints/all/sampled-phyre/model.safetensors" in files
    assert files - names == set()
