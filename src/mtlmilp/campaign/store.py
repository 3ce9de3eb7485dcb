"""``DIR/results.csv``: one row per case, appended and flushed as each case finishes.

Why CSV and not Parquet: a CSV row can be appended and flushed on its own, so every finished case is on
disk the moment it is recorded and an interrupt (Ctrl-C, a killed process, a lost machine) loses at most the
row being written; a Parquet file is written whole (row groups and a footer), so streaming would need a file
per case or a rewrite per case, and it would add pyarrow as a dependency.  Values are plain text: numbers,
``True``/``False``, lists as JSON, empty for none.

On ``--resume`` the file is read back: a last line cut short by a kill is dropped (the case runs again),
and the header must be the campaign's own columns.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..errors import CampaignError

__all__ = ["ResultStore", "read_results", "cell_value"]

RESULTS_FILE = "results.csv"


def cell_value(v: Any) -> str:
    """How a value is written: empty for None/NaN, JSON for lists and tables."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float) or type(v).__name__.startswith("float"):
        f = float(v)
        return "" if math.isnan(f) else repr(f)
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    if hasattr(v, "item"):  # numpy scalars
        return cell_value(v.item())
    return " ".join(str(v).split())


def read_results(path: Path) -> tuple[list[str], list[dict[str, str]], bool]:
    """Header, complete rows, and whether a cut-off last line was dropped.

    Raises
    ------
    CampaignError
        The file is not UTF-8 text or not CSV (one line naming the file and the line).
    """
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise CampaignError(f"{path}: line {line} is not UTF-8 text (byte {data[exc.start]:#04x} at offset "
                            f"{exc.start}); this file was not written by mtlmilp sweep as it is: repair or "
                            "delete that line (its case runs again), or use another --out") from None
    if not text:
        return [], [], False
    lines_ok = text.endswith("\n")
    reader = csv.reader(text.splitlines(keepends=True))
    try:
        rows = list(reader)
    except csv.Error as exc:
        raise CampaignError(f"{path}: line {reader.line_num} is not a CSV row ({exc}); repair or delete that "
                            "line (its case runs again), or use another --out") from None
    header = rows[0]
    body = rows[1:]
    dropped = False
    if body and (not lines_ok or len(body[-1]) != len(header)):
        body = body[:-1]
        dropped = True
    complete = [dict(zip(header, r)) for r in body if len(r) == len(header)]
    dropped = dropped or len(complete) != len(body)
    return header, complete, dropped


class ResultStore:
    """Appends rows to ``DIR/results.csv`` (flushed and fsync'ed per row); knows which case ids it holds."""

    def __init__(self, folder: Path, columns: Sequence[str], resume: bool = False) -> None:
        self.folder = Path(folder)
        self.path = self.folder / RESULTS_FILE
        self.columns = list(columns)
        self.done: dict[str, dict[str, str]] = {}
        self.dropped_partial = False
        self.folder.mkdir(parents=True, exist_ok=True)
        exists = self.path.is_file() and self.path.stat().st_size > 0
        if exists and not resume:
            raise CampaignError(f"{self.path} already exists: pass --resume to continue that campaign, "
                                "or choose another --out")
        if exists:
            header, rows, self.dropped_partial = read_results(self.path)
            if header != self.columns:
                missing = [c for c in self.columns if c not in header]
                extra = [c for c in header if c not in self.columns]
                raise CampaignError(f"{self.path} holds another campaign's columns (missing: "
                                    f"{', '.join(missing) or 'none'}; extra: {', '.join(extra) or 'none'}); "
                                    "use another --out")
            for r in rows:
                self.done.setdefault(r["case_id"], r)
            if self.dropped_partial or len(self.done) != len(rows):
                self._rewrite(list(self.done.values()))
            self._fh = open(self.path, "a", newline="", encoding="utf-8")
        else:
            self._fh = open(self.path, "w", newline="", encoding="utf-8")
            self._writer().writerow(self.columns)
            self._sync()

    def _writer(self):
        return csv.writer(self._fh, lineterminator="\n")

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def _rewrite(self, rows: Iterable[Mapping[str, str]]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(self.columns)
            for r in rows:
                w.writerow([r.get(c, "") for c in self.columns])
        os.replace(tmp, self.path)

    def add(self, row: Mapping[str, Any]) -> bool:
        """Append ``row`` unless its case is already recorded; returns whether it was written."""
        cid = str(row["case_id"])
        if cid in self.done:
            return False
        cells = [cell_value(row.get(c)) for c in self.columns]
        self._writer().writerow(cells)
        self._sync()
        self.done[cid] = dict(zip(self.columns, cells))
        return True

    def discard_if_empty(self) -> None:
        """Close, and remove the file if it holds no row (nothing ran: the next run needs no --resume)."""
        self.close()
        if not self.done and self.path.is_file():
            self.path.unlink()

    def rows(self) -> list[dict[str, str]]:
        return list(self.done.values())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
