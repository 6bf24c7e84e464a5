"""Per-visit records kept column by column: a few bytes a field instead of a Python object a record.

A cover of 10^6 cells keeps 10^6 photos, 10^6 arrivals and millions of track
samples until the end of the run (the summary, the GeoJSON and the PNG read
them). As dicts and tuples they took about 1.4 GB and slowed the cyclic garbage
collector, which walks every live container; here each field is an
``array.array`` of 8-byte values (strings interned to a small table), and a
record is rebuilt, equal to the one appended, when it is read.

A ``Records`` table reads like the list it replaces: ``len``, iteration,
``table[i]``, ``table[a:b:k]`` (a list), ``table[:] = records`` (a restore), ``==``
against a list. A record that does not fit the columns (another set of keys, a
None in a float field, a value of another type) turns the table into a plain
list of records, so nothing appended is ever changed.
"""

from __future__ import annotations

from array import array

import numpy as np

_NONE = -(1 << 63)  # an int field's None

#: Field kinds: float, int or None, str or None.
FLOAT, INT, STR = "f", "i", "s"


def _fits(kind: str, v) -> bool:
    if kind == FLOAT:
        return type(v) is float or isinstance(v, (float, np.floating)) and not isinstance(v, np.float32)
    if kind == INT:
        return v is None or (type(v) is int or isinstance(v, (int, np.integer))) and not isinstance(v, bool) \
            and _NONE < int(v) < (1 << 63)
    return v is None or type(v) is str


class Records:
    """An append-only table of records with fixed fields (dicts, or tuples with ``tuples=True``)."""

    def __init__(self, fields: dict[str, str], *, tuples: bool = False):
        self.fields = tuple(fields)
        self.kinds = tuple(fields.values())
        self.tuples = tuples
        self._cols = [array("d") if k == FLOAT else array("q") for k in self.kinds]
        self._all_float = all(k == FLOAT for k in self.kinds)
        self._plain = tuple({FLOAT: float, INT: int, STR: str}[k] for k in self.kinds)
        self._strings: list[str | None] = []
        self._string_ids: dict[str | None, int] = {}
        self._list: list | None = None  # set when a record did not fit: then every record is here
        self._n = 0

    # ---- writing -----------------------------------------------------------

    def append(self, record) -> None:
        """Add a record (a dict with exactly ``fields``, in that order, or a tuple of them)."""
        if self._list is not None:
            self._list.append(record)
            return
        if self.tuples and type(record) is tuple and len(record) == len(self.fields) \
                and all(type(v) is float for v in record) and self._all_float:
            for col, v in zip(self._cols, record):  # the track's case: plain floats, no checks to make
                col.append(v)
            self._n += 1
            return
        values = self._values(record)
        if values is None:
            self._list = list(self)
            self._list.append(record)
            return
        done = 0
        try:
            for col, kind, v in zip(self._cols, self.kinds, values):
                if kind == FLOAT:
                    col.append(v)
                elif kind == INT:
                    col.append(_NONE if v is None else int(v))
                else:
                    sid = self._string_ids.get(v)
                    if sid is None:
                        sid = self._string_ids[v] = len(self._strings)
                        self._strings.append(v)
                    col.append(sid)
                done += 1
        except OverflowError:  # an int beyond 64 bits: undo this row, keep records as they are
            for col in self._cols[:done]:
                col.pop()
            self._list = list(self)
            self._list.append(record)
            return
        self._n += 1

    def _values(self, record):
        if self.tuples:
            if type(record) is not tuple or len(record) != len(self.fields):
                return None
            values = record
        else:
            if type(record) is not dict or tuple(record) != self.fields:
                return None
            values = tuple(record.values())
        if all(type(v) is t for v, t in zip(values, self._plain)):  # the usual case: plain Python values
            return values
        for kind, v in zip(self.kinds, values):
            if not _fits(kind, v):
                return None
        return values

    def extend(self, records) -> None:
        """Append every record of ``records``."""
        for r in records:
            self.append(r)

    def clear(self) -> None:
        """No records."""
        self.__init__(dict(zip(self.fields, self.kinds)), tuples=self.tuples)

    def __setitem__(self, index, records) -> None:
        if index != slice(None):
            raise TypeError("a Records table is append-only: only table[:] = records replaces it")
        records = list(records)
        self.clear()
        self.extend(records)

    # ---- reading -----------------------------------------------------------

    def _row(self, i: int):
        values = []
        for col, kind in zip(self._cols, self.kinds):
            v = col[i]
            if kind == INT:
                v = None if v == _NONE else v
            elif kind == STR:
                v = self._strings[v]
            values.append(v)
        return tuple(values) if self.tuples else dict(zip(self.fields, values))

    def __len__(self) -> int:
        return len(self._list) if self._list is not None else self._n

    def __getitem__(self, index):
        if self._list is not None:
            return self._list[index]
        if isinstance(index, slice):
            return [self._row(i) for i in range(*index.indices(self._n))]
        i = int(index)
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError("record index out of range")
        return self._row(i)

    def __iter__(self):
        if self._list is not None:
            return iter(list(self._list))
        return (self._row(i) for i in range(self._n))

    def __eq__(self, other) -> bool:
        if isinstance(other, Records):
            other = list(other)
        return isinstance(other, list) and list(self) == other

    __hash__ = None

    def __repr__(self) -> str:
        return f"Records({len(self)} of {', '.join(self.fields)})"

    def column(self, name: str) -> np.ndarray:
        """One field of every record as an array (float64 or int64; an int field's None is the minimum
        int64). Object dtype once the table holds plain records."""
        k = self.fields.index(name)
        if self._list is not None:
            return np.array([r[k] if self.tuples else r.get(name) for r in self._list], dtype=object)
        kind = self.kinds[k]
        if kind == STR:
            return np.array([self._strings[s] for s in self._cols[k]], dtype=object)
        return np.frombuffer(self._cols[k], dtype=np.float64 if kind == FLOAT else np.int64).copy()

    @property
    def nbytes(self) -> int:
        """Bytes of the columns (the plain list, if any, not counted)."""
        return sum(c.itemsize * len(c) for c in self._cols)


def photo_records() -> Records:
    """The layer's photos: time, action label, location (index, row, col), lat/lon, x/y, heading."""
    return Records({"t": FLOAT, "action": STR, "index": INT, "row": INT, "col": INT, "lat": FLOAT, "lon": FLOAT,
                    "x": FLOAT, "y": FLOAT, "heading": FLOAT})


def arrival_records() -> Records:
    """The layer's arrivals: time, location (index, row, col), lat/lon."""
    return Records({"t": FLOAT, "index": INT, "row": INT, "col": INT, "lat": FLOAT, "lon": FLOAT})


def track_records() -> Records:
    """A vehicle's track: (t, x, y, alt, heading) tuples."""
    return Records({"t": FLOAT, "x": FLOAT, "y": FLOAT, "alt": FLOAT, "heading": FLOAT}, tuples=True)
