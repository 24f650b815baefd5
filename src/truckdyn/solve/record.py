"""The labelled outputs of a run as plain numpy arrays: :class:`RunRecord`.

:func:`truckdyn.solve.simulate.simulate` returns an :class:`xarray.Dataset`; with
``as_record=True`` it returns the same variables, coordinates and attributes as a
:class:`RunRecord` instead, which answers the part of the Dataset interface the run metrics use
(``ds[name].values``, ``ds.name.values``, ``name in ds``, ``ds.data_vars``, ``ds.attrs``), so
that :func:`truckdyn.analysis.chapter.evaluate_run` (the one definition of the run metrics)
reads either. It exists for start-up time: importing xarray (and through it pandas, pyarrow
and dask) costs 0.5-1 s, more than a minute-long run, when a command only prints metrics
(``truckdyn simulate --json``). :meth:`RunRecord.to_dataset` is the one place a run's dataset is
built.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Mapping
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import xarray as xr


class RunVariable:
    """One variable or coordinate: ``dims`` (tuple of names), ``values`` (array), ``attrs``."""

    __slots__ = ("attrs", "dims", "values")

    def __init__(self, dims: str | tuple[str, ...], values: Any,
                 attrs: Mapping[str, Any] | None = None) -> None:
        self.dims = (dims,) if isinstance(dims, str) else tuple(dims)
        self.values = np.asarray(values)
        self.attrs = dict(attrs or {})

    def __len__(self) -> int:
        return len(self.values)

    def __getitem__(self, index: Any) -> Any:
        return self.values[index]

    def as_tuple(self) -> tuple[tuple[str, ...], np.ndarray, dict[str, Any]]:
        return self.dims, self.values, self.attrs


class RunRecord:
    """A run's variables (``data_vars``), coordinates (``coords``) and ``attrs`` without xarray.

    Built from the ``(dims, values[, attrs])`` tuples an :class:`xarray.Dataset` is built from;
    values are kept as given (no copy), lists become numpy arrays as xarray makes them.
    """

    def __init__(self, data_vars: Mapping[str, Any], coords: Mapping[str, Any],
                 attrs: Mapping[str, Any] | None = None) -> None:
        self.data_vars: dict[str, RunVariable] = {k: _variable(v) for k, v in data_vars.items()}
        self.coords: dict[str, RunVariable] = {k: _variable(v) for k, v in coords.items()}
        self.attrs: dict[str, Any] = dict(attrs or {})

    def __contains__(self, name: object) -> bool:
        return name in self.data_vars or name in self.coords

    def __getitem__(self, name: str) -> RunVariable:
        if name in self.data_vars:
            return self.data_vars[name]
        if name in self.coords:
            return self.coords[name]
        raise KeyError(name)

    def __getattr__(self, name: str) -> RunVariable:
        if name.startswith("_") or name in ("data_vars", "coords", "attrs"):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"run record has no variable {name!r}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.data_vars)

    def to_dataset(self) -> xr.Dataset:
        """The :class:`xarray.Dataset` of the run (the arrays are shared, not copied).

        The indexes of the labelled dimensions (elements, coordinates, tyres...) are the same
        for every run of a vehicle: they are built once (:func:`_label_index`) and shared,
        which halves the dataset's construction (about 1 ms a run)."""
        import xarray as xr

        coords = {k: v.as_tuple() for k, v in self.coords.items()}
        indexes = {k: _label_index(k, v) for k, v in self.coords.items() if v.dims == (k,)}
        ds = xr.Dataset(data_vars={k: v.as_tuple() for k, v in self.data_vars.items()},
                        coords=xr.Coordinates(coords, indexes=indexes))
        ds.attrs.update(self.attrs)
        return ds


def _label_index(name: str, var: RunVariable) -> Any:
    """xarray's default index of the dimension coordinate ``name`` (as xarray builds it),
    kept for labels (strings: :func:`_labels_index`) and built afresh for numbers (the run's
    time)."""
    if var.values.dtype.kind in "OUS":
        return _labels_index(name, tuple(var.values.tolist()))
    return _pandas_index(name, var.values)


@lru_cache(maxsize=256)
def _labels_index(name: str, labels: tuple[Any, ...]) -> Any:
    return _pandas_index(name, np.asarray(labels))


def _pandas_index(name: str, values: np.ndarray) -> Any:
    import xarray as xr
    from xarray.indexes import PandasIndex

    return PandasIndex.from_variables({name: xr.Variable((name,), values)}, options={})


def _variable(v: Any) -> RunVariable:
    if isinstance(v, RunVariable):
        return v
    if isinstance(v, tuple) and 2 <= len(v) <= 3:
        return RunVariable(*v)
    raise TypeError(f"expected (dims, values[, attrs]), got {type(v).__name__}")


def is_run_data(obj: Any) -> bool:
    """Whether ``obj`` is a :class:`RunRecord` or an :class:`xarray.Dataset` (checked without
    importing xarray: when it is not imported, nothing can be a Dataset)."""
    if isinstance(obj, RunRecord):
        return True
    xr = sys.modules.get("xarray")
    return xr is not None and isinstance(obj, xr.Dataset)


__all__ = ["RunRecord", "RunVariable", "is_run_data"]
