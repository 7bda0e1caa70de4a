"""Scenario pictures: the CLI writes a real PNG of an AV2 sample; geometry helpers are exact."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from mind.data.av2 import load_scenario
from mind.viz.scene import SceneStyle, box_corners, plot_scenario, save_scenario_png

REPO_ROOT = Path(__file__).resolve().parents[2]
SAMPLE_ID = "24520ce8-038f-4e5e-a455-8c06877504ab"


def _assert_real_picture(png: Path) -> None:
    assert png.is_file() and 10_000 < png.stat().st_size < 1_000_000
    pixels = np.asarray(Image.open(png).convert("RGB"))
    assert pixels.shape[0] > 300 and pixels.shape[1] > 300
    colours = np.unique(pixels.reshape(-1, 3), axis=0)
    assert len(colours) > 50  # map, tracks, boxes: not a blank canvas
    # the ego's red appears
    red = (pixels[..., 0] > 180) & (pixels[..., 1] < 90) & (pixels[..., 2] < 90)
    assert red.sum() > 50


def test_cli_writes_png(av2_samples_dir, tmp_path):
    out = tmp_path / "pics" / "scene.png"
    proc = subprocess.run(
        [sys.executable, "-m", "mind.viz.scene", f"path={av2_samples_dir / SAMPLE_ID}", f"out={out}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(REPO_ROOT), "PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stderr
    _assert_real_picture(out)
    assert not (tmp_path / "outputs").exists()  # Hydra writes no run folder


def test_cli_bad_path_fails_clearly(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mind.viz.scene", f"path={tmp_path / 'absent'}", f"out={tmp_path / 'x.png'}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(REPO_ROOT), "PATH": "/usr/bin:/bin", "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode != 0
    assert "AV2 scenario folder not found" in proc.stderr + proc.stdout
    assert not (tmp_path / "x.png").exists()


def test_plot_on_given_axes(av2_samples_dir, tmp_path):
    scen = load_scenario(av2_samples_dir / SAMPLE_ID)
    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    ax = plot_scenario(scen, ax=axes[1], step=0, title="start")
    assert ax is axes[1] and ax.get_title() == "start"
    x0, x1 = ax.get_xlim()
    ego_now = scen.tracks.positions[scen.ego_index, 0]
    assert x0 < ego_now[0] < x1
    plt.close(fig)
    out = save_scenario_png(scen, tmp_path / "s.png", style=SceneStyle(figsize_in=5.0, dpi=100))
    assert Image.open(out).size == (500, 500)


def test_box_corners_rotated():
    corners = box_corners(np.array([[1.0, 2.0]]), np.array([np.pi / 2]), np.array([[4.0, 2.0]]))
    np.testing.assert_allclose(corners[0], [[0.0, 4.0], [0.0, 0.0], [2.0, 0.0], [2.0, 4.0]], atol=1e-12)


def test_style_validation():
    with pytest.raises(ValueError, match="SceneStyle.dpi"):
        SceneStyle(dpi=5)
    with pytest.raises(ValueError, match="SceneStyle.margin_m"):
        SceneStyle(margin_m=0.0)
