"""A real place as the true channel: channel.kind = "map", [obstacles], the city preset.

The maps here are small synthetic files written by the tests (values known in closed form,
so the reader is checked against an independent formula); the shipped city map is run by
the CLI for a few steps.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr

import commfield as cf
from commfield.cli import main
from commfield.radiomap import data_dir, read_map
from commfield.world import build_world

# A 24 m x 16 m map at 2 m cells, lower-left corner (-10, 4): 12 x 8 cells.
NX, NY, CELL, X0, Y0 = 12, 8, 2.0, -10.0, 4.0
XC = X0 + CELL * (np.arange(NX) + 0.5)
YC = Y0 + CELL * (np.arange(NY) + 0.5)
BASE = (-5.0, 7.0)  # cell (2, 1)


def snr_formula(x: Any, y: Any) -> Any:
    """The synthetic SNR: a slope in x and y plus a ripple, distinct in every cell."""
    return 40.0 - 0.8 * (x - X0) - 1.3 * (y - Y0) + 0.1 * np.sin(x * y)


def heights_xy() -> np.ndarray:
    """One block (3 x 3 cells) and one wall (a row of 4 cells), shape (NX, NY)."""
    h = np.zeros((NX, NY))
    h[6:9, 3:6] = 12.0
    h[3, 4:8] = 4.0
    return h


def write_map(
    path: Path,
    *,
    order: tuple[str, str] = ("x", "y"),
    descending: bool = False,
    channel: str = "snr_db",
    attrs: dict[str, Any] | None = None,
    heights: np.ndarray | None = None,
    snr: np.ndarray | None = None,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
    traced: np.ndarray | None = None,
) -> Path:
    x = XC if x is None else x
    y = YC if y is None else y
    xx, yy = np.meshgrid(x, y, indexing="ij")
    values = snr_formula(xx, yy) if snr is None else snr
    a = {"base_x": BASE[0], "base_y": BASE[1], "base_height": 6.0, "rx_height": 1.5}
    a.update(attrs or {})
    data: dict[str, Any] = {}
    if channel == "snr_db":
        data["snr_db"] = (("x", "y"), values)
    elif channel == "path_gain_db":
        a.setdefault("tx_power_dbm", 20.0)
        a.setdefault("noise_dbm", -90.0)
        data["path_gain_db"] = (("x", "y"), values - a["tx_power_dbm"] + a["noise_dbm"])
    else:
        data["rssi"] = (("x", "y"), values)
    data["obstacle_height"] = (("x", "y"), heights_xy() if heights is None else heights)
    if traced is not None:
        data["traced"] = (("x", "y"), traced.astype(np.int8))
    ds = xr.Dataset(data, coords={"x": x, "y": y}, attrs=a)
    ds = ds.transpose(*order)
    if descending:
        ds = ds.isel(x=slice(None, None, -1), y=slice(None, None, -1))
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def scenario_file(tmp_path: Path, body: str, name: str = "sc.toml") -> Path:
    p = tmp_path / name
    p.write_text(body, encoding="utf-8")
    return p


MAP_TOML = """
seed = 3
[channel]
kind = "map"
map = "maps/place.nc"
[learning]
n_samples = 20
[robots]
start = [[-7.0, 5.0], [11.0, 17.0]]
[run]
T = 1.0
"""


@pytest.fixture
def place(tmp_path: Path) -> Path:
    (tmp_path / "maps").mkdir()
    write_map(tmp_path / "maps" / "place.nc")
    return scenario_file(tmp_path, MAP_TOML)


# ------------------------------------------------------------------------- the scenario
def test_paper_scenario_toml_has_no_new_keys():
    text = cf.Scenario.paper().to_toml()
    assert "[obstacles]" not in text and 'kind = "simulated"' not in text
    assert "n_samples" not in text and "footprint" not in text
    # ...but the keys exist and are documented.
    keys = cf.Scenario.dotted_keys()
    for k in ("channel.kind", "channel.map", "channel.map_floor", "obstacles.shapes",
              "obstacles.antenna_height", "robots.footprint", "learning.n_samples"):  # fmt: skip
        assert k in keys


def test_map_fills_workspace_and_base_relative_to_the_file(
    place: Path, tmp_path: Path, monkeypatch
):
    monkeypatch.chdir(tmp_path / "maps")  # the map path is relative to the TOML, not the cwd
    sc = cf.Scenario.from_toml(place)
    assert sc.workspace.size == (NX * CELL, NY * CELL)
    assert sc.workspace.cell == CELL
    assert sc.workspace.origin == (X0, Y0)
    assert sc.channel.base == BASE and sc.channel.base_height == 6.0
    assert Path(sc.channel.map) == tmp_path / "maps" / "place.nc"
    assert sc.obstacles_source() == "map"
    # The TOML names the map and the filled keys, and reads back to the same scenario.
    text = sc.to_toml()
    assert 'kind = "map"' in text
    assert cf.Scenario.from_toml(text) == sc


def test_explicit_keys_must_match_the_map(place: Path):
    sc = cf.Scenario.from_toml(place)
    same = sc.replace(**{"workspace.cell": CELL, "channel.base": list(BASE)})
    assert same == sc
    with pytest.raises(ValueError, match=r"workspace.cell' = 0.25 does not match the map"):
        cf.Scenario.from_dict({**_dict(sc), "workspace": {"cell": 0.25}})
    with pytest.raises(ValueError, match=r"channel.base' = \[0.0, 0.0\] does not match"):
        cf.Scenario.from_dict({**_dict(sc), "channel": {**_dict(sc)["channel"], "base": [0, 0]}})
    with pytest.raises(ValueError, match=r"workspace.size' = \[30.0, 16.0\]"):
        cf.Scenario.from_dict({**_dict(sc), "workspace": {"size": [30.0, 16.0]}})


def _dict(sc: cf.Scenario) -> dict[str, Any]:
    d = sc.to_dict()
    d.pop("workspace")
    d["channel"] = {k: d["channel"][k] for k in ("kind", "map")}
    return d


def test_replace_the_map_follows_the_new_grid(place: Path, tmp_path: Path):
    other = tmp_path / "other.nc"
    x, y = np.arange(30) + 100.5, np.arange(20) + 50.5
    h = np.zeros((30, 20))
    write_map(other, x=x, y=y, heights=h, attrs={"base_x": 101.0, "base_y": 51.0},
              snr=np.full((30, 20), 30.0))  # fmt: skip
    sc = cf.Scenario.from_toml(place).replace(
        **{"channel.map": str(other), "robots.start": [[110.0, 60.0]]}
    )
    assert sc.workspace.size == (30.0, 20.0) and sc.workspace.origin == (100.0, 50.0)
    assert sc.channel.base == (101.0, 51.0)


def test_learning_truth_is_refused_with_a_map(place: Path):
    with pytest.raises(ValueError, match="'learning.method' = 'truth' is not allowed"):
        cf.Scenario.from_toml(place).replace(**{"learning.method": "truth"})


# ---------------------------------------------------------------------- reading the map
@pytest.mark.parametrize("order", [("x", "y"), ("y", "x")])
@pytest.mark.parametrize("descending", [False, True])
def test_map_values_match_the_formula(tmp_path: Path, order, descending):
    path = write_map(tmp_path / "m.nc", order=order, descending=descending)
    m = read_map(path)
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    np.testing.assert_allclose(m.snr_db, snr_formula(xx, yy), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m.obstacle_height, heights_xy())
    assert m.header.grid == cf.Grid(size=(24.0, 16.0), cell=2.0, origin=(X0, Y0))


def test_path_gain_becomes_snr(tmp_path: Path):
    path = write_map(tmp_path / "m.nc", channel="path_gain_db",
                     attrs={"tx_power_dbm": 17.0, "noise_dbm": -95.0})  # fmt: skip
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    np.testing.assert_allclose(read_map(path).snr_db, snr_formula(xx, yy), atol=1e-9)


def test_the_floor(tmp_path: Path):
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    snr = snr_formula(xx, yy)
    snr[0, 0], snr[5, 2] = np.nan, -np.inf
    traced = np.ones((NX, NY), dtype=bool)
    traced[0, 0] = traced[5, 2] = traced[1, 1] = False
    attrs = {"floor_db": -130.0, "tx_power_dbm": 20.0, "noise_dbm": -94.0}
    path = write_map(tmp_path / "f.nc", snr=snr, traced=traced, attrs=attrs)
    # "file": the non-finite cells take tx + floor_db - noise; the finite untraced cell keeps its value.
    m = read_map(path)
    assert m.snr_db[0, 0] == m.snr_db[5, 2] == pytest.approx(20.0 - 130.0 + 94.0)
    assert m.snr_db[1, 1] == snr[1, 1]
    assert int(m.floored.sum()) == 2
    # A number: every untraced or non-finite cell takes it.
    m = read_map(path, floor=-7.5)
    assert (m.snr_db[~traced] == -7.5).all() and int(m.floored.sum()) == 3
    assert np.isfinite(m.snr_db).all()
    # No floor in the file: say which key gives one.
    bare = write_map(tmp_path / "b.nc", snr=snr)
    with pytest.raises(ValueError, match=r"2 cell\(s\) without a finite SNR.*channel.map_floor"):
        read_map(bare)


# ---------------------------------------------------------------------------- resampling
def test_resample_linear_matches_scipy(place: Path):
    from scipy.interpolate import RegularGridInterpolator

    sc = cf.Scenario.from_toml(place).replace(
        **{"channel.map_resample": "linear", "workspace.cell": 0.5,
           "workspace.size": [20.0, 12.0], "workspace.origin": [-9.0, 5.0]}
    )  # fmt: skip
    assert sc.workspace.cell == 0.5  # the scenario's workspace, not the map's
    w = build_world(sc)
    assert w.grid.shape == (40, 24)
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    ref = RegularGridInterpolator((XC, YC), snr_formula(xx, yy), method="linear")
    q = w.grid.centers().reshape(-1, 2)
    q = np.column_stack([np.clip(q[:, 0], XC[0], XC[-1]), np.clip(q[:, 1], YC[0], YC[-1])])
    np.testing.assert_allclose(w.truth.snr_db.reshape(-1), ref(q), rtol=0, atol=1e-10)
    # Heights by nearest: each fine cell takes the map cell holding its centre.
    c = w.grid.centers()
    i = np.floor((c[..., 0] - X0) / CELL).astype(int)
    j = np.floor((c[..., 1] - Y0) / CELL).astype(int)
    np.testing.assert_array_equal(w.obstacles.heights, heights_xy()[i, j])


def test_resample_nearest_and_outside(place: Path):
    sc = cf.Scenario.from_toml(place).replace(
        **{"channel.map_resample": "nearest", "workspace.cell": 1.0}
    )
    w = build_world(sc)  # the map's extent at 1 m cells
    assert w.grid.cell == 1.0 and w.grid.shape == (24, 16)
    c = w.grid.centers()
    i = np.floor((c[..., 0] - X0) / CELL).astype(int)
    j = np.floor((c[..., 1] - Y0) / CELL).astype(int)
    np.testing.assert_array_equal(
        w.truth.snr_db, read_map(place.parent / "maps/place.nc").snr_db[i, j]
    )
    with pytest.raises(
        ValueError, match=r"does not lie inside the channel map .*x -10..14, y 4..20"
    ):
        sc.replace(**{"workspace.origin": [-12.0, 4.0]})


# ------------------------------------------------------------------------------ the world
def test_world_on_a_map(place: Path):
    sc = cf.Scenario.from_toml(place)
    w = build_world(sc)
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    np.testing.assert_allclose(w.truth.snr_db, snr_formula(xx, yy), atol=1e-12)
    assert w.obstacles is not None
    np.testing.assert_array_equal(w.obstacles.heights, heights_xy())
    # Samples: 20 distinct free cells, their SNR the map's.
    assert w.samples.shape == (20, 2)
    ij = w.grid.cell_of(w.samples)
    assert (heights_xy()[ij[:, 0], ij[:, 1]] == 0).all()
    assert len({tuple(c) for c in ij}) == 20
    np.testing.assert_allclose(w.sample_snr_db, snr_formula(w.samples[:, 0], w.samples[:, 1]))
    # Line of sight: the cell right behind the 12 m block (seen from the base) is shadowed.
    assert w.line_of_sight is not None and w.line_of_sight[1, 0] and not w.line_of_sight[10, 5]


def test_samples_by_fraction_count_free_cells(place: Path):
    sc = cf.Scenario.from_toml(place).replace(
        **{"learning.n_samples": 0, "learning.sample_fraction": 0.25}
    )
    w = build_world(sc)
    n_free = int((heights_xy() == 0).sum())
    assert w.samples.shape[0] == round(0.25 * n_free)


def test_simulated_channel_with_shapes_samples_free_cells():
    sc = cf.Scenario.paper().replace(
        **{
            "workspace.size": [20.0, 20.0],
            "workspace.cell": 1.0,
            "robots.start": [[1.0, 1.0]],
            "channel.base": [2.0, 2.0],
            "learning.sample_fraction": 0.5,
            "obstacles.shapes": [
                {"rect": [5.0, 5.0, 15.0, 15.0], "height": 8.0},
                {"polygon": [[0.0, 18.0], [6.0, 18.0], [3.0, 20.0]], "height": 3.0},
            ],
        }
    )
    assert "[obstacles]" in sc.to_toml() and cf.Scenario.from_toml(sc.to_toml()) == sc
    w = build_world(sc)
    assert w.obstacles is not None and w.obstacles_source == "shapes"
    h = w.obstacles.heights
    assert (h[5:15, 5:15] == 8.0).all() and h[3, 18] == 3.0
    ij = w.grid.cell_of(w.samples)
    assert (h[ij[:, 0], ij[:, 1]] == 0).all()
    assert w.samples.shape[0] == round(0.5 * int((h == 0).sum()))
    # The same scenario without shapes draws the channel exactly as before.
    plain = build_world(sc.replace(**{"obstacles.shapes": []}))
    np.testing.assert_array_equal(plain.truth.snr_db, w.truth.snr_db)


def test_obstacles_from_a_raster_file(place: Path, tmp_path: Path):
    h = np.zeros((NX, NY))
    h[9, 6] = 5.0
    xr.Dataset({"height": (("y", "x"), h.T)}, coords={"x": XC, "y": YC}).to_netcdf(
        tmp_path / "h.nc", engine="h5netcdf"
    )
    sc = cf.Scenario.from_toml(place).replace(**{"obstacles.file": "h.nc"})
    with pytest.raises(ValueError, match="obstacles.file"):  # relative to the cwd here
        build_world(sc)
    sc = sc.replace(**{"obstacles.file": str(tmp_path / "h.nc")})
    assert sc.obstacles_source() == "file"
    np.testing.assert_array_equal(build_world(sc).obstacles.heights, h)


def test_obstacles_file_and_footprint_in_a_scenario_file(tmp_path: Path):
    h = np.zeros((NX, NY))
    h[0, 7] = 2.0
    (tmp_path / "maps").mkdir()
    write_map(tmp_path / "maps" / "place.nc")
    xr.Dataset({"obstacle_height": (("x", "y"), h)}, coords={"x": XC, "y": YC}).to_netcdf(
        tmp_path / "maps" / "walls.nc", engine="h5netcdf"
    )
    body = MAP_TOML + '[obstacles]\nfile = "maps/walls.nc"\n'
    body = body.replace("[robots]\n", "[robots]\nfootprint = 0.3\n")
    sc = cf.Scenario.from_toml(scenario_file(tmp_path, body))
    assert Path(sc.obstacles.file) == tmp_path / "maps" / "walls.nc"
    assert sc.robots.footprint == 0.3 and "footprint = 0.3" in sc.to_toml()
    w = build_world(sc)
    assert w.obstacles_source == "file"
    np.testing.assert_array_equal(w.obstacles.heights, h)  # the file's, not the map's
    with pytest.raises(ValueError, match=r"'robots.footprint' = -1.0 is not allowed"):
        sc.replace(**{"robots.footprint": -1.0})


# ------------------------------------------------------------------------------ bad input
def _bad_map(tmp_path: Path, **kw: Any) -> Path:
    (tmp_path / "maps").mkdir(exist_ok=True)
    write_map(tmp_path / "maps" / "place.nc", **kw)
    return scenario_file(tmp_path, MAP_TOML)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"channel": "rssi"}, r"has no variable snr_db \(it has .*obstacle_height, rssi\)"),
        (
            {"channel": "path_gain_db", "attrs": {"tx_power_dbm": None}},
            "has path_gain_db but no tx_power_dbm",
        ),
        ({"x": np.r_[XC[:-1], XC[-1] + 0.5]}, r"coordinate x must be evenly spaced.*x\[11\]"),
        ({"y": Y0 + 2.5 * (np.arange(NY) + 0.5)}, "cells must be square; x steps by 2 m, y by 2.5"),
    ],
)
def test_bad_map_files(tmp_path: Path, kw, match):
    if kw.get("attrs", {}).get("tx_power_dbm", 0) is None:
        path = tmp_path / "maps" / "place.nc"
        (tmp_path / "maps").mkdir()
        write_map(path, channel="path_gain_db")
        ds = xr.load_dataset(path)
        del ds.attrs["tx_power_dbm"]
        ds.to_netcdf(path, engine="h5netcdf")
        sc_path = scenario_file(tmp_path, MAP_TOML)
    else:
        sc_path = _bad_map(tmp_path, **kw)
    with pytest.raises(ValueError, match=match):
        cf.Scenario.from_toml(sc_path)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.nan, r"obstacle_height: obstacle heights must be finite; cell \(0, 0\) is nan"),
        (-2.0, r"obstacle_height: obstacle heights must be >= 0 m; cell \(0, 0\) is -2.0"),
    ],
)
def test_bad_heights_in_the_map(tmp_path: Path, value, match):
    h = heights_xy()
    h[0, 0] = value
    with pytest.raises(ValueError, match=match):
        build_world(cf.Scenario.from_toml(_bad_map(tmp_path, heights=h)))


def test_heights_of_the_wrong_shape(place: Path, tmp_path: Path):
    xr.Dataset(
        {"obstacle_height": (("x", "y"), np.zeros((NX - 1, NY)))}, coords={"x": XC[:-1], "y": YC}
    ).to_netcdf(tmp_path / "short.nc", engine="h5netcdf")
    sc = cf.Scenario.from_toml(place).replace(**{"obstacles.file": str(tmp_path / "short.nc")})
    with pytest.raises(ValueError, match="11 cells along x but the grid has 12"):
        build_world(sc)
    with pytest.raises(ValueError, match=r"must have the grid's shape \(12, 8\), got \(3, 3\)"):
        cf.Obstacles(build_world(cf.Scenario.from_toml(place)).grid, np.zeros((3, 3)))


def test_obstacle_over_the_base_and_robot_in_an_obstacle(place: Path, tmp_path: Path):
    sc = cf.Scenario.from_toml(place)
    over = write_map(tmp_path / "over.nc", attrs={"base_x": 5.0, "base_y": 13.0})
    with pytest.raises(
        ValueError, match=r"'channel.base'.*stands over obstacle cell \(7, 4\) of height 12"
    ):
        build_world(sc.replace(**{"channel.map": str(over)}))
    with pytest.raises(ValueError, match=r"robot 1 at \(7, 15\) starts in obstacle cell \(8, 5\)"):
        build_world(sc.replace(**{"robots.start": [[-7.0, 5.0], [7.0, 15.0]]}))
    shapes = [{"rect": [-6.0, 6.0, -4.0, 8.0], "height": 3.0}]
    with pytest.raises(ValueError, match="stands over obstacle cell"):
        build_world(sc.replace(**{"obstacles.shapes": shapes}))


@pytest.mark.parametrize(
    ("toml", "match"),
    [
        ('[channel]\nkind = "map"\n', r"'channel.map' is empty; allowed: a NetCDF channel map"),
        ('[channel]\nkind = "map"\nmap = "nowhere.nc"\n', r"'channel.map' = .*nowhere.nc.*: no such file"),
        ('[channel]\nkind = "map"\nmap = "commfield:atlantis.nc"\n', "commfield ships no map 'atlantis.nc'; allowed: commfield:city.nc"),
        ('[obstacles]\nkind = "map"\n', "'obstacles.kind' = 'map' needs channel.kind = 'map'"),
        ('[obstacles]\nkind = "file"\n', "'obstacles.file' is empty"),
        ('[obstacles]\nshapes = [{rect = [0, 0, 1], height = 2.0}]\n', r"rect must be \[x0, y0, x1, y1\]"),
        ('[obstacles]\nshapes = [{rect = [0, 0, 1, 1]}]\n', "needs a 'height'"),
        ('[channel]\nmap_floor = "none"\n', r"'channel.map_floor' = 'none' is not allowed; allowed: a number, in dB, or 'file'"),
    ],
)  # fmt: skip
def test_bad_scenario_keys(tmp_path: Path, toml, match):
    with pytest.raises(ValueError, match=match):
        cf.Scenario.from_toml(scenario_file(tmp_path, toml))


def test_more_samples_than_free_cells(place: Path):
    sc = cf.Scenario.from_toml(place).replace(**{"learning.n_samples": 84})
    with pytest.raises(
        ValueError, match=r"'learning.n_samples' = 84: n must be an integer in \[1, 83\]"
    ):
        build_world(sc)


def test_cli_writes_nothing_on_bad_input(tmp_path: Path, capsys):
    bad = _bad_map(tmp_path, channel="rssi")
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out), "--no-progress"]) == 2
    assert "has no variable snr_db" in capsys.readouterr().err
    assert not out.exists()
    h = heights_xy()
    h[2, 2] = -1.0
    bad = _bad_map(tmp_path, heights=h)
    assert main(["run", str(bad), "--out", str(out), "--no-progress"]) == 2
    assert not out.exists()


# --------------------------------------------------------------------- record and figures
def test_run_records_the_place_and_round_trips(place: Path, tmp_path: Path):
    sc = cf.Scenario.from_toml(place)
    r = cf.run(sc)
    ds = r.dataset
    assert ds["obstacle_height"].dims == ("x", "y")
    assert (
        ds["obstacle_height"].attrs["units"] == "m" and "long_name" in ds["obstacle_height"].attrs
    )
    np.testing.assert_array_equal(ds["obstacle_height"].values, heights_xy())
    assert ds.attrs["channel_kind"] == "map" and ds.attrs["obstacles_source"] == "map"
    assert Path(ds.attrs["channel_map_path"]).name == "place.nc"
    xx, yy = np.meshgrid(XC, YC, indexing="ij")
    np.testing.assert_allclose(ds["snr_db"].values, snr_formula(xx, yy))
    loaded = cf.load_run(r.save(tmp_path / "run.nc"))
    assert loaded.scenario == sc  # the recorded TOML names the map and its keys
    back = loaded.dataset
    np.testing.assert_array_equal(back["obstacle_height"].values, heights_xy())
    assert back["line_of_sight"].dtype == bool
    np.testing.assert_array_equal(back["line_of_sight"].values, ds["line_of_sight"].values)
    assert back.attrs["channel_map"] == ds.attrs["channel_map"]
    assert back.attrs["antenna_height"] == 1.5


def _grey_images(ax: Any) -> int:
    from commfield.plotting import OBSTACLE_COLOR

    n = 0
    for im in ax.get_images():
        cmap = im.get_cmap()
        if cmap.N == 1 and np.allclose(cmap(0)[:3], _rgb(OBSTACLE_COLOR)):
            n += 1
    return n


def _rgb(hex_color: str) -> tuple[float, ...]:
    return tuple(int(hex_color[k : k + 2], 16) / 255 for k in (1, 3, 5))


def test_maps_draw_the_obstacles(place: Path):
    from commfield import plotting as P

    ds = cf.run(cf.Scenario.from_toml(place)).dataset
    for f in (P.plot_field, P.plot_connectivity, P.plot_lambda, P.plot_trajectories):
        assert _grey_images(f(ds)) == 1, f.__name__
        assert _grey_images(f(ds, obstacles=False)) == 0, f.__name__
    # The grey cells are exactly the obstacle cells.
    ax = P.plot_lambda(ds)
    im = next(i for i in ax.get_images() if i.get_cmap().N == 1)
    np.testing.assert_array_equal(~np.ma.getmaskarray(im.get_array()).T, heights_xy() > 0)
    with pytest.raises(
        ValueError, match=r"heights of the map's shape \(12, 8\), got shape \(2, 2\)"
    ):
        P.plot_field(ds, obstacles=np.zeros((2, 2)))
    plain = ds.drop_vars(["obstacle_height", "line_of_sight"])
    assert _grey_images(P.plot_field(plain)) == 0
    assert _grey_images(P.plot_field(plain, obstacles=heights_xy())) == 1


def test_plot_environment(place: Path, tmp_path: Path):
    from commfield.plotting import plot_environment

    ds = cf.run(cf.Scenario.from_toml(place)).dataset
    axes = plot_environment(ds)
    assert len(axes) == 3
    free = heights_xy() == 0
    lam = ds["lambda_bar"].values
    C = ds["snr_db"].values >= 25.0
    agree = ((lam >= 0.5) == C)[free].mean()
    assert f"agrees on {100 * agree:.1f} % of the free cells" in axes[2].get_title()
    los = ds["line_of_sight"].values
    assert f"{100 * los[free].mean():.1f} %" in axes[0].get_title()
    # Without line_of_sight it is computed from the heights and the base: the same picture.
    again = plot_environment(ds.drop_vars("line_of_sight"))
    assert again[0].get_title() == axes[0].get_title()
    assert plot_environment(ds, tmp_path / "env.png").is_file()
    with pytest.raises(ValueError, match="lacks variable"):
        plot_environment(ds.drop_vars("obstacle_height"))


# ------------------------------------------------------------------------ the city preset
def test_shipped_maps_are_package_data():
    assert (data_dir() / "city.nc").is_file() and (data_dir() / "city2.nc").is_file()
    repo = Path(__file__).resolve().parents[2] / "examples" / "environments" / "city.nc"
    if repo.exists():  # a source checkout: the example is the package's file
        assert repo.resolve() == (data_dir() / "city.nc").resolve()


def test_city_scenario_prints_and_runs(tmp_path: Path, capsys):
    assert main(["scenario", "city"]) == 0
    text = capsys.readouterr().out
    assert 'map = "commfield:city.nc"' in text and 'kind = "map"' in text
    toml = tmp_path / "conf" / "city.toml"
    toml.parent.mkdir()
    toml.write_text(text, encoding="utf-8")
    sc = cf.Scenario.from_toml(toml)
    assert sc == cf.Scenario.city()
    assert sc.n_robots >= 2 and sc.workspace.size == (200.0, 200.0)
    assert sc.channel.base == (-50.0, 10.0) and sc.channel.base_height == 8.5
    out = tmp_path / "out"
    args = ["run", str(toml), "--out", str(out), "--no-progress", "--set", "run.T=2.0"]
    assert main(args) == 0
    capsys.readouterr()
    ds = cf.load_run(out / "run.nc").dataset
    with xr.open_dataset(data_dir() / "city.nc") as m:
        h = m["obstacle_height"].transpose("x", "y").values
        snr = m["snr_db"].transpose("x", "y").values
    np.testing.assert_array_equal(ds["obstacle_height"].values, h)
    np.testing.assert_array_equal(ds["snr_db"].values, snr.astype(np.float64))
    ij = np.floor((ds["samples"].values - (-150.0, -100.0)) / 1.0).astype(int)
    assert ds["samples"].shape[0] == 200 and (h[ij[:, 0], ij[:, 1]] == 0).all()
    for name in ("environment", "trajectories", "lambda_bar", "connectivity"):
        assert (out / f"{name}.png").is_file(), name


def test_city_runs_from_a_copy_elsewhere(tmp_path: Path):
    """A scenario naming a map by a relative path finds it beside the TOML file."""
    shutil.copy(data_dir() / "city.nc", tmp_path / "block.nc")
    text = cf.Scenario.city().to_toml().replace('"commfield:city.nc"', '"block.nc"')
    back = cf.Scenario.from_toml(scenario_file(tmp_path, text))
    assert Path(back.channel.map) == tmp_path / "block.nc"
    assert math.isclose(back.channel.base_height, 8.5)
    assert back.replace(**{"channel.map": "commfield:city.nc"}) == cf.Scenario.city()
