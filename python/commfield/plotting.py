"""Figures of a run and of a channel fit (matplotlib, no display needed).

Everything here draws on ``matplotlib.figure.Figure`` objects with an Agg canvas, so it
neither needs a screen nor changes pyplot's global backend. Import this module only when
figures are wanted: it pulls in matplotlib.

Every plot function draws into ``ax=`` when given (a sequence of axes for the figures of
several panels) and otherwise into a figure of its own. Without a ``path`` it returns
what it drew into (the Axes, or the array of them); with one it saves the figure there,
as PNG, PDF or SVG (``format=``, or the path's suffix) at ``dpi=``, and returns the path.
Files are written through :func:`commfield.files.atomic_write`: a figure is replaced
whole or not at all.

Maps in commfield are ``(nx, ny)`` arrays indexed ``[i, j]`` with ``i`` along x; they are
drawn transposed with the origin at the lower left, so the picture is the workspace as
seen from above. Tick labels are plain numbers (no offset such as "+4.6e6"), so that
projected coordinates read as they are.

Obstacles: every map takes ``obstacles=``: None (default) draws the run's
``obstacle_height`` when it has one, False draws none, and an :class:`commfield.Obstacles`
or an ``(nx, ny)`` array of heights draws those; obstacle cells are filled grey
(:data:`OBSTACLE_COLOR`) over the map. :func:`plot_environment` shows a real place: line
of sight, the predicted lambda-bar and the true connectivity side by side.

Colours: the line of a trajectory is coloured by the robot's mode (:data:`MODE_COLORS`);
each robot has its own colour too (:func:`robot_colors`, the same in every figure and in
the animation), drawn as a halo under its path, on its markers and its label.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .files import atomic_write, decode_netcdf

__all__ = [
    "FORMATS",
    "MODE_COLORS",
    "MODE_NAMES",
    "OBSTACLE_COLOR",
    "ROBOT_COLORS",
    "animate_run",
    "connected_patches",
    "plot_connectivity",
    "plot_environment",
    "plot_field",
    "plot_fit",
    "plot_lambda",
    "plot_lambda_learned",
    "plot_mean_P",
    "plot_run",
    "plot_trajectories",
    "robot_colors",
]

#: Line colour of each robot mode: 0 stopped, 1 gradient (Eq. 8), 2 go to q* (Eq. 13), 3 wait.
MODE_COLORS = {0: "#7f7f7f", 1: "#1f77b4", 2: "#ff7f0e", 3: "#d62728"}
MODE_NAMES = {0: "stopped", 1: "mode 1: gradient", 2: "mode 2: go to q*", 3: "mode 3: wait"}
#: Line style of each robot, cycling (the paper's Fig. 4 tells its two robots apart this way).
ROBOT_STYLES = ("--", "-", ":", "-.")
#: Colour of each robot, cycling: the qualitative ``tab10`` colours that no mode uses, then
#: ``Dark2``'s but its orange and yellow (too close to mode 2's orange). Eleven robots get
#: eleven colours; with the line styles, 44 robots are told apart.
ROBOT_COLORS = (
    "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
    "#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#a6761d",
)  # fmt: skip
#: Fill colour of obstacle cells (buildings) on every map.
OBSTACLE_COLOR = "#8c8c8c"
#: Colours of the line-of-sight panel of :func:`plot_environment`: LOS, NLOS.
LOS_COLORS = ("#fde68a", "#1e3a8a")
#: File formats the figures can be written in.
FORMATS = ("png", "pdf", "svg")

_RUN_MAPS = ("s", "snr_db", "lambda_bar")


def _figure(figsize: tuple[float, float], layout: Any = "constrained") -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def robot_colors(n: int) -> list[str]:
    """The colours of robots ``0 .. n - 1`` (:data:`ROBOT_COLORS`, cycling)."""
    return [ROBOT_COLORS[r % len(ROBOT_COLORS)] for r in range(int(n))]


def _as_dataset(ds: Any) -> Any:
    """A Dataset from a Dataset, a Run (``.dataset``) or the path of a saved run."""
    if hasattr(ds, "dataset"):
        return ds.dataset
    if isinstance(ds, (str, PathLike)):
        import xarray as xr

        return decode_netcdf(xr.load_dataset(ds, decode_times=False))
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
    return (
        float(x[0]) - hx / 2,
        float(x[-1]) + hx / 2,
        float(y[0]) - hy / 2,
        float(y[-1]) + hy / 2,
    )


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
        ax.plot(
            *base,
            marker="*",
            ms=14,
            mfc="gold",
            mec="k",
            mew=1.0,
            ls="none",
            label="fusion center",
            zorder=6,
        )


def _mark_samples(ax: Any, samples: NDArray[np.float64] | None) -> None:
    if samples is not None:
        ax.plot(
            samples[:, 0],
            samples[:, 1],
            ls="none",
            marker="o",
            ms=2.5,
            mfc="none",
            mec="magenta",
            mew=0.7,
            label=f"learning samples ({len(samples)})",
            zorder=5,
        )


def _obstacle_heights(
    ds: Any, obstacles: Any, shape: tuple[int, ...]
) -> NDArray[np.float64] | None:
    """The obstacle heights to draw (see the module docstring), checked against ``shape``."""
    if obstacles is False:
        return None
    if obstacles is None or obstacles is True:
        if ds is not None and "obstacle_height" in ds.variables:
            return _map_xy(ds, "obstacle_height")
        if obstacles is True:
            raise ValueError("obstacles=True but the run dataset has no obstacle_height")
        return None
    h = np.asarray(getattr(obstacles, "heights", obstacles), dtype=np.float64)
    if h.shape != tuple(shape):
        raise ValueError(
            f"obstacles must be None, False, a commfield.Obstacles or heights of the map's shape "
            f"{tuple(shape)}, got shape {h.shape}"
        )
    return h


def _draw_obstacles(
    ax: Any, heights: NDArray[np.float64] | None, extent: tuple[float, ...]
) -> bool:
    """Fill the obstacle cells grey over what is drawn; returns whether there were any."""
    if heights is None or not (heights > 0).any():
        return False
    from matplotlib.colors import ListedColormap

    ax.imshow(
        np.ma.masked_where(heights.T <= 0, np.ones_like(heights.T)),
        origin="lower",
        extent=extent,
        cmap=ListedColormap([OBSTACLE_COLOR]),
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
        zorder=2,
    )
    return True


def _obstacle_handle() -> Any:
    from matplotlib.patches import Patch

    return Patch(fc=OBSTACLE_COLOR, ec="k", lw=0.6, label="obstacles (buildings)")


def _workspace_axes(ax: Any, extent: tuple[float, float, float, float]) -> None:
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    # Projected coordinates (UTM: 4 649 776 m) read as they are, not as "+4.6497e6".
    ax.ticklabel_format(axis="both", style="plain", useOffset=False)


def connected_patches(
    snr_db: NDArray[np.float64], threshold: float
) -> tuple[NDArray[np.int32], int]:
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
    ax.imshow(
        connected.T.astype(float),
        origin="lower",
        extent=extent,
        cmap="gray",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )


def _connectivity_handles(th: float) -> list[Any]:
    """Legend entries of the connectivity background."""
    from matplotlib.patches import Patch

    return [
        Patch(fc="white", ec="k", lw=0.6, label=f"connected (SNR >= {th:g} dB)"),
        Patch(fc="black", ec="k", lw=0.6, label="not connected"),
    ]


def _base_handle() -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], ls="none", marker="*", ms=10, mfc="gold", mec="k", label="fusion center")


def _outside_legend(ax: Any, handles: list[Any]) -> None:
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False
    )


def _check_format(format: str | None, path: Path | None = None) -> str:
    """The file format: ``format`` if given, else the suffix of ``path``, else PNG."""
    fmt = format if format is not None else (path.suffix.lstrip(".").lower() if path else "")
    fmt = fmt or "png"
    if fmt not in FORMATS:
        what = f"format {format!r}" if format is not None else f"the suffix of {str(path)!r}"
        raise ValueError(f"{what} is not a figure format; use one of {', '.join(FORMATS)}")
    return fmt


def _check_dpi(dpi: float | None) -> float | None:
    if dpi is None:
        return None
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not 1 <= dpi <= 2400:
        raise ValueError(f"dpi must be a number in [1, 2400], got {dpi!r}")
    return float(dpi)


def _save(fig: Any, path: Path, format: str | None = None, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` whole or not at all (``dpi`` None: the figure's own)."""
    fmt = _check_format(format, path)
    res = _check_dpi(dpi) or fig.dpi
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=res, format=fmt))


def _axes(ax: Any, figsize: tuple[float, float]) -> Any:
    """``ax``, or the axes of a new figure of ``figsize``."""
    if ax is not None:
        return ax
    return _figure(figsize).add_subplot()


def _panels(ax: Any, n: int, figsize: tuple[float, float]) -> Any:
    """``n`` axes in a row: the given sequence ``ax`` (checked), or those of a new figure."""
    if ax is None:
        return _figure(figsize).subplots(1, n, squeeze=False)[0]
    axes = np.asarray(ax, dtype=object).reshape(-1)
    if axes.size != n:
        raise ValueError(f"this figure has {n} panels: ax must be {n} axes, got {axes.size}")
    return axes


def _finish(
    ax: Any, path: str | PathLike[str] | None, format: str | None, dpi: float | None
) -> Any:
    """What a plot function returns: ``ax`` without a path, the saved path with one."""
    if path is None:
        return ax
    first = np.asarray(ax, dtype=object).reshape(-1)[0]
    return _save(first.figure, Path(path), format, dpi)


# ---------------------------------------------------------------------------- run figures
def plot_field(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """The field s(q) (the paper's Fig. 3).

    Parameters
    ----------
    ds : xarray.Dataset, Run or path
        The run.
    path : path, optional
        Where to save the figure; without one the axes are returned.
    obstacles : None, False, Obstacles or array, optional
        The obstacles drawn grey: None, the run's ``obstacle_height`` if it has one; False,
        none; or these heights.
    ax : matplotlib Axes, optional
        Draw into these axes (its figure is the one saved); default: a new figure.
    format : {"png", "pdf", "svg"}, optional
        File format; default: the path's suffix.
    dpi : float, optional
        Resolution of the file; default: the figure's (100).

    Returns
    -------
    matplotlib Axes or pathlib.Path
        The axes drawn into, or ``path`` when one is given.
    """
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["s"])
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    ax = _axes(ax, (6.0, 5.0))
    im = ax.imshow(
        _map_xy(ds, "s").T, origin="lower", extent=ext, cmap="viridis", interpolation="nearest"
    )
    ax.figure.colorbar(im, ax=ax, label="s(q)")
    _draw_obstacles(ax, _obstacle_heights(ds, obstacles, im.get_array().T.shape), ext)
    _workspace_axes(ax, ext)
    ax.set_title("Field s(q)")
    return _finish(ax, path, format, dpi)


def _number_patches(
    ax: Any, labels: NDArray[np.int32], n: int, x: Any, y: Any, min_share: float
) -> list[int]:
    """Write its number on every patch covering at least ``min_share`` of the workspace."""
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    big = [k + 1 for k in range(n) if sizes[k] >= min_share * labels.size]
    if not big:
        return big
    from scipy import ndimage

    centres = ndimage.center_of_mass(np.ones_like(labels), labels, big)
    for k, (ci, cj) in zip(big, centres):
        # Put the number on a cell of the patch itself (a centroid may lie outside it).
        cells = np.argwhere(labels == k)
        near = cells[np.argmin(((cells - (ci, cj)) ** 2).sum(axis=1))]
        ax.annotate(
            str(k),
            (float(x[near[0]]), float(y[near[1]])),
            ha="center",
            va="center",
            fontsize=9,
            color="tab:red",
            fontweight="bold",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "tab:red", "lw": 0.6},
        )
    return big


def plot_connectivity(
    ds: Any,
    path: str | PathLike[str] | None = None,
    min_patch_share: float = 0.005,
    *,
    samples: bool = False,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """The true connectivity map with its connected patches numbered (the paper's Fig. 1, right).

    Connected cells are white, disconnected ones black. Patches are numbered by decreasing
    area; only those covering at least ``min_patch_share`` of the workspace get a number
    (shadowing leaves many specks of a few cells). With ``samples`` the learning samples
    are marked too. The legend names what is drawn: connected, not connected, the patch
    numbers, the fusion center and the samples. ``path``, ``obstacles``, ``ax``,
    ``format``, ``dpi`` and the return value: as :func:`plot_field`.
    """
    from matplotlib.lines import Line2D

    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["snr_db"])
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    labels, n = connected_patches(_map_xy(ds, "snr_db"), th)
    ax = _axes(ax, (7.6, 5.4))
    _draw_connectivity(ax, labels > 0, ext)
    drew = _draw_obstacles(ax, _obstacle_heights(ds, obstacles, labels.shape), ext)
    big = _number_patches(ax, labels, n, x, y, min_patch_share)
    handles = _connectivity_handles(th) + ([_obstacle_handle()] if drew else [])
    if big:
        handles.append(
            Line2D([], [], ls="none", marker="s", ms=8, mfc="white", mec="tab:red",
                   label="patch number (by area)")
        )  # fmt: skip
    if samples and _samples(ds) is not None:
        _mark_samples(ax, _samples(ds))
        handles.append(ax.get_lines()[-1])
    base = _base(ds)
    _mark_base(ax, base)
    if base is not None:
        handles.append(_base_handle())
    _workspace_axes(ax, ext)
    _outside_legend(ax, handles)
    share = float((labels > 0).mean())
    ax.set_title(
        f"Connectivity map (SNR >= {th:g} dB): {100 * share:.1f} % connected,\n"
        f"{n} patch{'es' if n != 1 else ''}, {len(big)} numbered "
        f"(>= {100 * min_patch_share:g} % of W)",
        fontsize=10,
    )
    return _finish(ax, path, format, dpi)


def plot_lambda(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """The predicted probability of connectivity lambda_bar (Eq. 7) with the learning samples.

    ``path``, ``obstacles``, ``ax``, ``format``, ``dpi`` and the return value: as
    :func:`plot_field`.
    """
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["lambda_bar"])
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    ax = _axes(ax, (6.0, 5.0))
    im = ax.imshow(
        _map_xy(ds, "lambda_bar").T,
        origin="lower",
        extent=ext,
        cmap="magma",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    ax.figure.colorbar(im, ax=ax, label="predicted probability of connectivity")
    _draw_obstacles(ax, _obstacle_heights(ds, obstacles, im.get_array().T.shape), ext)
    _mark_samples(ax, _samples(ds))
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_title("Predicted connectivity (Eq. 7)")
    return _finish(ax, path, format, dpi)


def _learned_panel(
    ax: Any,
    ds: Any,
    m: NDArray[np.float64],
    cells: Any,
    C: Any,
    title: str,
    color: str,
    heights: NDArray[np.float64] | None = None,
) -> Any:
    """One panel of :func:`plot_lambda_learned`; returns its image."""
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    im = ax.imshow(
        m.T, origin="lower", extent=ext, cmap="magma", vmin=0.0, vmax=1.0, interpolation="nearest"
    )
    ax.contour(
        x, y, ((m >= 0.5) != C).T.astype(float), levels=[0.5], colors="tab:cyan", linewidths=0.6
    )
    _draw_obstacles(ax, heights, ext)
    if cells is not None:
        xx, yy = np.meshgrid(x, y, indexing="ij")
        ax.scatter(xx[cells], yy[cells], s=0.6, c="tab:green", linewidths=0, label="samples")
    agree = float(np.mean((m >= 0.5) == C))
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    n = "" if cells is None else f", {int(cells.sum())} samples"
    ax.set_title(
        f"{title}{n}\nagrees with C on {100 * agree:.1f} % (cyan: errors)", fontsize=9, color=color
    )
    return im


def plot_lambda_learned(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """Online learning: each robot's last lambda-bar, the cells it had measured or received
    (green dots) and where its lambda-bar >= 0.5 disagrees with the true connectivity.

    One panel for the initial model and one per robot (titled in the robot's colour):
    ``ax`` is a sequence of that many axes. ``path``, ``format``, ``dpi`` and the return
    value (the array of axes without a path), ``obstacles``: as :func:`plot_field`.
    """
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["lambda_bar", "lambda_bar_learned", "samples_robot", "snr_db"])
    lam = np.asarray(ds["lambda_bar_learned"].transpose("robot", "x", "y").values)
    known = np.asarray(ds["samples_robot"].transpose("robot", "x", "y").values).astype(bool)
    C = _map_xy(ds, "snr_db") >= _threshold(ds)
    colors = ["k", *robot_colors(lam.shape[0])]
    maps = [("initial model", _map_xy(ds, "lambda_bar"), None)]
    maps += [(f"robot {k + 1} at T", lam[k], known[k]) for k in range(lam.shape[0])]
    axes = _panels(ax, len(maps), (4.6 * len(maps), 4.4))
    heights = _obstacle_heights(ds, obstacles, C.shape)
    for a, (title, m, cells), color in zip(axes, maps, colors):
        im = _learned_panel(a, ds, m, cells, C, title, color, heights)
    axes[0].figure.colorbar(im, ax=list(axes), label="lambda-bar", shrink=0.8)
    return _finish(axes, path, format, dpi)


def _mode_segments(pos: NDArray[np.float64], mode: NDArray[np.int64]) -> tuple[Any, list[str]]:
    """Segments between recorded positions, each coloured by the mode it was travelled in.

    A history row holds the mode after its step's motion and before the strategy reacts
    to that step's events, which is the mode the robot moved in during that step: the
    segment from row t to row t + 1 takes the mode of row t + 1.
    """
    segs = np.stack([pos[:-1], pos[1:]], axis=1)
    colors = [MODE_COLORS.get(int(m), "k") for m in mode[1:]]
    return segs, colors


def _draw_robot(ax: Any, r: int, pos: NDArray[np.float64], mode: NDArray[np.int64]) -> Any:
    """Robot ``r``'s path (mode colours over a halo of its own colour), its start (empty
    circle) and end (filled with its last mode's colour) and its number; returns its
    legend entry."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    style = ROBOT_STYLES[r % len(ROBOT_STYLES)]
    color = robot_colors(r + 1)[r]
    if pos.shape[0] > 1:
        segs, colors = _mode_segments(pos, mode)
        ax.add_collection(
            LineCollection(segs, colors=color, linewidths=4.5, alpha=0.45, zorder=2.5)
        )
        ax.add_collection(
            LineCollection(segs, colors=colors, linewidths=1.6, linestyles=style, zorder=3)
        )
    waiting = pos[mode == 3]
    if len(waiting):
        ax.plot(waiting[:, 0], waiting[:, 1], ls="none", marker="s", ms=3, color=MODE_COLORS[3],
                zorder=4)  # fmt: skip
    c1 = MODE_COLORS.get(int(mode[-1]), "k")
    ax.plot(*pos[0], marker="o", ms=9, mfc="none", mec=color, mew=2.0, zorder=5)
    ax.plot(*pos[-1], marker="o", ms=9, mfc=c1, mec=color, mew=2.0, zorder=5)
    ax.annotate(str(r + 1), pos[0], xytext=(6, 6), textcoords="offset points", color=color,
                fontweight="bold", fontsize=9, zorder=6)  # fmt: skip
    return Line2D([], [], color=color, lw=4.5, alpha=0.6, label=f"robot {r + 1}")


def _trajectory_handles(present: list[int], base: Any) -> list[Any]:
    from matplotlib.lines import Line2D

    handles: list[Any] = [
        Line2D([], [], color=MODE_COLORS.get(m, "k"), lw=2, label=MODE_NAMES.get(m, str(m)))
        for m in present
    ]
    handles += [
        Line2D([], [], ls="none", marker="o", mfc="none", mec="k", label="start"),
        Line2D([], [], ls="none", marker="o", mfc="k", mec="k", label="end"),
    ]
    return handles + ([_base_handle()] if base is not None else [])


def plot_trajectories(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """Trajectories over the true connectivity map, coloured by mode (the paper's Fig. 4).

    Each robot's path is drawn in the colours of its modes over a halo of the robot's own
    colour (:func:`robot_colors`); empty circles mark the start positions, filled ones the
    final positions. ``path``, ``obstacles``, ``ax``, ``format``, ``dpi`` and the return
    value: as :func:`plot_field`.
    """
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["snr_db", "position", "mode"])
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    pos = np.asarray(ds["position"].transpose("time", "robot", "xy").values, dtype=np.float64)
    mode = np.asarray(ds["mode"].transpose("time", "robot").values).astype(np.int64)
    ax = _axes(ax, (7.6, 5.6))
    C = _map_xy(ds, "snr_db") >= th
    _draw_connectivity(ax, C, ext)
    drew = _draw_obstacles(ax, _obstacle_heights(ds, obstacles, C.shape), ext)
    handles = [_draw_robot(ax, r, pos[:, r], mode[:, r]) for r in range(pos.shape[1])]
    base = _base(ds)
    _mark_base(ax, base)
    present = sorted({int(m) for m in np.unique(mode)})
    handles += _trajectory_handles(present, base) + _connectivity_handles(th)
    handles += [_obstacle_handle()] if drew else []
    _workspace_axes(ax, ext)
    _outside_legend(ax, handles)
    ax.set_title(f"Trajectories over the connectivity map (SNR >= {th:g} dB)", fontsize=10)
    return _finish(ax, path, format, dpi)


def _line_of_sight(ds: Any, heights: NDArray[np.float64]) -> NDArray[np.bool_]:
    """The run's ``line_of_sight``, or one computed from the heights and the base attributes."""
    if "line_of_sight" in ds.variables:
        return np.asarray(ds["line_of_sight"].transpose("x", "y").values).astype(bool)
    from .grid import Grid
    from .obstacles import Obstacles

    base = _base(ds)
    if base is None:
        raise ValueError(
            "run dataset has neither line_of_sight nor a base attribute to compute it from"
        )
    x, y = np.asarray(ds["x"].values), np.asarray(ds["y"].values)
    cell = float(x[1] - x[0])
    grid = Grid(
        size=(x.size * cell, y.size * cell), cell=cell, origin=(x[0] - cell / 2, y[0] - cell / 2)
    )
    obs = Obstacles(grid, heights, float(ds.attrs.get("antenna_height", 1.5)))
    return obs.geometry(base, float(ds.attrs.get("base_height", 0.0))).los


def plot_environment(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """A real place: line of sight, the predicted lambda-bar and the true connectivity.

    Three panels over the run's buildings (grey): the free cells the base antenna sees
    (LOS) or not (NLOS); the predicted probability of connectivity lambda-bar (Eq. 7)
    with the learning samples; the true connectivity (SNR >= threshold, white) with the
    contour where lambda-bar = 0.5. The titles give the LOS share and the agreement of
    "lambda-bar >= 0.5" with the true connectivity over the free cells. The run must have
    ``obstacle_height`` (and ``line_of_sight``, or the base and ``base_height`` attributes
    to compute it). ``ax`` is a sequence of three axes; ``path``, ``format``, ``dpi`` and
    the return value (the axes without a path): as :func:`plot_field`.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["obstacle_height", "lambda_bar", "snr_db"])
    th = _threshold(ds)
    x, y = ds["x"].values, ds["y"].values
    ext = _extent(x, y)
    heights = _map_xy(ds, "obstacle_height")
    free = heights <= 0
    los = _line_of_sight(ds, heights)
    lam = _map_xy(ds, "lambda_bar")
    C = _map_xy(ds, "snr_db") >= th
    n_free = max(int(free.sum()), 1)
    agree = float(((lam >= 0.5) == C)[free].sum()) / n_free
    axes = _panels(ax, 3, (17.0, 5.4))
    base = _base(ds)

    a = axes[0]
    a.imshow(los.T.astype(float), origin="lower", extent=ext, interpolation="nearest",
             cmap=ListedColormap([LOS_COLORS[1], LOS_COLORS[0]]), vmin=0.0, vmax=1.0)  # fmt: skip
    _draw_obstacles(a, heights, ext)
    _mark_base(a, base)
    _workspace_axes(a, ext)
    a.set_title(
        f"Line of sight from the base antenna: {100 * float(los[free].sum()) / n_free:.1f} % "
        "of the free cells",
        fontsize=10,
    )
    a.legend(
        handles=[
            Patch(fc=LOS_COLORS[0], ec="k", lw=0.6, label="LOS"),
            Patch(fc=LOS_COLORS[1], ec="k", lw=0.6, label="NLOS"),
            _obstacle_handle(),
            *([_base_handle()] if base is not None else []),
        ],
        loc="upper right",
        fontsize=7,
        framealpha=0.85,
    )

    a = axes[1]
    im = a.imshow(np.where(free, lam, np.nan).T, origin="lower", extent=ext, cmap="magma",
                  vmin=0.0, vmax=1.0, interpolation="nearest")  # fmt: skip
    a.figure.colorbar(im, ax=a, fraction=0.046, pad=0.03, label="lambda-bar")
    _draw_obstacles(a, heights, ext)
    _mark_samples(a, _samples(ds))
    _mark_base(a, base)
    _workspace_axes(a, ext)
    a.set_title("Predicted connectivity lambda-bar (Eq. 7)", fontsize=10)

    a = axes[2]
    _draw_connectivity(a, C, ext)
    a.contour(x, y, lam.T, levels=[0.5], colors="tab:cyan", linewidths=0.8, zorder=3)
    _draw_obstacles(a, heights, ext)
    _mark_base(a, base)
    _workspace_axes(a, ext)
    a.set_title(
        f"True connectivity (SNR >= {th:g} dB), cyan: lambda-bar = 0.5;\n"
        f"lambda-bar >= 0.5 agrees on {100 * agree:.1f} % of the free cells",
        fontsize=10,
    )
    return _finish(axes, path, format, dpi)


def plot_mean_P(
    ds: Any,
    path: str | PathLike[str] | None = None,
    *,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """Pi(t)/|W| at the fusion center and the same over the true connected region C (Fig. 5).

    ``path``, ``ax``, ``format``, ``dpi`` and the return value: as :func:`plot_field`.
    """
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, ["mean_P"])
    t = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.variables else None
    mp = np.asarray(ds["mean_P"].values, dtype=np.float64)
    if t is None:
        t = np.arange(mp.size, dtype=np.float64)
    ax = _axes(ax, (6.0, 4.0))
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
    return _finish(ax, path, format, dpi)


def plot_run(
    ds: Any, out_dir: str | PathLike[str], *, format: str = "png", dpi: float | None = None
) -> list[Path]:
    """Write the figures of a saved run in ``out_dir``.

    Parameters
    ----------
    ds : xarray.Dataset, Run or path
        The run dataset (``Run.dataset``), a Run, or the path of a saved run file.
    out_dir : path
        Directory for the figures; created if needed.
    format : {"png", "pdf", "svg"}
        File format (and suffix) of the figures.
    dpi : float, optional
        Resolution; default: the figures' own (100).

    Returns
    -------
    list of pathlib.Path
        ``field`` (Fig. 3), ``connectivity`` (Fig. 1 right), ``lambda_bar``,
        ``trajectories`` (Fig. 4), ``mean_P`` (Fig. 5), for a run with online
        learning ``lambda_learned`` (:func:`plot_lambda_learned`) and for a run with
        obstacles ``environment`` (:func:`plot_environment`), each ``.<format>``. The
        maps draw the run's obstacles.
    """
    fmt = _check_format(format)
    _check_dpi(dpi)
    ds = _as_dataset(ds)
    _require(ds, [*_RUN_MAPS, "position", "mode", "mean_P"])
    out = Path(out_dir)
    figures: list[tuple[str, Callable[..., Any]]] = [
        ("field", plot_field),
        ("connectivity", plot_connectivity),
        ("lambda_bar", plot_lambda),
        ("trajectories", plot_trajectories),
        ("mean_P", plot_mean_P),
    ]
    if "lambda_bar_learned" in ds:
        figures.append(("lambda_learned", plot_lambda_learned))
    if "obstacle_height" in ds:
        figures.append(("environment", plot_environment))
    return [f(ds, out / f"{name}.{fmt}", format=fmt, dpi=dpi) for name, f in figures]


def _frames(pos: NDArray[np.float64], max_frames: int) -> NDArray[np.int64]:
    n = min(int(max_frames), pos.shape[0])
    return np.unique(np.linspace(0, pos.shape[0] - 1, n).round().astype(np.int64))


def _write_gif(fig: Any, draw: Callable[[int], None], frames: Any, fps: int, dpi: float) -> Any:
    """A writer for :func:`atomic_write`: the frames as an animated GIF (Pillow)."""
    from io import BytesIO

    from PIL import Image

    w, h = (int(v) for v in np.asarray(fig.get_size_inches()) * dpi)

    def write(tmp: Path) -> None:
        images = []
        for k in frames:
            draw(int(k))
            buf = BytesIO()
            fig.savefig(buf, format="rgba", dpi=dpi)
            images.append(Image.frombuffer("RGBA", (w, h), buf.getvalue(), "raw", "RGBA", 0, 1)
                          .convert("RGB"))  # fmt: skip
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(1000 / fps), loop=0)  # fmt: skip

    return write


def animate_run(
    ds: Any,
    path: str | PathLike[str],
    fps: int = 10,
    max_frames: int = 150,
    trail: bool = True,
    *,
    obstacles: Any = None,
    dpi: float = 80,
) -> Path:
    """Write an animated GIF of the robots moving over the connectivity map.

    Each robot's trail and the ring of its dot are in the robot's colour (as in the
    figures, :func:`robot_colors`); the dot is filled with the colour of its mode.

    Parameters
    ----------
    ds : xarray.Dataset, Run or path
        The run dataset.
    path : path
        Output ``.gif`` file (written whole or not at all).
    fps : int
        Frames per second.
    max_frames : int
        At most this many frames, evenly spaced over the recorded times.
    trail : bool
        Draw each robot's path so far.
    obstacles : None, False, Obstacles or array, optional
        As :func:`plot_field`.
    dpi : float
        Resolution of the frames.
    """
    from matplotlib.lines import Line2D

    ds = _as_dataset(ds)
    _require(ds, ["snr_db", "position", "mode"])
    if int(fps) < 1:
        raise ValueError(f"fps must be a positive integer, got {fps}")
    if int(max_frames) < 1:
        raise ValueError(f"max_frames must be a positive integer, got {max_frames}")
    res = _check_dpi(dpi) or 80.0
    th = _threshold(ds)
    ext = _extent(ds["x"].values, ds["y"].values)
    pos = np.asarray(ds["position"].transpose("time", "robot", "xy").values, dtype=np.float64)
    mode = np.asarray(ds["mode"].transpose("time", "robot").values).astype(np.int64)
    t = (np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.variables
         else np.arange(pos.shape[0], dtype=np.float64))  # fmt: skip
    # A fixed layout: re-solving a constrained layout on every frame would dominate the cost.
    fig = _figure((5.0, 5.0), layout=None)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.1, top=0.93)
    C = _map_xy(ds, "snr_db") >= th
    _draw_connectivity(ax, C, ext)
    _draw_obstacles(ax, _obstacle_heights(ds, obstacles, C.shape), ext)
    _mark_base(ax, _base(ds))
    _workspace_axes(ax, ext)
    n = pos.shape[1]
    colors = robot_colors(n)
    trails = [ax.plot([], [], lw=1.2, color=colors[r], ls=ROBOT_STYLES[r % 4])[0] for r in range(n)]
    dots = ax.scatter(pos[0, :, 0], pos[0, :, 1], s=60, edgecolors=colors, linewidths=2.0,
                      zorder=5, c=[MODE_COLORS.get(int(m), "k") for m in mode[0]])  # fmt: skip
    ax.legend(handles=[Line2D([], [], color=c, lw=2, label=f"robot {r + 1}")
                       for r, c in enumerate(colors)], loc="upper right", fontsize=7,
              framealpha=0.8)  # fmt: skip
    title = ax.set_title("")

    def draw(k: int) -> None:
        if trail:
            for r in range(n):
                trails[r].set_data(pos[: k + 1, r, 0], pos[: k + 1, r, 1])
        dots.set_offsets(pos[k])
        dots.set_facecolors([MODE_COLORS.get(int(m), "k") for m in mode[k]])
        title.set_text(f"t = {t[k]:.1f} s")

    return atomic_write(Path(path), _write_gif(fig, draw, _frames(pos, max_frames), int(fps), res))


# ---------------------------------------------------------------------------- channel fit
def _fit_maps(grid: Any, mean: Any, std: Any, lam: Any) -> list[NDArray[np.float64]]:
    shape = tuple(grid.shape)
    maps = []
    for name, m in (("mean", mean), ("std", std), ("lam", lam)):
        a = np.asarray(m, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name} must have the grid's shape {shape}, got {a.shape}")
        maps.append(a)
    return maps


def plot_fit(
    grid: Any,
    mean: Any,
    std: Any,
    lam: Any,
    samples: Any,
    path: str | PathLike[str] | None = None,
    *,
    base: Any = None,
    threshold: float | None = None,
    obstacles: Any = None,
    ax: Any = None,
    format: str | None = None,
    dpi: float | None = None,
) -> Any:
    """One figure with the predicted SNR mean, its standard deviation and lambda_bar (Eqs. 4, 7).

    Parameters
    ----------
    grid : commfield.Grid
        The grid of the maps.
    mean, std, lam : (nx, ny) arrays
        Predicted SNR mean (dB), standard deviation (dB) and probability of connectivity.
    samples : (M, 2) array
        Positions of the SNR measurements, marked on every panel.
    path : path, optional
        Output file; without one the three axes are returned.
    base : (x, y), optional
        The fusion center, marked if given.
    threshold : float, optional
        The SNR threshold (dB) named in the lambda_bar panel's title.
    obstacles : commfield.Obstacles or (nx, ny) array, optional
        Obstacle heights, drawn grey on every panel.
    ax : sequence of 3 matplotlib Axes, optional
        Draw the three panels into these; default: a new figure.
    format, dpi
        As :func:`plot_field`.
    """
    _check_dpi(dpi)
    maps = _fit_maps(grid, mean, std, lam)
    pts = np.asarray(samples, dtype=np.float64).reshape(-1, 2)
    b = None if base is None else tuple(float(v) for v in np.asarray(base).reshape(2))
    ext = _extent(grid.x(), grid.y())
    heights = None if obstacles is None else _obstacle_heights(None, obstacles, tuple(grid.shape))
    axes = _panels(ax, 3, (15.0, 4.6))
    th = f" (SNR >= {threshold:g} dB)" if threshold is not None else ""
    specs = [
        (maps[0], "viridis", None, None, "predicted SNR mean (dB)"),
        (maps[1], "cividis", 0.0, None, "predicted SNR std (dB)"),
        (maps[2], "magma", 0.0, 1.0, "probability of connectivity" + th),
    ]
    for a, (m, cmap, lo, hi, title) in zip(axes, specs):
        im = a.imshow(
            m.T, origin="lower", extent=ext, cmap=cmap, vmin=lo, vmax=hi, interpolation="nearest"
        )
        a.figure.colorbar(im, ax=a, fraction=0.046, pad=0.03)
        _draw_obstacles(a, heights, ext)
        _mark_samples(a, pts if len(pts) else None)
        _mark_base(a, b)  # type: ignore[arg-type]
        _workspace_axes(a, ext)
        a.set_title(title, fontsize=10)
    if axes[0].get_legend_handles_labels()[0]:  # samples or a base to name
        axes[0].legend(loc="upper right", fontsize=7, framealpha=0.8)
    return _finish(axes, path, format, dpi)
