"""What a fuzz and bad-input probe found, each with its outcome now: a ValueError that names
the value and what is allowed, instead of a crash, a traceback of another type or a silent
wrong answer.

1. A NaN coordinate became an array index (SIGSEGV in ``Obstacles.profile_height``): every
   binding that takes coordinates refuses non-finite ones, naming the argument.
2. A missing, truncated or corrupt obstacle raster: a one-line error naming the file.
3. Samples inside obstacle cells (a raster registered wrongly against the survey): an error
   when most are, a warning when a few are.
4. Non-finite results from huge parameters (zeta2, obstacle tops): refused.
5. Degenerate and self-intersecting polygons, ``sample(n=True)``, samples of absurd size.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import commfield as cf
from commfield import _core
from commfield.cli import main
from commfield.obstacles import RasterFileError, knife_edge_loss_db

NAN, INF = math.nan, math.inf


# --- the compiled core: 1. non-finite coordinates, 4. finite losses over the tallest tops ---

GRID = cf.Grid((20.0, 20.0), 1.0)
OBS = _core.Obstacles(GRID._core, np.zeros((20, 20)), 1.5)
BASE = _core.Base(2.0, 2.0, 0.5)
RNG = np.random.default_rng(1)
X = RNG.uniform(0.0, 20.0, (12, 2))
Y = 50.0 + RNG.normal(0.0, 3.0, 12)
PARAMS = _core.ChannelParams(50.0, 2.0, 10.0, 5.0, 0.1)
KRIGING = _core.Kriging(X, Y, PARAMS, BASE)
LOCAL = _core.LocalKriging(X, Y, PARAMS, BASE, 4)
COVS = _core.ObstacleCovariates(OBS, BASE, 2.4e9, _core.EdgeMethod.deygout, ["nlos"])
FREE = np.zeros((20, 20), dtype=bool)


def mission():
    cfg = _core.MissionConfig(n_robots=2)
    m = _core.Mission(GRID._core, cfg)
    m.set_field(np.ones((20, 20)))
    m.set_snr(np.full((20, 20), 30.0), 25.0)
    m.set_robots([[1.0, 1.0], [3.0, 1.0]], [1, 1], [[1.0, 1.0], [3.0, 1.0]])
    return m


def test_the_crash_is_a_value_error():
    with pytest.raises(ValueError, match=r"profile_height's \(x, y\) must be a finite point"):
        _core.Obstacles(GRID._core, np.zeros((20, 20)), 1.5).profile_height(NAN, 5.0)


PT = np.array([[NAN, 1.0]])
SPELL = r"\(nan, 1\)"


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: OBS.profile_height(NAN, 5.0), r"profile_height's \(x, y\) .*\(nan, 5\)"),
        (lambda: OBS.profile_height(5.0, INF), r"must be a finite point, got \(5, inf\)"),
        (lambda: OBS.profile_height(-INF, -INF), r"got \(-inf, -inf\)"),
        (lambda: GRID._core.cell_of(PT), rf"points must be finite; row 0 is {SPELL}"),
        (lambda: OBS.check_base(NAN, 1.0, 0.5), rf"base position must be a finite point.*{SPELL}"),
        (lambda: OBS.check_base(1.0, 1.0, NAN), r"base_height must be a finite number in"),
        (
            lambda: OBS.geometry_at(PT, 2.0, 2.0, 0.5, 2.4e9, _core.EdgeMethod.single),
            rf"points must be finite; row 0 is {SPELL}",
        ),
        (
            lambda: OBS.geometry_map(2.0, INF, 0.5, 2.4e9, _core.EdgeMethod.single),
            r"base position must be a finite point, got \(2, inf\)",
        ),
        (lambda: OBS.profile(2.0, 2.0, 0.5, NAN, 1.0), rf"the path's end .* {SPELL}"),
        (lambda: COVS.values(PT), rf"points must be finite; row 0 is {SPELL}"),
        (lambda: COVS.gradients(PT), rf"points must be finite; row 0 is {SPELL}"),
        (lambda: _core.Base(NAN, 1.0, 0.5), rf"base position must be a finite point, got {SPELL}"),
        (lambda: KRIGING.predict(PT), rf"query positions must be finite; row 0 is {SPELL}"),
        (lambda: KRIGING.predict_grad(PT), "query positions must be finite"),
        (lambda: KRIGING.connectivity(PT, 25.0, True), "query positions must be finite"),
        (lambda: LOCAL.predict(PT), "query positions must be finite"),
        (lambda: LOCAL.connectivity(PT, 25.0, False), "query positions must be finite"),
        (
            lambda: _core.Kriging(np.vstack([X, PT]), np.r_[Y, 1.0], PARAMS, BASE),
            rf"sample positions X must be finite; row 12 is {SPELL}",
        ),
        (
            lambda: _core.Likelihood(np.vstack([PT, X]), np.r_[1.0, Y], BASE),
            "sample positions X must be finite; row 0",
        ),
        (
            lambda: _core.suggest_taper_range(np.vstack([X, PT]), 3),
            "sample positions X must be finite",
        ),
        (
            lambda: _core.segment_free(GRID._core, FREE, [NAN, 1.0], [2.0, 2.0]),
            "a must be a finite",
        ),
        (
            lambda: _core.segment_free(GRID._core, FREE, [1.0, 1.0], [2.0, INF]),
            "b must be a finite",
        ),
        (lambda: _core.sensed_psi(GRID._core, _core.SensingConfig(), [NAN, 1.0]), "xi must be"),
        (
            lambda: _core.find_destination(
                GRID._core, np.ones((20, 20)), 0.5, np.ones((20, 20)), 1.0, [NAN, 1.0]
            ),
            rf"xi must be a finite point, got {SPELL}",
        ),
        (
            lambda: mission().set_robots([[NAN, 1.0], [3.0, 1.0]], [1, 1], [[1.0, 1.0]] * 2),
            rf"position of robot 0 = {SPELL} must lie inside the workspace",
        ),
        (
            lambda: mission().set_robots([[1.0, 1.0]] * 2, [1, 1], [[1.0, 1.0], [1.0, NAN]]),
            r"target of robot 1 must be a finite point, got \(1, nan\)",
        ),
        (
            lambda: mission().set_robot(0, 1, [INF, 1.0]),
            r"target of robot 0 must be a finite point, got \(inf, 1\)",
        ),
        (lambda: mission().controller_terms(0, [NAN, 1.0]), "xi must be finite"),
        (lambda: mission().lambda_at(PT), rf"point 0 = {SPELL} must be finite"),
        (lambda: mission().senses(0, NAN, 1.0), rf"senses: point {SPELL} must lie in"),
    ],
)
def test_non_finite_coordinates_are_value_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: _core.Base(1e200, 1.0, 0.5),
            r"base position must be a point within \+-1e\+150 m of the origin, got \(1e\+200, 1\)",
        ),
        (
            lambda: _core.Base(1.0, 1.0, 1e300),
            r"base_height must be a finite number in \[0, 1e\+150\] m",
        ),
        (
            lambda: KRIGING.predict([[1e300, 1.0]]),
            r"query positions must lie within \+-1e\+150 m of the origin; row 0 is \(1e\+300, 1\)",
        ),
        (
            lambda: _core.Grid(0.0, 0.0, 1e300, 10, 10),
            r"grid's far corner .* must be a point within \+-1e\+150 m",
        ),
        (
            lambda: _core.Obstacles(
                _core.Grid(0.0, 0.0, 1e-160, 4, 4), np.zeros((4, 4)), 1.5
            ).check_base(1e145, 0.0, 0.5),
            r"the base at \(1e\+145, 0\) lies too far from the workspace",
        ),
    ],
)
def test_coordinates_beyond_double_range_are_value_errors(call, match):
    """Finite but so large that a square or a cell count overflows: refused, not walked."""
    with pytest.raises(ValueError, match=match):
        call()


def test_valid_coordinates_still_work():
    assert OBS.profile_height(5.0, 5.0) == 0.0
    assert OBS.profile_height(-1e9, 1e9) == 0.0  # constant beyond the outermost centres
    mean, var = KRIGING.predict(X[:3])
    assert np.isfinite(mean).all() and np.isfinite(var).all()
    OBS.check_base(-5.0, 40.0, 0.5)  # a base outside the workspace is allowed


def test_the_tallest_allowed_tops_give_finite_losses():
    h = np.zeros(GRID.shape)
    h[8:10, 4:16] = 1e150
    for method in ("single", "deygout"):
        g = cf.Obstacles(GRID, h).geometry((2.0, 10.0), 0.5, method=method)
        assert np.isfinite(g.diffraction_db).all() and g.diffraction_db.max() > 1000.0
    s, tops = np.array([5.0, 6.0]), np.array([1e200, 1e250])
    v = _core.profile_diffraction_db(s, tops, 1.5, 1.5, 10.0, 0.125, _core.EdgeMethod.deygout)
    assert math.isfinite(v) and v > 1000.0
    assert math.isfinite(knife_edge_loss_db(1e300))
    with pytest.raises(ValueError, match="nu must be a number, got nan"):
        knife_edge_loss_db([1.0, NAN])


# --- obstacle maps: 2. rasters that cannot be read, 4. absurd tops, 5. degenerate polygons --


def write_raster(path: Path, grid: cf.Grid, heights: np.ndarray) -> Path:
    xr.Dataset(
        {"obstacle_height": (("x", "y"), heights)}, coords={"x": grid.x(), "y": grid.y()}
    ).to_netcdf(path, engine="h5netcdf")
    return path


@pytest.fixture
def rasters(tmp_path: Path) -> dict[str, Path]:
    good = write_raster(tmp_path / "good.nc", GRID, np.zeros(GRID.shape))
    data = good.read_bytes()
    truncated = tmp_path / "truncated.nc"
    truncated.write_bytes(data[: len(data) // 2])
    corrupt = tmp_path / "corrupt.nc"
    corrupt.write_bytes(b"this is no NetCDF file\n" * 40)
    tif = tmp_path / "corrupt.tif"
    tif.write_bytes(b"II*\x00" + b"\x00" * 50)
    return {
        "missing": tmp_path / "nope.nc",
        "truncated": truncated,
        "corrupt": corrupt,
        "empty": _empty(tmp_path / "empty.nc"),
        "tif": tif,
    }


def _empty(p: Path) -> Path:
    p.write_bytes(b"")
    return p


@pytest.mark.parametrize(
    ("which", "match"),
    [
        ("missing", r"obstacle raster '.*nope.nc' does not exist"),
        ("truncated", r"obstacle raster '.*truncated.nc' is not a readable NetCDF file: "),
        ("corrupt", r"obstacle raster '.*corrupt.nc' is not a readable NetCDF file: "),
        ("empty", r"obstacle raster '.*empty.nc' is not a readable NetCDF file: "),
        ("tif", r"obstacle raster '.*corrupt.tif' is not a readable GeoTIFF file: "),
    ],
)
def test_unreadable_rasters_are_one_line_value_errors(rasters, which, match):
    if which == "tif":
        pytest.importorskip("rioxarray")
    with pytest.raises(ValueError, match=match) as err:
        cf.Obstacles.from_raster(rasters[which])
    assert isinstance(err.value, RasterFileError) and isinstance(err.value, OSError)
    assert "\n" not in str(err.value)


def test_a_directory_is_no_raster(tmp_path: Path):
    (tmp_path / "dir.nc").mkdir()
    with pytest.raises(RasterFileError, match=r"'.*dir.nc' is a directory, not a file"):
        cf.Obstacles.from_raster(tmp_path / "dir.nc")


def survey(path: Path, X: np.ndarray, y: np.ndarray) -> Path:
    np.savetxt(path, np.column_stack([X, y]), delimiter=",", header="x,y,snr_db", comments="")
    return path


@pytest.mark.parametrize("which", ["missing", "truncated", "corrupt"])
def test_cli_fit_with_an_unreadable_raster(rasters, tmp_path, capsys, which):
    csv = survey(tmp_path / "s.csv", X, Y)
    argv = ["fit", str(csv), "--base", "2,2", "--obstacles", str(rasters[which])]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("commfield fit: error: obstacle raster ") and err.count("\n") == 1
    assert str(rasters[which]) in err


def test_cli_run_with_a_corrupt_obstacles_file(rasters, tmp_path, capsys):
    argv = ["run", "--set", f"obstacles.file={rasters['truncated']}", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "is not a readable NetCDF file" in err and str(rasters["truncated"]) in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("top", [1e154, 1e200, 1.7e308])
def test_absurd_obstacle_tops_are_refused(top):
    h = np.zeros(GRID.shape)
    h[5, 5] = top
    with pytest.raises(ValueError, match=r"obstacle heights must be at most 1e\+150 m.*\(5, 5\)"):
        cf.Obstacles(GRID, h)
    with pytest.raises(ValueError, match=r"obstacle heights must be at most 1e\+150 m.*\(5, 5\)"):
        _core.Obstacles(GRID._core, h, 1.5)
    with pytest.raises(ValueError, match=r"antenna_height must be at most 1e\+150 m"):
        cf.Obstacles(GRID, np.zeros(GRID.shape), antenna_height=top)


@pytest.mark.parametrize(
    ("polygon", "match"),
    [
        ([[1.0, 1.0], [9.0, 9.0], [5.0, 5.0]], "polygon has zero area"),
        ([[0.5, 0.5], [8.5, 0.5], [4.5, 0.5], [2.5, 0.5]], "polygon has zero area"),
        ([[2.0, 2.0], [6.0, 2.0], [2.0, 2.0]], "polygon has zero area"),
        (
            [[0.0, 0.0], [8.0, 8.0], [8.0, 0.0], [0.0, 8.0]],
            r"polygon is self-intersecting: edge 0 .* edge 2",
        ),
        (
            [[0.0, 0.0], [8.0, 0.0], [8.0, 8.0], [4.0, 0.0], [0.0, 8.0]],
            "polygon is self-intersecting",
        ),
    ],
)
def test_degenerate_polygons_are_refused(polygon, match):
    with pytest.raises(ValueError, match=rf"obstacle shape 0: {match}"):
        cf.Obstacles.from_shapes(GRID, [{"polygon": polygon, "height": 3.0}])


def test_simple_polygons_still_rasterise_as_before():
    tri = [[10.0, 1.0], [18.0, 1.0], [14.0, 9.0]]
    a = cf.Obstacles.from_shapes(GRID, [{"polygon": tri, "height": 3.0}])
    b = cf.Obstacles.from_shapes(GRID, [{"polygon": [*tri, tri[0]], "height": 3.0}])
    np.testing.assert_array_equal(a.heights, b.heights)  # a closing vertex is allowed
    assert (a.heights > 0).sum() > 10


# --- simulated channels: 4. huge zeta2 and path loss, 5. a boolean count -------------------


def test_a_huge_zeta2_is_refused_by_simulate_channel():
    grid = cf.Grid((10.0, 10.0), 1.0)
    with pytest.raises(ValueError, match=r"zeta2 must be at most 1e\+200 dB\^2 .*got 1e\+308"):
        cf.simulate_channel(grid, cf.ChannelParams(zeta2=1e308), seed=1)
    with pytest.raises(ValueError, match=r"omega2 must be at most 1e\+200 dB\^2"):
        cf.simulate_channel(grid, cf.ChannelParams(omega2=1e250), seed=1)
    t = cf.simulate_channel(grid, cf.ChannelParams(zeta2=1e200, omega2=1e200), seed=1)
    assert np.isfinite(t.snr_db).all()


def test_a_path_loss_beyond_double_range_is_refused():
    grid = cf.Grid((10.0, 10.0), 1.0)
    with pytest.raises(ValueError, match=r"simulated SNR is not finite at cell .*K_PL = 1e\+308"):
        cf.simulate_channel(grid, cf.ChannelParams(K_PL=1e308, n_PL=-1e308), seed=1)


@pytest.mark.parametrize("n", [True, False, np.True_])
def test_sample_count_must_not_be_a_boolean(n):
    t = cf.simulate_channel(cf.Grid((10.0, 10.0), 1.0), cf.ChannelParams(), seed=1)
    with pytest.raises(ValueError, match=r"n must be an integer in \[1, 100\], got"):
        t.sample(n=n)
    assert t.sample(n=np.int64(3))[0].shape == (3, 2)


# --- channel models: 3. samples inside obstacle cells, 5. samples of absurd size ------------

CITY = cf.Grid((40.0, 30.0), 1.0)


def city(covered: float) -> cf.Obstacles:
    """Buildings over the first `covered` share of the columns (x), 10 m tall."""
    h = np.zeros(CITY.shape)
    h[: int(round(covered * CITY.shape[0])), :] = 10.0
    return cf.Obstacles(CITY, h, 1.5)


def city_samples(m: int = 300, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    Xs = rng.uniform([0.2, 0.2], [39.8, 29.8], size=(m, 2))
    d = np.hypot(Xs[:, 0] - 39.0, Xs[:, 1] - 1.0) + 1.0
    return Xs, 60.0 - 20.0 * np.log10(d) + rng.normal(0.0, 3.0, m)


def test_most_samples_in_obstacle_cells_is_an_error():
    Xs, ys = city_samples()
    model = cf.ChannelModel((39.0, 1.0), 0.5, obstacles=city(0.95), covariates=("nlos",))
    with pytest.raises(
        ValueError,
        match=r"2\d\d of 300 samples \(9\d %\) lie in obstacle cells \(height > 0\).*"
        r"registered wrongly against the survey.*the map covers \(0.0, 40.0, 0.0, 30.0\)",
    ):
        model.fit(Xs, ys)
    with pytest.raises(ValueError, match="of 300 samples"):
        params = cf.ChannelParams(trend=(-3.0,))
        obs = city(0.95)
        cf.ChannelModel.from_params(params, Xs, ys, (39.0, 1.0), obstacles=obs, covariates=["nlos"])


def test_a_few_samples_in_obstacle_cells_is_a_warning():
    Xs, ys = city_samples()
    model = cf.ChannelModel((39.0, 1.0), 0.5, obstacles=city(0.1), covariates=("nlos",))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cf.BoundWarning)
        with pytest.warns(cf.ObstacleSampleWarning, match=r"\d+ of 300 samples .* obstacle"):
            model.fit(Xs, ys)
    assert np.isfinite(model.params_.n_PL)


def test_samples_in_free_cells_pass_without_a_word():
    Xs, ys = city_samples()
    h = np.zeros(CITY.shape)
    h[18:24, 8:22] = 10.0  # one block in the middle: samples on both sides of it
    ij = CITY.cell_of(Xs)
    free = h[ij[:, 0], ij[:, 1]] == 0
    obs = cf.Obstacles(CITY, h, 1.5)
    model = cf.ChannelModel((39.0, 1.0), 0.5, obstacles=obs, covariates=("nlos",))
    with warnings.catch_warnings():
        warnings.simplefilter("error", cf.ObstacleSampleWarning)
        warnings.simplefilter("ignore", cf.BoundWarning)
        model.fit(Xs[free], ys[free])


def test_cli_fit_refuses_a_survey_inside_the_buildings(tmp_path, capsys):
    Xs, ys = city_samples()
    heights = city(0.95).heights
    raster = write_raster(tmp_path / "city.nc", CITY, heights)
    csv = survey(tmp_path / "s.csv", Xs, ys)
    argv = ["fit", str(csv), "--base", "39,1", "--obstacles", str(raster)]
    assert main([*argv, "--covariates", "nlos", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("commfield fit: error: ") and "of 300 samples" in err
    assert not (tmp_path / "o" / "fit.nc").exists()


@pytest.mark.parametrize("scale", [1e200, -1e160])
def test_samples_of_absurd_size_name_the_values(scale):
    t = cf.simulate_channel(cf.Grid((40.0, 30.0), 0.5), cf.ChannelParams(beta=8.0), seed=3)
    Xs, ys = t.sample(n=80, seed=4)
    for method in ("mle", "wls"):
        with pytest.raises(
            ValueError, match=r"y must be SNR values within \+-1e\+150 dB; entry 0 is -?\d"
        ) as err:
            cf.ChannelModel(method=method).fit(Xs, ys * scale)
        assert "bounds for zeta2" not in str(err.value)
    with pytest.raises(ValueError, match=r"samples y must be SNR values within \+-1e\+150 dB"):
        _core.fit_mle(Xs, ys * scale, _core.Base(10.0, 10.0, 0.5))
    with pytest.raises(ValueError, match=r"samples y must be SNR values within \+-1e\+150 dB"):
        _core.Kriging(Xs, ys * scale, PARAMS, BASE)
