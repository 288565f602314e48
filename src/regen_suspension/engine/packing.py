"""Named arrays as views of one float64 and one int64 buffer, so that a compiled step takes
a handful of arguments: numba's dispatch costs about 45 ns per array argument, and the
kernel with the environments' bookkeeping would take about fifty (for one car, more than the
bookkeeping itself; ``docs/performance.md``).

The int buffer opens with a header, four integers per array (offset in its buffer, then up to
three dimensions), from which compiled code rebuilds each view by its slot number
(:func:`view1` .. :func:`view3`). The views Python holds and the ones compiled code rebuilds
are the same memory: either side sees the other's writes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np

_HEAD = 4  # header integers per array
_ALIGN = 8  # each array starts a multiple of 8 elements (64 bytes) from its buffer's start


class IncompatibleStateError(ValueError):
    """A pickled simulator or task from code before its state was packed (or another
    layout): this code cannot restore it."""


class Slot(NamedTuple):
    """One array of a pack: its name, its dtype (float64 or int64), the attribute of the
    pack's owner that is its view (None: only compiled code reads it), and what it holds."""

    name: str
    dtype: type
    attribute: str | None
    meaning: str


class PackLayout:
    """A pack's declaration: its slots, the one list that orders the buffers, numbers the
    slots for compiled readers (:meth:`slot`), builds the pack (:meth:`pack`) and names the
    owner's attributes that are its views (:attr:`attributes`). The floats take the first
    slot numbers, in the declared order, then the ints."""

    def __init__(self, slots: Sequence[Slot]) -> None:
        for s in slots:
            if s.dtype not in (np.float64, np.int64):
                raise ValueError(f"slot {s.name}: dtype {s.dtype} (float64 or int64)")
        self.slots = tuple(s for s in slots if s.dtype is np.float64) + tuple(
            s for s in slots if s.dtype is np.int64
        )
        self.names = tuple(s.name for s in self.slots)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"pack layout: repeated names in {self.names}")
        #: the owner's attributes that are views of the pack: attribute -> slot name
        self.attributes = {s.attribute: s.name for s in self.slots if s.attribute}

    def slot(self, name: str) -> int:
        """The slot number of ``name`` (a compile-time constant of the readers)."""
        return self.names.index(name)

    def pack(self, arrays: dict[str, np.ndarray]) -> Pack:
        """A pack of ``arrays``, one per slot, by name."""
        missing = [n for n in self.names if n not in arrays]
        unknown = [n for n in arrays if n not in self.names]
        if missing or unknown:
            raise ValueError(f"pack: missing arrays {missing}, unknown arrays {unknown}")
        floats = [(s.name, arrays[s.name]) for s in self.slots if s.dtype is np.float64]
        ints = [(s.name, arrays[s.name]) for s in self.slots if s.dtype is np.int64]
        return Pack(floats, ints)


class Pack:
    """Arrays ``floats`` (float64) and ``ints`` (int64), each ``(name, initial contents)``, in
    that order, copied into :attr:`float_buffer` and :attr:`int_buffer`: slot ``k`` is the
    ``k``-th array, floats first. :attr:`views` maps each name to its view (same shape)."""

    def __init__(
        self,
        floats: Sequence[tuple[str, np.ndarray]],
        ints: Sequence[tuple[str, np.ndarray]] = (),
    ) -> None:
        named = [(name, np.asarray(a, dtype=np.float64)) for name, a in floats]
        named += [(name, np.asarray(a, dtype=np.int64)) for name, a in ints]
        names = [name for name, _ in named]
        if len(set(names)) != len(names):
            raise ValueError(f"pack: repeated names in {names}")
        for name, array in named:
            if array.ndim > 3:
                raise ValueError(f"pack: {name} has {array.ndim} dimensions (at most 3)")
        header = _aligned(_HEAD * len(named))
        offsets, ends = [], {np.float64: 0, np.int64: header}
        for _, array in named:
            kind = array.dtype.type
            offsets.append(ends[kind])
            ends[kind] = _aligned(ends[kind] + array.size)
        self.float_buffer = np.zeros(max(ends[np.float64], 1))
        self.int_buffer = np.zeros(ends[np.int64], dtype=np.int64)
        self._layout = [(name, array.dtype == np.float64, offset, array.shape)
                        for (name, array), offset in zip(named, offsets, strict=True)]  # fmt: skip
        for slot, (_, _, offset, shape) in enumerate(self._layout):
            head = self.int_buffer[_HEAD * slot : _HEAD * (slot + 1)]
            head[0] = offset
            head[1 : 1 + len(shape)] = shape
        self._make_views()
        for name, array in named:
            self.views[name][...] = array

    def _make_views(self) -> None:
        self.views: dict[str, np.ndarray] = {}
        for name, is_float, offset, shape in self._layout:
            buffer = self.float_buffer if is_float else self.int_buffer
            self.views[name] = buffer[offset : offset + math.prod(shape)].reshape(shape)

    # pickle keeps a view as a copy of its own: the buffers travel, the views are made anew
    # (an owner re-takes its attributes from them: see the simulator's and task's setstate)
    def __getstate__(self) -> dict:
        return {key: value for key, value in self.__dict__.items() if key != "views"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()


def _aligned(size: int) -> int:
    return -(-size // _ALIGN) * _ALIGN


@numba.njit(inline="always", cache=True, error_model="numpy")
def view1(buffer, head, slot):
    """Slot ``slot``'s 1-d view of ``buffer`` (its pack's float or int buffer; ``head``: the
    int buffer)."""
    start = head[_HEAD * slot]
    return buffer[start : start + head[_HEAD * slot + 1]]


@numba.njit(inline="always", cache=True, error_model="numpy")
def view2(buffer, head, slot):
    """Slot ``slot``'s 2-d view (C order)."""
    start, rows, cols = head[_HEAD * slot], head[_HEAD * slot + 1], head[_HEAD * slot + 2]
    return buffer[start : start + rows * cols].reshape((rows, cols))


@numba.njit(inline="always", cache=True, error_model="numpy")
def view3(buffer, head, slot):
    """Slot ``slot``'s 3-d view (C order)."""
    start = head[_HEAD * slot]
    n0, n1, n2 = head[_HEAD * slot + 1], head[_HEAD * slot + 2], head[_HEAD * slot + 3]
    return buffer[start : start + n0 * n1 * n2].reshape((n0, n1, n2))
