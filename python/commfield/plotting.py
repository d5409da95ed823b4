"""Figures of a run and of a channel fit (matplotlib, no display needed).

Everything here draws on ``matplotlib.figure.Figure`` objects with an Agg canvas, so it
neither needs a screen nor changes pyplot's global backend. Import this module only when
figures are wanted: it pulls in matplotlib.

Maps in commfield are ``(nx, ny)`` arrays indexed ``[i, j]`` with ``i`` along x; they are
drawn transposed with the origin at the lower left, so the picture is the workspace as
seen from above.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["plot_run", "animate_run", "plot_fit", "MODE_COLORS", "MODE_NAMES"]

#: Line colour of each robot mode: 0 stopped, 1 gradient (Eq. 8), 2 go to q* (Eq. 13), 3 wait.
MODE_COLORS = {0: "#7f7f7f", 1: "#1f77b4", 2: "#ff7f0e", 3: "#d62728"}
MODE_NAMES = {0: "stopped", 1: "mode 1: gradient", 2: "mode 2: go to q*", 3: "mode 3: wait"}
#: Line style of each robot, cycling (the paper's Fig. 4 tells its two robots apart this way).
ROBOT_STYLES = ("--", "-", ":", "-.")

_RUN_MAPS = ("s", "snr_db", "lambda_bar")


def _figure(figsize: tuple[float, float], layout: Any = "constrained") -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _as_dataset(ds: Any) -> Any:
    """A Dataset from a Dataset, a Run (``.dataset``) or the path of a saved run."""
    if hasattr(ds, "dataset"):
        return ds.dataset
    if isinstance(ds, (str, PathLike)):
        import xarray as xr

        return xr.load_dataset(ds)
    return ds


def _require(ds: Any, names: Sequence[str]) -> None:
    missing = [n for n in names if n not in ds.variables]
    if missing:
        have = ", ".join(sorted(str(v) for v in ds.variables))
        raise ValueError(f"run dataset lacks variable(s) {', '.join(missing)}; it has {have}")


def _extent(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """imshow extent of cell-centred coordinates."""
    hx = float(x[1] - x[0]) if x.size > 1 else 1.0
    hy = float(y[1] - y[0]) if y.size > 1 else hx
    return (float(x[0]) - hx / 2, float(x[-1]) + hx / 2, float(y[0]) - hy / 2, float(y[-1]) + hy / 2)


def _map_xy(ds: Any, name: str) -> NDArray[np.float64]:
    """Variable ``name`` as an (nx, ny) array, whatever order its dimensions are stored in."""
    return np.asarray(ds[name].transpose("x", "y").values, dtype=np.float64)


def _attr(ds: Any, *names: str) -> Any:
    for n in names:
        if n in ds.attrs:
            return ds.attrs[n]
    return None


def _threshold(ds: Any) -> float:
    th = _attr(ds, "threshold", "threshold_db", "snr_threshold")
    if th is None:
        raise ValueError(
            "run dataset has no SNR threshold attribute (looked for threshold, threshold_db, "
            "snr_threshold)"
        )
    return float(th)


def _base(ds: Any) -> tuple[float, float] | None:
    b = _attr(ds, "base", "base_position")
    if b is None and "base_x" in ds.attrs and "base_y" in ds.attrs:
        b = (ds.attrs["base_x"], ds.attrs["base_y"])
    if b is None:
        return None
    a = np.asarray(b, dtype=np.float64).reshape(-1)
    return (float(a[0]), float(a[1])) if a.size == 2 else None


def _samples(ds: Any) -> NDArray[np.float64] | None:
    if "samples" not in ds.variables:
        return None
    a = np.asarray(ds["samples"].values, dtype=np.float64)
    return a.reshape(-1, 2) if a.size else None


def _mark_base(ax: Any, base: tuple[float, float] | None) -> None:
    if base is not None:
        ax.plot(*base, marker="*", ms=14, mfc="gold", mec="k", mew=1.0, ls="none",
                label="fusion center", zorder=6)


def _mark_samples(ax: Any, samples: NDArray[np.float64] | None) -> None:
    if samples is not None:
        ax.plot(samples[:, 0], samples[:, 1], ls="none", marker="o", ms=2.5, mfc="none",
                mec="magenta", mew=0.7, label=f"learning samples ({len(samples)})", zorder=5)


def _workspace_axes(ax: Any, extent: tuple[float, float, float, float]) -> None:
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def connected_patches(snr_db: NDArray[np.float64], threshold: float) -> tuple[NDArray[np.int32], int]:
    """Label the connected patches of C = {snr_db >= threshold} (4-connectivity).

    Returns ``(labels, n)``: ``labels`` is 0 outside C and 1..n on the patches, which are
    numbered by decreasing area.
    """
    from scipy import ndimage

    labels, n = ndimage.label(np.asarray(snr_db) >= threshold)
    if n > 1:
        sizes = np.bincount(labels.ravel())[1:]
        order = np.argsort(-sizes, kind="stable")
        remap = np.zeros(n + 1, dtype=labels.dtype)
        remap[order + 1] = np.arange(1, n + 1)
        labels = remap[labels]
    return labels.astype(np.int32), int(n)


def _draw_connectivity(ax: Any, connected: NDArray[np.bool_], extent: tuple[float, ...]) -> None:
    # Connected white, disconnected black (the paper's Figs. 1 and 4).
    ax.imshow(connected.T.astype(float), origin="lower", extent=extent, cmap="gray", vmin=0.0,
              vmax=1.0, interpolation="nearest")


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=fig.dpi)
    return path


# ---------------------------------------------------------------------------- run figures
def plot_field(ds: Any, path: str | PathLike[str]) -> Path:
    """The field s(q) (the paper's Fig. 3)."""
    ds = _as_dataset(ds)
    _require(ds, ["s"])
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    fig = _figure((6.0, 5.0))
    ax = fig.add_subplot()
    im = ax.imshow(_map_xy(ds, "s").T, origin="lower", extent=ext, cmap="viridis",
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, label="s(q)")
    _workspace_axes(ax, ext)
    ax.set_title("Field s(q)")
    return _save(fig, Path(path))


def plot_connectivity(ds: Any, path: str | PathLike[str], min_patch_share: float = 0.005) -> Path:
    """The true connectivity map with its connected patches numbered (the paper's Fig. 1, right).

    Connected cells are white, disconnected ones black. Patches are numbered by decreasing
    area; only those covering at least ``min_patch_share`` of the workspace get a number
    (shadowing leaves many specks of a few cells).
    """
    ds = _as_dataset(ds)
    _require(ds, ["snr_db"])
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    snr = _map_xy(ds, "snr_db")
    labels, n = connected_patches(snr, th)
    fig = _figure((6.0, 5.4))
    ax = fig.add_subplot()
    _draw_connectivity(ax, labels > 0, ext)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    big = [k + 1 for k in range(n) if sizes[k] >= min_patch_share * labels.size]
    if big:
        from scipy import ndimage

        centres = ndimage.center_of_mass(np.ones_like(labels), labels, big)
        for k, (ci, cj) in zip(big, centres):
            # Put the number on a cell of the patch itself (a centroid may lie outside it).
            cells = np.argwhere(labels == k)
            near = cells[np.argmin(((cells - (ci, cj)) ** 2).sum(axis=1))]
            ax.annotate(str(k), (float(x[near[0]]), float(y[near[1]])), ha="center", va="center",
                        fontsize=9, color="tab:red", fontweight="bold",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="tab:red", lw=0.6))
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    share = float((labels > 0).mean())
    ax.set_title(f"Connectivity map (SNR >= {th:g} dB): {100 * share:.1f} % connected,\n"
                 f"{n} patch{'es' if n != 1 else ''}, {len(big)} numbered "
                 f"(>= {100 * min_patch_share:g} % of W)", fontsize=10)
    return _save(fig, Path(path))


def plot_lambda(ds: Any, path: str | PathLike[str]) -> Path:
    """The predicted probability of connectivity lambda_bar (Eq. 7) with the learning samples."""
    ds = _as_dataset(ds)
    _require(ds, ["lambda_bar"])
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    fig = _figure((6.0, 5.0))
    ax = fig.add_subplot()
    im = ax.imshow(_map_xy(ds, "lambda_bar").T, origin="lower", extent=ext, cmap="magma",
                   vmin=0.0, vmax=1.0, interpolation="nearest")
    fig.colorbar(im, ax=ax, label="predicted probability of connectivity")
    _mark_samples(ax, _samples(ds))
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_title("Predicted connectivity (Eq. 7)")
    return _save(fig, Path(path))


def plot_lambda_learned(ds: Any, path: str | PathLike[str]) -> Path:
    """Online learning: each robot's last lambda-bar, the cells it had measured or received
    (green dots) and where its lambda-bar >= 0.5 disagrees with the true connectivity."""
    ds = _as_dataset(ds)
    _require(ds, ["lambda_bar", "lambda_bar_learned", "samples_robot", "snr_db"])
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    lam = np.asarray(ds["lambda_bar_learned"].transpose("robot", "x", "y").values)
    known = np.asarray(ds["samples_robot"].transpose("robot", "x", "y").values).astype(bool)
    C = _map_xy(ds, "snr_db") >= _threshold(ds)
    maps = [("initial model", _map_xy(ds, "lambda_bar"), None)]
    maps += [(f"robot {k + 1} at T", lam[k], known[k]) for k in range(lam.shape[0])]
    fig = _figure((4.6 * len(maps), 4.4))
    axes = fig.subplots(1, len(maps), squeeze=False)[0]
    xx, yy = np.meshgrid(x, y, indexing="ij")
    for ax, (title, m, cells) in zip(axes, maps):
        im = ax.imshow(m.T, origin="lower", extent=ext, cmap="magma", vmin=0.0, vmax=1.0,
                       interpolation="nearest")
        ax.contour(x, y, ((m >= 0.5) != C).T.astype(float), levels=[0.5], colors="tab:cyan",
                   linewidths=0.6)
        if cells is not None:
            ax.scatter(xx[cells], yy[cells], s=0.6, c="tab:green", linewidths=0, label="samples")
        agree = float(np.mean((m >= 0.5) == C))
        _mark_base(ax, _base(ds))
        _workspace_axes(ax, ext)
        n = "" if cells is None else f", {int(cells.sum())} samples"
        ax.set_title(f"{title}{n}\nagrees with C on {100 * agree:.1f} % (cyan: errors)", fontsize=9)
    fig.colorbar(im, ax=list(axes), label="lambda-bar", shrink=0.8)
    return _save(fig, Path(path))


def _mode_segments(pos: NDArray[np.float64], mode: NDArray[np.int64]) -> tuple[Any, list[str]]:
    """Segments between recorded positions, each coloured by the mode it was travelled in.

    A history row holds the mode after its step's motion and before the strategy reacts
    to that step's events, which is the mode the robot moved in during that step: the
    segment from row t to row t + 1 takes the mode of row t + 1.
    """
    segs = np.stack([pos[:-1], pos[1:]], axis=1)
    colors = [MODE_COLORS.get(int(m), "k") for m in mode[1:]]
    return segs, colors


def plot_trajectories(ds: Any, path: str | PathLike[str]) -> Path:
    """Trajectories over the true connectivity map, coloured by mode (the paper's Fig. 4).

    Empty circles mark the start positions, filled ones the final positions.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    ds = _as_dataset(ds)
    _require(ds, ["snr_db", "position", "mode"])
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    pos = np.asarray(ds["position"].transpose("time", "robot", "xy").values, dtype=np.float64)
    mode = np.asarray(ds["mode"].transpose("time", "robot").values).astype(np.int64)
    fig = _figure((7.6, 5.6))
    ax = fig.add_subplot()
    _draw_connectivity(ax, _map_xy(ds, "snr_db") >= th, ext)
    handles = []
    for r in range(pos.shape[1]):
        style = ROBOT_STYLES[r % len(ROBOT_STYLES)]
        if pos.shape[0] > 1:
            segs, colors = _mode_segments(pos[:, r], mode[:, r])
            ax.add_collection(LineCollection(segs, colors=colors, linewidths=1.6,
                                             linestyles=style, zorder=3))
        waiting = pos[mode[:, r] == 3, r]
        if len(waiting):
            ax.plot(waiting[:, 0], waiting[:, 1], ls="none", marker="s", ms=3,
                    color=MODE_COLORS[3], zorder=4)
        c0 = MODE_COLORS.get(int(mode[0, r]), "k")
        c1 = MODE_COLORS.get(int(mode[-1, r]), "k")
        ax.plot(*pos[0, r], marker="o", ms=9, mfc="none", mec=c0, mew=2.0, zorder=5)
        ax.plot(*pos[-1, r], marker="o", ms=9, mfc=c1, mec="k", mew=1.0, zorder=5)
        ax.annotate(str(r + 1), pos[0, r], xytext=(6, 6), textcoords="offset points",
                    color="tab:green", fontweight="bold", fontsize=9, zorder=6)
        handles.append(Line2D([], [], color="tab:gray", ls=style, label=f"robot {r + 1}"))
    present = sorted({int(m) for m in np.unique(mode)})
    handles += [Line2D([], [], color=MODE_COLORS.get(m, "k"), lw=2, label=MODE_NAMES.get(m, str(m)))
                for m in present]
    handles += [
        Line2D([], [], ls="none", marker="o", mfc="none", mec="k", label="start"),
        Line2D([], [], ls="none", marker="o", mfc="k", mec="k", label="end"),
    ]
    base = _base(ds)
    _mark_base(ax, base)
    if base is not None:
        handles.append(Line2D([], [], ls="none", marker="*", ms=10, mfc="gold", mec="k",
                              label="fusion center"))
    _workspace_axes(ax, ext)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
              frameon=False)
    ax.set_title(f"Trajectories over the connectivity map (SNR >= {th:g} dB)", fontsize=10)
    return _save(fig, Path(path))


def plot_mean_P(ds: Any, path: str | PathLike[str]) -> Path:
    """Pi(t)/|W| at the fusion center and the same over the true connected region C (Fig. 5)."""
    ds = _as_dataset(ds)
    _require(ds, ["mean_P"])
    t = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.variables else None
    mp = np.asarray(ds["mean_P"].values, dtype=np.float64)
    if t is None:
        t = np.arange(mp.size, dtype=np.float64)
    fig = _figure((6.0, 4.0))
    ax = fig.add_subplot()
    ax.plot(t, mp, color="k", lw=1.6, label="over the workspace W")
    if "mean_P_connected" in ds.variables:
        mc = np.asarray(ds["mean_P_connected"].values, dtype=np.float64)
        if np.isfinite(mc).any():
            ax.plot(t, mc, color="tab:blue", lw=1.6, ls="--", label="over the connected region C")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("spatial average of P(q, t)")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Spatial average of the estimation error variance (Fig. 5)", fontsize=10)
    return _save(fig, Path(path))


def plot_run(ds: Any, out_dir: str | PathLike[str]) -> list[Path]:
    """Write the figures of a saved run as PNG files in ``out_dir``.

    Parameters
    ----------
    ds : xarray.Dataset, Run or path
        The run dataset (``Run.dataset``), a Run, or the path of a saved run file.
    out_dir : path
        Directory for the figures; created if needed.

    Returns
    -------
    list of pathlib.Path
        ``field.png`` (Fig. 3), ``connectivity.png`` (Fig. 1 right), ``lambda_bar.png``,
        ``trajectories.png`` (Fig. 4), ``mean_P.png`` (Fig. 5) and, for a run with online
        learning, ``lambda_learned.png`` (:func:`plot_lambda_learned`).
    """
    ds = _as_dataset(ds)
    _require(ds, [*_RUN_MAPS, "position", "mode", "mean_P"])
    out = Path(out_dir)
    return [
        plot_field(ds, out / "field.png"),
        plot_connectivity(ds, out / "connectivity.png"),
        plot_lambda(ds, out / "lambda_bar.png"),
        plot_trajectories(ds, out / "trajectories.png"),
        plot_mean_P(ds, out / "mean_P.png"),
        *([plot_lambda_learned(ds, out / "lambda_learned.png")] if "lambda_bar_learned" in ds else []),
    ]


def animate_run(ds: Any, path: str | PathLike[str], fps: int = 10, max_frames: int = 150,
                trail: bool = True) -> Path:
    """Write an animated GIF of the robots moving over the connectivity map.

    Parameters
    ----------
    ds : xarray.Dataset, Run or path
        The run dataset.
    path : path
        Output ``.gif`` file.
    fps : int
        Frames per second.
    max_frames : int
        At most this many frames, evenly spaced over the recorded times.
    trail : bool
        Draw each robot's path so far.
    """
    from matplotlib.animation import PillowWriter

    ds = _as_dataset(ds)
    _require(ds, ["snr_db", "position", "mode"])
    if int(fps) < 1:
        raise ValueError(f"fps must be a positive integer, got {fps}")
    if int(max_frames) < 1:
        raise ValueError(f"max_frames must be a positive integer, got {max_frames}")
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    pos = np.asarray(ds["position"].transpose("time", "robot", "xy").values, dtype=np.float64)
    mode = np.asarray(ds["mode"].transpose("time", "robot").values).astype(np.int64)
    t = (np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.variables
         else np.arange(pos.shape[0], dtype=np.float64))
    frames = np.unique(np.linspace(0, pos.shape[0] - 1, min(int(max_frames), pos.shape[0])).round()
                       .astype(int))
    # A fixed layout: re-solving a constrained layout on every frame would dominate the cost.
    fig = _figure((5.0, 5.0), layout=None)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.1, top=0.93)
    _draw_connectivity(ax, _map_xy(ds, "snr_db") >= th, ext)
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    n = pos.shape[1]
    trails = [ax.plot([], [], lw=1.0, color="tab:cyan", ls=ROBOT_STYLES[r % 4])[0] for r in range(n)]
    dots = ax.scatter(pos[0, :, 0], pos[0, :, 1], s=50, edgecolors="k", zorder=5,
                      c=[MODE_COLORS.get(int(m), "k") for m in mode[0]])
    title = ax.set_title("")

    def draw(k: int) -> None:
        if trail:
            for r in range(n):
                trails[r].set_data(pos[: k + 1, r, 0], pos[: k + 1, r, 1])
        dots.set_offsets(pos[k])
        dots.set_facecolors([MODE_COLORS.get(int(m), "k") for m in mode[k]])
        title.set_text(f"t = {t[k]:.1f} s")

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = PillowWriter(fps=int(fps))
    with writer.saving(fig, str(path), dpi=80):
        for k in frames:
            draw(int(k))
            writer.grab_frame()
    return path


# ---------------------------------------------------------------------------- channel fit
def plot_fit(grid: Any, mean: Any, std: Any, lam: Any, samples: Any,
             path: str | PathLike[str], *, base: Any = None, threshold: float | None = None) -> Path:
    """One figure with the predicted SNR mean, its standard deviation and lambda_bar (Eqs. 4, 7).

    Parameters
    ----------
    grid : commfield.Grid
        The grid of the maps.
    mean, std, lam : (nx, ny) arrays
        Predicted SNR mean (dB), standard deviation (dB) and probability of connectivity.
    samples : (M, 2) array
        Positions of the SNR measurements, marked on every panel.
    path : path
        Output PNG file.
    base : (x, y), optional
        The fusion center, marked if given.
    threshold : float, optional
        The SNR threshold (dB) named in the lambda_bar panel's title.
    """
    shape = tuple(grid.shape)
    maps = []
    for name, m in (("mean", mean), ("std", std), ("lam", lam)):
        a = np.asarray(m, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name} must have the grid's shape {shape}, got {a.shape}")
        maps.append(a)
    pts = np.asarray(samples, dtype=np.float64).reshape(-1, 2)
    b = None if base is None else tuple(float(v) for v in np.asarray(base).reshape(2))
    ext = _extent(grid.x(), grid.y())
    fig = _figure((15.0, 4.6))
    axes = fig.subplots(1, 3)
    lam_title = "probability of connectivity" + (f" (SNR >= {threshold:g} dB)" if threshold
                                                 is not None else "")
    specs = [
        (maps[0], "viridis", None, None, "predicted SNR mean (dB)"),
        (maps[1], "cividis", 0.0, None, "predicted SNR std (dB)"),
        (maps[2], "magma", 0.0, 1.0, lam_title),
    ]
    for ax, (m, cmap, lo, hi, title) in zip(axes, specs):
        im = ax.imshow(m.T, origin="lower", extent=ext, cmap=cmap, vmin=lo, vmax=hi,
                       interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
        _mark_samples(ax, pts if len(pts) else None)
        _mark_base(ax, b)  # type: ignore[arg-type]
        _workspace_axes(ax, ext)
        ax.set_title(title, fontsize=10)
    axes[0].legend(loc="upper right", fontsize=7, framealpha=0.8)
    return _save(fig, Path(path))
