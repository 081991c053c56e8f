"""``run_cached`` for the peers' grids, and a serial executor.

``run_cached`` is :func:`mobman.tables.run_cached` (also
:func:`mobman.atlas.run_cached`): tasks in batches on any executor, a table
checked on load (parameters, row count, columns, dtypes, content hash),
every bad file a miss, a warning and the table when it cannot be written;
the CSV and its JSON written as one pair under a folder lock, every cell
(strings such as ``"NA"`` included) read back as it was computed.
"""

import concurrent.futures as cf

import numpy as np

from ..tables import run_cached

__all__ = ["run_cached", "SerialExecutor", "flat_columns", "p_cells",
           "unflatten_p"]


def flat_columns(columns, size, dtypes):
    """(p columns, flat columns, their dtypes) of a table whose column
    ``p`` (a coefficient vector of `size`) is stored as p0 .. p{size-1}.

    `columns` are the table's columns (``p`` among them); `dtypes` those
    of its columns that are not float.
    """
    ps = [f"p{i}" for i in range(size)]
    flat = [c for c in columns if c != "p"] + ps
    return ps, flat, {**{c: float for c in flat}, **dtypes}


def p_cells(p, size):
    """The cells p0 .. p{size-1} of a row: p as floats, NaN for None."""
    return tuple(map(float, p if p is not None else np.full(size, np.nan)))


def unflatten_p(flat, p_columns):
    """The table `flat` with its p columns back in one column ``p`` (an
    array per row, None where every cell is NaN); its attrs kept."""
    ps = flat[p_columns].to_numpy()
    table = flat.drop(columns=p_columns)
    table["p"] = [None if np.isnan(p).all() else p for p in ps]
    table.attrs.update(flat.attrs)
    return table


class SerialExecutor(cf.Executor):
    """Runs each task at submission, in this process (one warm process)."""

    def submit(self, fn, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller by result()
            fut.set_exception(exc)
        return fut
