"""Files commfield writes: atomic replacement and the CF-1.8 description of a Dataset.

Two concerns, both below every other module (this one imports nothing from commfield
but the test hook :mod:`commfield._phases`):

- :func:`atomic_write` writes a file under a temporary name in the target's directory,
  flushes and fsyncs it, renames it over the target (:func:`os.replace`, atomic on POSIX
  and on Windows within one volume) and fsyncs the directory. A reader sees the old file
  or the new one, never a mixture; a process killed mid-write leaves the old file and a
  temporary named ``.<name>.<pid>.<hex>.tmp`` (hidden, not ending in the target's suffix,
  so that no ``*.nc`` glob picks it up), which the next write of the same target removes.
- The CF helpers give coordinates, flags and grid mappings the attributes of the CF
  conventions (https://cfconventions.org, version 1.8), and :func:`encode_netcdf` /
  :func:`decode_netcdf` turn a Dataset into one that ``cfchecks`` accepts and back
  without changing a value: booleans become ``int8`` flags, string variables fixed-width
  character arrays, and a string-labelled dimension's coordinate a label variable
  (CF 6.1) named ``<dim>_label``.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._phases import checkpoint

__all__ = [
    "CF_CONVENTIONS",
    "atomic_write",
    "atomic_write_text",
    "bool_flag_attrs",
    "cf_dataset",
    "decode_netcdf",
    "encode_netcdf",
    "flag_attrs",
    "grid_mapping_attrs",
    "is_temporary",
    "missing_attrs",
    "remove_stale_temporaries",
    "time_attrs",
    "with_grid_mapping",
    "write_netcdf",
    "xy_attrs",
]

#: The ``Conventions`` attribute of every NetCDF file commfield writes.
CF_CONVENTIONS = "CF-1.8"

_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<tag>[0-9a-f]{12})\.tmp$")
_active: set[Path] = set()  # temporaries this process is writing right now
_active_lock = threading.Lock()


# ------------------------------------------------------------------------- atomic writes
def _temporary_for(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")


def is_temporary(path: str | os.PathLike[str]) -> str | None:
    """The name of the file a temporary of :func:`atomic_write` was to become, else None."""
    m = _TEMP.match(Path(path).name)
    return m.group("name") if m else None


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's) or cannot tell: leave its file alone
    return True


def remove_stale_temporaries(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries of earlier, interrupted writes of ``path``; returns them.

    A temporary is stale when the process that wrote it no longer runs (its pid is in
    the name), or when it is this process's own and no write of it is under way.
    """
    p = Path(path)
    removed: list[Path] = []
    if not p.parent.is_dir():
        return removed
    with _active_lock:
        active = set(_active)
    for q in p.parent.glob(f".{p.name}.*.tmp"):
        m = _TEMP.match(q.name)
        if m is None or m.group("name") != p.name or q in active:
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid() or not _alive(pid):
            with contextlib.suppress(FileNotFoundError):
                q.unlink()
                removed.append(q)
    return removed


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (POSIX; a no-op where directories cannot be opened)."""
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a directory
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike[str], write_fn: Callable[[Path], Any]) -> Path:
    """Write ``path`` through a temporary file, so that it is replaced whole or not at all.

    Parameters
    ----------
    path : path
        The file to write; its directory is created if needed.
    write_fn : callable
        Called with the temporary's path (in the same directory, so the rename stays on
        one file system); it must create and close that file. Anything it raises is
        re-raised after the temporary is removed, and ``path`` is left as it was.

    Returns
    -------
    pathlib.Path
        ``path``.

    Notes
    -----
    Order of operations: remove stale temporaries of ``path``; ``write_fn(tmp)``; fsync
    ``tmp``; :func:`os.replace` ``tmp`` onto ``path``; fsync the directory. A SIGKILL or
    power loss at any point leaves either the old ``path`` or the new one; an exception
    (a KeyboardInterrupt too) before the rename leaves the old ``path`` and no temporary.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(p)
    tmp = _temporary_for(p)
    with _active_lock:
        _active.add(tmp)
    try:
        write_fn(tmp)
        if not tmp.is_file():
            raise RuntimeError(f"atomic_write: the writer of {str(p)!r} did not create {tmp.name}")
        checkpoint(f"write:{p.name}")  # the test hook's phase (commfield._phases)
        _fsync_file(tmp)
        os.replace(tmp, p)
        _fsync_dir(p.parent)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        with _active_lock:
            _active.discard(tmp)
    return p


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_write` (scenario files)."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


# ------------------------------------------------------------------------ CF attributes
def xy_attrs(axis: str, long_name: str | None = None) -> dict[str, str]:
    """Attributes of a projected horizontal coordinate in metres, ``axis`` ``"x"`` or ``"y"``.

    ``standard_name`` is ``projection_x_coordinate`` / ``projection_y_coordinate`` (CF 4.
    and 5.6): the workspace is a plane in metres, whether or not a CRS places it on Earth.
    """
    a = axis.lower()
    if a not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    return {
        "standard_name": f"projection_{a}_coordinate",
        "long_name": long_name or f"cell centre {a}",
        "units": "m",
        "axis": a.upper(),
    }


def time_attrs(epoch: str | None = None, long_name: str = "mission time") -> dict[str, str]:
    """Attributes of a time coordinate in seconds.

    With ``epoch`` (an ISO 8601 date and time, e.g. ``"2024-05-01T09:30:00Z"``) the
    coordinate is a CF time coordinate (CF 4.4): ``units = "seconds since <epoch>"``,
    ``standard_name = "time"``, ``axis = "T"``, ``calendar = "standard"``.

    Without one, which is the case of a simulated mission, it is elapsed time:
    ``units = "s"`` and no ``standard_name``/``axis``. CF 4.4 requires every time
    coordinate (a variable with ``standard_name = "time"`` or ``axis = "T"``) to carry a
    reference date, and ``cfchecks`` reports ``"Invalid units and/or reference time"``
    for ``units = "s"`` with either; inventing a date (1970-01-01) would make CF tools
    show calendar times at which nothing happened, and make xarray decode the values into
    datetimes. ``"s"`` is a valid UDUNITS unit, so the values are still described
    exactly: seconds since the start of the mission.
    """
    if epoch is None:
        return {
            "units": "s",
            "long_name": long_name,
            "comment": "elapsed time since the start of the mission (t = 0); a simulated "
            "mission has no calendar date, so this is not a CF time coordinate (CF 4.4)",
        }
    return {
        "units": f"seconds since {epoch}",
        "standard_name": "time",
        "long_name": long_name,
        "axis": "T",
        "calendar": "standard",
    }


def flag_attrs(meanings: Sequence[str], dtype: Any = np.int8) -> dict[str, Any]:
    """CF 3.5 flag attributes for the values ``0 .. len(meanings) - 1``.

    Each meaning must be one word (CF joins them with blanks): letters, digits, ``_``,
    ``-``, ``.``, ``+``, ``@``.
    """
    bad = [m for m in meanings if not re.fullmatch(r"[A-Za-z0-9_.+\-@]+", m)]
    if bad or not meanings:
        raise ValueError(f"flag meanings must be non-empty single words, got {list(meanings)}")
    return {
        "flag_values": np.arange(len(meanings), dtype=dtype),
        "flag_meanings": " ".join(meanings),
    }


def bool_flag_attrs(false_meaning: str, true_meaning: str) -> dict[str, Any]:
    """Flag attributes of a boolean stored as ``int8`` 0/1 (CF 3.5)."""
    return flag_attrs([false_meaning, true_meaning], dtype=np.int8)


def grid_mapping_attrs(crs: Any) -> dict[str, Any]:
    """The attributes of a CF grid-mapping variable (CF 5.6) for ``crs``.

    ``crs`` is anything :meth:`pyproj.CRS.from_user_input` takes (a ``pyproj.CRS``,
    ``"EPSG:32633"``, WKT, a PROJ string). The result carries ``grid_mapping_name`` and
    the projection's parameters as pyproj's ``to_cf`` gives them, plus ``crs_wkt``.
    Needs pyproj.
    """
    try:
        import pyproj
    except ImportError:  # pragma: no cover - pyproj is a dependency of CRS support
        raise ImportError("a grid_mapping from a CRS needs pyproj (pip install pyproj)") from None
    c = pyproj.CRS.from_user_input(crs)
    attrs: dict[str, Any] = {}
    for k, v in c.to_cf().items():
        attrs[k] = list(v) if isinstance(v, tuple) else v
    attrs.setdefault("crs_wkt", c.to_wkt())
    if "grid_mapping_name" not in attrs:
        raise ValueError(f"CRS {c.name!r} has no CF grid mapping (CF 5.6, Appendix F)")
    return attrs


def with_grid_mapping(ds: Any, crs: Any, name: str = "crs") -> Any:
    """``ds`` with a grid-mapping variable ``name`` for ``crs`` (CF 5.6).

    Every data variable that has both ``x`` and ``y`` dimensions gets
    ``grid_mapping = name``. ``crs = None`` returns ``ds`` unchanged.
    """
    if crs is None:
        return ds
    out = ds.copy()
    out[name] = ((), np.int32(0), grid_mapping_attrs(crs))
    for v in out.data_vars:
        if {"x", "y"} <= set(out[v].dims):
            out[v].attrs["grid_mapping"] = name
    return out


def missing_attrs(ds: Any) -> dict[str, list[str]]:
    """What each variable lacks of what CF asks of it: ``units`` and a ``long_name``.

    A flag variable (``flag_values``) and a string variable need no units, a grid mapping
    neither; a ``standard_name`` stands in for a ``long_name``. Variables that lack
    nothing are left out, so an empty dict means the Dataset is fully described.
    """
    out: dict[str, list[str]] = {}
    for n in ds.variables:
        a = ds[n].attrs
        if "grid_mapping_name" in a:
            continue
        lacks = []
        if ds[n].dtype.kind not in "OUS" and "units" not in a and "flag_values" not in a:
            lacks.append("units")
        if "long_name" not in a and "standard_name" not in a:
            lacks.append("long_name")
        if lacks:
            out[str(n)] = lacks
    return out


def cf_dataset(
    ds: Any,
    title: str,
    crs: Any = None,
    attrs: Mapping[str, Mapping[str, Any]] | None = None,
) -> Any:
    """``ds`` described by CF-1.8, for a Dataset on a commfield grid (fit maps, runs).

    Adds ``Conventions`` and ``title``; gives ``x``/``y`` the attributes of
    :func:`xy_attrs` (keeping a ``long_name`` they have), the ``xy`` label coordinate a
    ``long_name``, each variable named in ``attrs`` those attributes (``{"lambda_bar":
    {"units": "1"}}``), and, with ``crs``, a grid mapping (:func:`with_grid_mapping`).
    Values are not touched; :func:`missing_attrs` tells what is still undescribed.
    """
    out = ds.copy()
    out.attrs["Conventions"] = CF_CONVENTIONS
    out.attrs.setdefault("title", title)
    for axis in ("x", "y"):
        if axis in out.coords:
            own = dict(out[axis].attrs)
            if own.get("units", "m") != "m":
                raise ValueError(
                    f"{axis} must be in metres (units 'm'), has units {own['units']!r}"
                )
            out[axis].attrs = {**xy_attrs(axis, own.pop("long_name", None)), **own}
    if "xy" in out.coords:
        out["xy"].attrs.setdefault("long_name", "position component (the workspace's x and y axes)")
    for name, extra in (attrs or {}).items():
        if name not in out.variables:
            have = ", ".join(sorted(map(str, out.variables)))
            raise ValueError(
                f"cf_dataset: no variable {name!r} to describe; the Dataset has {have}"
            )
        out[name].attrs.update(dict(extra))
    return with_grid_mapping(out, crs)


# ------------------------------------------------------------------- NetCDF en/decoding
_BOOL_MARK = "commfield_dtype"
_LABEL_MARK = "commfield_label_of"
_DIMS_MARK = "commfield_dims"
_ADDED_MARK = "commfield_added_attrs"


def encode_netcdf(ds: Any) -> tuple[Any, dict[str, dict[str, Any]]]:
    """``ds`` as CF wants it on disk, and the ``encoding`` to pass to ``to_netcdf``.

    Its complexity (about 20) is one branch per kind of variable, listed below;
    :func:`decode_netcdf` undoes each.

    - booleans -> ``int8`` with ``commfield_dtype = "bool"`` and the flag attributes they
      have, or ``false true`` (listed in ``commfield_added_attrs``, removed on reading);
    - string variables -> fixed-width ``char`` arrays (``cfchecks`` rejects the NetCDF-4
      ``string`` type), decoded back to ``str`` on reading;
    - the string coordinate of a dimension (``xy``, ``param``) -> a label variable
      ``<dim>_label`` (CF 6.1), since a CF coordinate variable must be numeric;
    - maps stored ``(..., y, x)``, the order CF 2.4 recommends (T, Z, Y, X last), with
      their dimension order in memory in ``commfield_dims``;
    - coordinate variables without ``_FillValue`` (CF 2.5.1).
    """
    out = ds.copy()
    for name in list(out.data_vars):
        dims = tuple(str(d) for d in out[name].dims)
        if "x" in dims and "y" in dims and dims.index("x") < dims.index("y"):
            order = [d for d in dims if d not in ("x", "y")] + ["y", "x"]
            attrs = {**out[name].attrs, _DIMS_MARK: " ".join(dims)}
            out[name] = out[name].transpose(*order)
            out[name].attrs = attrs
    for name in list(out.variables):
        v = out[name]
        if v.dtype == bool:
            attrs = {**v.attrs, _BOOL_MARK: "bool"}
            if "flag_values" not in attrs:
                attrs.update(
                    {**bool_flag_attrs("false", "true"), _ADDED_MARK: "flag_values flag_meanings"}
                )
            out[name] = v.astype(np.int8)
            out[name].attrs = attrs
    labels = [d for d in out.dims if d in out.coords and out[d].dtype.kind in "OUS"]
    for d in labels:
        attrs = {**out[d].attrs, _LABEL_MARK: str(d)}
        values = out[d].values
        out = out.drop_vars(str(d)).assign_coords({f"{d}_label": ((d,), values, attrs)})
    encoding: dict[str, dict[str, Any]] = {}
    for name in out.variables:
        v = out[name]
        if v.dtype.kind in "OUS":
            encoding[str(name)] = {"dtype": "S1"}
        elif name in out.dims or (v.dtype.kind == "f" and name in out.coords):
            encoding[str(name)] = {"_FillValue": None}
    return out, encoding


def decode_netcdf(ds: Any) -> Any:
    """Undo :func:`encode_netcdf` on a Dataset read back from disk.

    Its complexity (about 20) is one branch per kind of variable :func:`encode_netcdf`
    rewrites, each the inverse of the one there; kept side by side so the pair reads as one.
    """
    out = ds
    for name in list(out.data_vars):
        dims = out[name].attrs.get(_DIMS_MARK)
        if isinstance(dims, str) and set(dims.split()) == set(map(str, out[name].dims)):
            attrs = {k: v for k, v in out[name].attrs.items() if k != _DIMS_MARK}
            t = out[name].transpose(*dims.split())
            # C order again, as written: NumPy's sums depend on the memory layout.
            out[name] = t.copy(data=np.ascontiguousarray(t.values))
            out[name].attrs = attrs
    for name in list(out.variables):
        if out[name].attrs.get(_BOOL_MARK) == "bool":
            added = str(out[name].attrs.get(_ADDED_MARK, "")).split()
            drop = {_BOOL_MARK, _ADDED_MARK, *added}
            attrs = {k: v for k, v in out[name].attrs.items() if k not in drop}
            out[name] = out[name].astype(bool)
            out[name].attrs = attrs
    for name in list(out.variables):
        # Character arrays come back as object arrays of str; NetCDF-4 strings as <U.
        v = out[name]
        if v.dtype == object and all(isinstance(e, str) for e in v.values.ravel()):
            out[name] = v.copy(data=np.asarray(v.values, dtype=str))
    for name in list(out.variables):
        dim = out[name].attrs.get(_LABEL_MARK)
        if dim is not None and name in out.coords and out[name].dims == (dim,):
            attrs = {k: v for k, v in out[name].attrs.items() if k != _LABEL_MARK}
            values = out[name].values
            out = out.drop_vars(name).assign_coords({dim: ((dim,), values, attrs)})
    return out


def write_netcdf(
    ds: Any,
    path: str | os.PathLike[str],
    *,
    history: str | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``ds`` as NetCDF-4 (h5netcdf) through :func:`atomic_write`, CF-encoded.

    ``Conventions`` is set to :data:`CF_CONVENTIONS`; ``history``, if given, is appended
    as a new line to the Dataset's own; ``attrs`` are added to the file's global
    attributes (not to ``ds``).
    """
    out, encoding = encode_netcdf(ds)
    out.attrs["Conventions"] = CF_CONVENTIONS
    out.attrs.update(dict(attrs or {}))
    if history:
        old = str(out.attrs.get("history", "")).rstrip("\n")
        out.attrs["history"] = f"{old}\n{history}" if old else history
    return atomic_write(path, lambda tmp: out.to_netcdf(tmp, engine="h5netcdf", encoding=encoding))
