"""Writing a sweep's rows to Parquet chunk by chunk, so that 10^6 rows need bounded memory."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError

__all__ = ["ParquetSink", "SweepOutput"]


@dataclasses.dataclass(frozen=True)
class SweepOutput:
    """What ``sweep(..., out=path)`` returns: the rows are in the file, not in memory.

    ``rows_written`` counts the finished rows on disk (all ``rows`` unless ``interrupted``);
    ``terminations`` counts them by termination name; ``elapsed`` is the whole call and
    ``run_elapsed`` the runs alone (seconds); ``theory_params`` as ``df.attrs["theory_params"]``.
    Read the table back with ``pandas.read_parquet(path)`` (its ``row`` column is the grid position).
    """

    path: Path
    rows: int
    rows_written: int
    interrupted: bool
    elapsed: float
    run_elapsed: float
    terminations: dict[str, int]
    theory_params: dict | None


class ParquetSink:
    """Appends DataFrames of rows to one Parquet file (one row group each), schema of the first."""

    def __init__(self, path: str | os.PathLike) -> None:
        try:  # imported here, with the set-up, rather than at the first chunk
            import pyarrow  # noqa: F401
            import pyarrow.parquet  # noqa: F401
        except ImportError:
            raise InvalidInputError("out=: writing Parquet needs pyarrow (pip install pyarrow)") from None
        self.path = Path(path)
        self.rows = 0
        self.terminations: dict[str, int] = {}
        self._writer: Any = None
        self._schema: Any = None

    def write(self, df: Any) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if len(df) == 0:
            return
        table = pa.Table.from_pandas(df, preserve_index=False)
        if self._writer is None:
            fields = [pa.field(f.name, pa.string()) if f.name in ("error", "termination") else f
                      for f in table.schema]
            self._schema = pa.schema(fields)
            self._writer = pq.ParquetWriter(self.path, self._schema)
        self._writer.write_table(table.cast(self._schema))
        self.rows += len(df)
        for k, v in df["termination"].value_counts().items():
            self.terminations[str(k)] = self.terminations.get(str(k), 0) + int(v)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
