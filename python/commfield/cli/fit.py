"""The ``fit`` command: learn the channel from SNR measurements and map it.

``add_parsers(subparsers)`` adds it to the main parser; it writes ``DIR/fit.nc`` (the
predicted mean, standard deviation and connectivity maps with the fit) and
``DIR/fit.png``.
"""

from __future__ import annotations

import argparse
import functools
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_parsers", "cmd_fit"]

_UNITS = {"K_PL": "dB", "n_PL": "", "zeta2": "dB^2", "beta": "m", "omega2": "dB^2"}


def _pair(text: str) -> tuple[float, float]:
    """``X,Y`` as two floats."""
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}") from None
    return a, b


def _region(text: str) -> tuple[float, float, float, float]:
    """``XMIN,XMAX,YMIN,YMAX`` as four floats with min < max."""
    try:
        v = tuple(float(t) for t in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 4 or not (v[0] < v[1] and v[2] < v[3]):
        raise argparse.ArgumentTypeError(
            f"expected XMIN,XMAX,YMIN,YMAX with min < max, got {text!r}"
        )
    return (v[0], v[1], v[2], v[3])


_COVARIATE_UNITS = {
    "nlos": "dB",
    "nlos_log_distance": "",
    "diffraction_db": "",
    "obstructed_length": "dB/m",
    "crossings": "dB",
}


def _covariates(text: str) -> tuple[str, ...]:
    """``a,b,c`` as a tuple of covariate names (checked by the model)."""
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected covariate names a,b,..., got {text!r}")
    return names


def _print_fit(model: Any, n: int, source: Path, caught: list[Any]) -> None:
    """The fitted parameters with their standard errors, the likelihood and any notes."""
    rep = model.report_
    p = model.params_.to_dict()
    covariates = model._fit_settings.covariates
    p.update(zip(covariates, model.params_.trend))
    units = {**_UNITS, **_COVARIATE_UNITS}
    print(f"channel fit ({rep.method}) from {n} samples in {source}")
    width = max(10, *(len(c) + 2 for c in covariates)) if covariates else 10
    print(f"  {'parameter':<{width}}{'estimate':>12}{'std. error':>14}  unit")
    for k in model._fit_settings.param_names:
        se = rep.stderr[k]
        se_s = f"{se:14.4g}" if np.isfinite(se) else f"{'-':>14}"
        print(f"  {k:<{width}}{p[k]:12.4g}{se_s}  {units[k]}")
    print(
        f"  log-likelihood {rep.log_likelihood:.4f}, {rep.n_evaluations} evaluations, "
        f"converged: {rep.converged}"
    )
    for w in caught:
        print(f"  note: {w.message}")


GEOTIFF_MAPS = ("mean", "std", "lambda_bar")


def _to_raster(da: Any, path: Path) -> None:
    da.rio.to_raster(path, driver="GTiff")


def write_geotiffs(ds: Any, out: Path, crs: str | None) -> list[Path]:
    """``out/fit_<map>.tif`` for the mean, std and lambda-bar maps (one band each, north up,
    float32 metres of the local frame; the CRS when the survey had one), for GIS users."""
    try:
        import rioxarray  # noqa: F401  (registers the .rio accessor)
    except ImportError:
        raise ImportError("--geotiff needs rioxarray: pip install 'commfield[gis]'") from None
    from ..files import atomic_write

    paths = []
    for name in GEOTIFF_MAPS:
        da = ds[name].astype(np.float32).transpose("y", "x").sortby("y", ascending=False)
        da = da.rio.set_spatial_dims(x_dim="x", y_dim="y")
        if crs is not None:
            da = da.rio.write_crs(crs)
        path = out / f"fit_{name}.tif"
        atomic_write(path, functools.partial(_to_raster, da))
        paths.append(path)
    return paths


def cmd_fit(args: argparse.Namespace) -> int:
    """``commfield fit``: fit, print the parameters, write the maps and their figure."""
    from ..budget import plan_map
    from ..files import write_netcdf
    from ..grid import Grid
    from ..model import BoundWarning, ChannelModel
    from ..plotting import plot_fit
    from ..survey import survey_from_args

    survey = survey_from_args(args)
    X, y = survey.X, survey.y
    for line in survey.summary():
        print(line)
    obstacles = _obstacles(args)
    cell, region = args.cell, args.region
    if obstacles is not None:
        # The maps are on the obstacle raster's grid: the covariates exist only there.
        if region is not None or cell is not None:
            raise ValueError(
                "--obstacles puts the maps on the raster's grid; leave out --cell and --extent"
            )
        cell, region = obstacles.grid.cell, obstacles.grid.extent
    # The map's size is checked before anything is fitted or allocated.
    plan = plan_map(X, survey.base, 0.5 if cell is None else cell, region, args.max_cells)
    extra: dict[str, Any] = {}
    if obstacles is not None:
        extra = dict(obstacles=obstacles, covariates=args.covariates, frequency=args.frequency)
    model = ChannelModel(
        base=survey.base, base_height=args.base_height, method=args.method, **extra
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BoundWarning)
        model.fit(X, y)
    _print_fit(model, len(y), args.measurements, caught)

    grid = Grid(size=plan.size, cell=plan.cell, origin=plan.origin)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nc = out / "fit.nc"
    ds = model.to_dataset(grid, args.threshold, crs=survey.crs_wkt)
    if obstacles is not None:
        ds.attrs["obstacles_file"] = str(args.obstacles)
    write_netcdf(ds, nc)
    mean, std, lam = (ds[v].values for v in ("mean", "std", "lambda_bar"))
    fig = plot_fit(
        grid,
        mean,
        std,
        lam,
        X,
        out / f"fit.{args.format}",
        base=model.base,
        threshold=args.threshold,
        format=args.format,
        dpi=args.dpi,
    )
    written = [nc, fig]
    if args.geotiff:
        written += write_geotiffs(ds, out, survey.crs_wkt)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _obstacles(args: argparse.Namespace) -> Any:
    """The obstacle map of ``--obstacles`` (None without it); ``--covariates`` and
    ``--frequency`` need it."""
    from ..obstacles import Obstacles

    if args.obstacles is None:
        if args.covariates is not None:
            raise ValueError("--covariates needs --obstacles FILE")
        return None
    return Obstacles.from_raster(args.obstacles, antenna_height=args.antenna_height)


def add_parsers(subparsers: Any) -> None:
    """Add ``fit`` to an ``argparse`` subparsers object.

    Long (about 65 lines) but flat: one declaration per option, read top to bottom as the
    command's ``--help``.
    """
    from ..budget import add_budget_arguments
    from ..survey import add_survey_arguments
    from .figures import add_figure_arguments

    fit = subparsers.add_parser(
        "fit",
        help="learn the channel from SNR measurements and map it",
        description="Learn the channel from SNR measurements (a CSV or Parquet survey: "
        "x, y, snr_db by default; other columns, RSSI, separators, blanks, repeats and "
        "geographic coordinates by the survey options) and write predicted mean, std and "
        "connectivity maps.",
    )
    fit.add_argument(
        "measurements",
        type=Path,
        help="survey file (CSV or Parquet), by default with columns x, y, snr_db",
    )
    fit.add_argument(
        "--base",
        type=_pair,
        required=True,
        metavar="X,Y",
        help="fusion-center position, in the survey's coordinates (metres, or "
        "those of --crs); a negative first value as --base=-0.1,51.5",
    )
    fit.add_argument(
        "--base-height",
        type=float,
        default=0.5,
        metavar="H",
        help="antenna height (m), default 0.5",
    )
    fit.add_argument(
        "--threshold", type=float, default=25.0, metavar="DB", help="SNR threshold (dB), default 25"
    )
    fit.add_argument(
        "--method", choices=("mle", "wls"), default="mle", help="learning method, default mle"
    )
    fit.add_argument(
        "--cell", type=float, default=None, metavar="H", help="map cell size (m), default 0.5"
    )
    fit.add_argument(
        "--obstacles",
        type=Path,
        default=None,
        metavar="FILE",
        help="obstacle heights (m above ground, 0 = free) as a NetCDF or GeoTIFF raster on "
        "coordinates x, y (cell centres, m): the fit learns the obstacle-aware trend and the "
        "maps are on the raster's grid",
    )
    fit.add_argument(
        "--covariates",
        type=_covariates,
        default=None,
        metavar="A,B",
        help="trend covariates with --obstacles, from nlos, nlos_log_distance, "
        "diffraction_db, obstructed_length, crossings; default "
        "nlos,nlos_log_distance,diffraction_db",
    )
    fit.add_argument(
        "--frequency",
        type=float,
        default=2.4e9,
        metavar="HZ",
        help="carrier frequency of the diffraction loss (Hz), default 2.4e9",
    )
    fit.add_argument(
        "--antenna-height",
        type=float,
        default=1.5,
        metavar="H",
        help="the robots' antenna height above the ground (m) with --obstacles, default 1.5",
    )
    fit.add_argument(
        "--extent",
        "--region",
        dest="region",
        type=_region,
        default=None,
        metavar="XMIN,XMAX,YMIN,YMAX",
        help="map rectangle (m, in the local metric frame when --crs is given); "
        "default: the samples' and base's bounding box",
    )
    fit.add_argument(
        "--out", default="out/fit", metavar="DIR", help="output directory, default out/fit"
    )
    fit.add_argument(
        "--geotiff",
        action="store_true",
        help="also write the mean, std and lambda-bar maps as GeoTIFF "
        "(fit_mean.tif, fit_std.tif, fit_lambda_bar.tif; needs rioxarray)",
    )
    add_figure_arguments(fit)
    add_survey_arguments(fit)
    add_budget_arguments(fit)
    fit.set_defaults(func=cmd_fit)
