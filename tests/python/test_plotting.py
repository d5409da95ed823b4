"""Figures of a run and of a channel fit, written from small hand-made inputs."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
plotting = pytest.importorskip("commfield.plotting")

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ["field.png", "connectivity.png", "lambda_bar.png", "trajectories.png", "mean_P.png"]


def make_run_dataset(seed: int = 0, nx: int = 40, ny: int = 30, T: int = 25, N: int = 2) -> xr.Dataset:
    """A small run dataset with the variables a saved run holds."""
    rng = np.random.default_rng(seed)
    h = 1.0
    x = (np.arange(nx) + 0.5) * h
    y = (np.arange(ny) + 0.5) * h
    X, Y = np.meshgrid(x, y, indexing="ij")
    s = np.exp(-((X - 15) ** 2 + (Y - 20) ** 2) / 60) + 0.05 * rng.standard_normal((nx, ny))
    # Path loss plus ripples: the connected region breaks into several patches.
    snr = 55 - 20 * np.log10(np.hypot(X - 5, Y - 5) + 0.5) + 6 * np.sin(X / 3 + seed) * np.cos(Y / 3)
    lam = 1 / (1 + np.exp(-(snr - 25)))
    t = np.arange(T) * 0.5
    pos = np.empty((T, N, 2))
    for r in range(N):
        pos[:, r, 0] = 5 + 10 * r + np.cumsum(rng.uniform(-0.2, 0.8, T))
        pos[:, r, 1] = 5 + np.cumsum(rng.uniform(-0.2, 0.8, T))
    mode = np.ones((T, N), dtype=np.int64)
    mode[8:12, -1] = 2
    mode[12:16, -1] = 3
    mean_P = 1 / (1 + 0.2 * t)
    return xr.Dataset(
        {
            "position": (("time", "robot", "xy"), pos),
            "mode": (("time", "robot"), mode),
            "connected": (("time", "robot"), rng.random((T, N)) > 0.3),
            "mean_P": (("time",), mean_P),
            "mean_P_connected": (("time",), mean_P**2),
            "P": (("x", "y"), rng.random((nx, ny))),
            "s_hat": (("x", "y"), s),
            "s": (("x", "y"), s),
            "snr_db": (("x", "y"), snr),
            "lambda_bar": (("x", "y"), lam),
            "samples": (("sample", "xy"), rng.uniform(0, 30, (12, 2))),
        },
        coords={"time": t, "robot": np.arange(N), "x": x, "y": y, "xy": ["x", "y"]},
        attrs={"threshold": 25.0, "base": [5.0, 5.0]},
    )


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_png(path: Path) -> None:
    from PIL import Image

    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert min(im.size) >= 100
        # Not a blank canvas.
        assert len(set(np.asarray(im.convert("L")).ravel().tolist())) > 2


@pytest.fixture(scope="module")
def run_figures(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return plotting.plot_run(make_run_dataset(), tmp_path_factory.mktemp("run"))


def test_plot_run_writes_valid_pngs(run_figures: list[Path]) -> None:
    assert [p.name for p in run_figures] == FIGURES
    for p in run_figures:
        assert_png(p)


def test_figures_depend_on_their_data(run_figures: list[Path], tmp_path: Path) -> None:
    """Same data, same bytes; change one variable and exactly its figures change."""
    ds = make_run_dataset()
    again = plotting.plot_run(ds, tmp_path / "again")
    assert [digest(p) for p in again] == [digest(p) for p in run_figures]

    changed = ds.copy(deep=True)
    changed["s"] = changed["s"] + 0.5 * np.sin(changed["x"] / 4)
    changed["position"][:, 0, 0] = changed["position"][:, 0, 0] + 3.0
    out = plotting.plot_run(changed, tmp_path / "changed")
    before = {p.name: digest(p) for p in run_figures}
    after = {p.name: digest(p) for p in out}
    assert after["field.png"] != before["field.png"]
    assert after["trajectories.png"] != before["trajectories.png"]
    # Maps that did not change draw the same picture.
    assert after["connectivity.png"] == before["connectivity.png"]
    assert after["lambda_bar.png"] == before["lambda_bar.png"]


def test_trajectory_colours_follow_the_mode(tmp_path: Path) -> None:
    from PIL import Image

    ds = make_run_dataset()
    ds["mode"][:] = 1
    a = plotting.plot_trajectories(ds, tmp_path / "a.png")
    ds["mode"][:, 1] = 2
    b = plotting.plot_trajectories(ds, tmp_path / "b.png")
    orange = tuple(int(plotting.MODE_COLORS[2][i : i + 2], 16) for i in (1, 3, 5))

    def n_orange(p: Path) -> int:
        with Image.open(p) as im:
            rgb = np.asarray(im.convert("RGB")).astype(int)
        return int((np.abs(rgb - orange).sum(axis=-1) < 30).sum())

    # Mode 2 appears only in the legend of a (not at all); in b the whole path of robot 2.
    assert n_orange(a) == 0
    assert n_orange(b) > 50


def test_connected_patches_are_labelled_by_size() -> None:
    snr = np.zeros((10, 8))
    snr[0:2, 0:2] = 30  # 4 cells
    snr[5:9, 3:8] = 30  # 20 cells
    snr[0, 7] = 30  # 1 cell
    labels, n = plotting.connected_patches(snr, 25.0)
    assert n == 3
    assert (labels[5:9, 3:8] == 1).all()
    assert (labels[0:2, 0:2] == 2).all()
    assert labels[0, 7] == 3
    assert (labels[snr < 25] == 0).all()


def test_missing_variable_and_threshold_are_named(tmp_path: Path) -> None:
    ds = make_run_dataset().drop_vars("lambda_bar")
    with pytest.raises(ValueError, match="lambda_bar"):
        plotting.plot_run(ds, tmp_path)
    ds = make_run_dataset()
    ds.attrs.pop("threshold")
    with pytest.raises(ValueError, match="threshold"):
        plotting.plot_connectivity(ds, tmp_path / "c.png")


def test_plot_run_reads_a_saved_run(tmp_path: Path) -> None:
    ds = make_run_dataset(T=5)
    nc = tmp_path / "run.nc"
    ds.to_netcdf(nc, engine="scipy")  # NetCDF 3: needs only scipy
    paths = plotting.plot_run(nc, tmp_path / "figs")
    for p in paths:
        assert_png(p)


def test_animate_run_writes_a_gif(tmp_path: Path) -> None:
    from PIL import Image

    ds = make_run_dataset(T=12)
    path = plotting.animate_run(ds, tmp_path / "run.gif", fps=4, max_frames=6)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 6
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")).copy())
    # The robots move, so the frames differ.
    assert not np.array_equal(frames[0], frames[-1])
    with pytest.raises(ValueError, match="fps"):
        plotting.animate_run(ds, tmp_path / "bad.gif", fps=0)


def test_plot_fit(tmp_path: Path) -> None:
    import commfield as cf

    grid = cf.Grid(size=(20.0, 15.0), cell=0.5)
    X, Y = np.meshgrid(grid.x(), grid.y(), indexing="ij")
    mean = 50 - 20 * np.log10(np.hypot(X - 3, Y - 3) + 0.5)
    std = 0.1 + np.hypot(X - 10, Y - 7) / 10
    lam = 1 / (1 + np.exp(-(mean - 25)))
    samples = np.random.default_rng(1).uniform(0, 15, (10, 2))
    p = plotting.plot_fit(grid, mean, std, lam, samples, tmp_path / "fit.png", base=(3, 3), threshold=25)
    assert_png(p)
    q = plotting.plot_fit(grid, mean, std, lam, samples + 2.0, tmp_path / "fit2.png")
    assert digest(p) != digest(q)
    with pytest.raises(ValueError, match="std"):
        plotting.plot_fit(grid, mean, std[:-1], lam, samples, tmp_path / "bad.png")
