"""Tables for the chapters: numbers formatted once, shown as HTML in the book and as text elsewhere.

A chapter builds a :class:`Table` with :func:`table` from rows (a list of
dicts) or columns (a dict of sequences) and a format per column. The cell
text is fixed when the table is built, so the book's HTML and the plain text
that the notebook tests compare show the same digits. Missing values (None,
NaN) print as a stated absence (default an en dash), never as ``nan``;
infinities print as ``∞``.

In the book the table is wrapped in a block that scrolls sideways rather than
running past the page, and numbers are right-aligned in tabular figures.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from numbers import Integral, Real

import pandas as pd

__all__ = ["Table", "table", "format_value"]

Format = str | Callable[[object], str]

_STYLE = (
    "<style>.fosp-table-wrap{max-width:100%;overflow-x:auto;margin:0.5em 0 1em}"
    ".fosp-table{border-collapse:collapse;font-size:0.85em;font-variant-numeric:tabular-nums}"
    ".fosp-table th,.fosp-table td{padding:0.2em 0.6em;white-space:nowrap;text-align:right}"
    ".fosp-table tbody th{text-align:left}"
    ".fosp-table caption{caption-side:top;text-align:left;font-style:italic}</style>"
)


def format_value(value: object, fmt: Format | None = None, missing: str = "–") -> str:
    """The text of one cell.

    Parameters
    ----------
    value : object
        A number, a string, a bool or None.
    fmt : str or callable, optional
        A format spec for numbers (``".3f"``, ``".1%"``, ``"d"``, ``",.0f"``),
        or a function returning the text. Default: ``".4g"`` for floats,
        ``"d"`` for integers.
    missing : str
        Text of None and NaN.

    Examples
    --------
    >>> format_value(0.12345, ".2f"), format_value(float("nan")), format_value(float("inf"))
    ('0.12', '–', '∞')
    """
    if callable(fmt):
        return str(fmt(value))
    if value is None:
        return missing
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, Integral):
        return format(int(value), fmt or "d")
    if isinstance(value, Real):
        v = float(value)
        if math.isnan(v):
            return missing
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return format(v, fmt or ".4g")
    return str(value)


class Table:
    """A table of preformatted cells.

    Attributes
    ----------
    frame : pandas.DataFrame
        The cell texts (all strings); its index holds the row labels if the
        table has them.
    caption : str or None
    show_index : bool
    """

    def __init__(self, frame: pd.DataFrame, caption: str | None = None,
                 show_index: bool = False) -> None:
        self.frame = frame
        self.caption = caption
        self.show_index = show_index

    def _shown(self) -> pd.DataFrame:
        # the row-label header goes in the corner cell, not on a header row of its own
        f = self.frame.copy()
        if self.show_index:
            f.columns.name, f.index.name = f.index.name, None
        return f

    def to_html(self) -> str:
        """The HTML of the book: a right-aligned table in a sideways-scrolling block."""
        body = self._shown().to_html(index=self.show_index, border=0, classes="fosp-table",
                                  escape=True)
        if self.caption:
            head, rest = body.split(">", 1)
            body = f"{head}><caption>{html.escape(self.caption)}</caption>{rest}"
        return f'{_STYLE}<div class="fosp-table-wrap">{body}</div>'

    def _repr_html_(self) -> str:
        return self.to_html()

    def __repr__(self) -> str:
        text = self._shown().to_string(index=self.show_index)
        return f"{self.caption}\n{text}" if self.caption else text

    def __len__(self) -> int:
        return len(self.frame)


def table(
    data: Sequence[Mapping[str, object]] | Mapping[str, Sequence[object]],
    formats: Mapping[str, Format] | None = None,
    *,
    index: str | None = None,
    missing: str = "–",
    caption: str | None = None,
) -> Table:
    """Build a :class:`Table` from rows or columns.

    Parameters
    ----------
    data : list of dict, or dict of sequences
        Rows (one dict per row, keys are column names, in the order of the
        first row) or columns (equal-length sequences).
    formats : mapping, optional
        Column name to format (see :func:`format_value`); other columns use
        the defaults.
    index : str, optional
        Column whose cells label the rows (shown first, left-aligned).
    missing : str
        Text of None and NaN cells.
    caption : str, optional
        Shown above the table.

    Raises
    ------
    ValueError
        If columns differ in length, rows have different keys, or ``formats``
        or ``index`` name an unknown column.

    Examples
    --------
    >>> print(table([{"χ": 0.2, "ITAE": 4317.4}, {"χ": 1.0, "ITAE": None}],
    ...             {"χ": ".1f", "ITAE": ".0f"}))
      χ ITAE
    0.2 4317
    1.0    –
    """
    formats = dict(formats or {})
    if isinstance(data, Mapping):
        names = list(data)
        lengths = {len(data[k]) for k in names}
        if len(lengths) > 1:
            raise ValueError(f"data columns differ in length: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
        rows = [{k: data[k][i] for k in names} for i in range(n)]
    else:
        rows = [dict(r) for r in data]
        names = list(rows[0]) if rows else []
        for i, r in enumerate(rows):
            if list(r) != names:
                raise ValueError(f"row {i} has columns {list(r)}, expected {names}")
    unknown = sorted(set(formats) - set(names))
    if unknown:
        raise ValueError(f"formats names unknown column(s) {unknown}; columns are {names}")
    if index is not None and index not in names:
        raise ValueError(f"index must be one of the columns {names}, got {index!r}")
    cells = {k: [format_value(r[k], formats.get(k), missing) for r in rows] for k in names}
    frame = pd.DataFrame(cells, columns=names)
    if index is not None:
        frame = frame.set_index(index)
    return Table(frame, caption=caption, show_index=index is not None)
