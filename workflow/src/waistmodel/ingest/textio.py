"""What the text readers (TRC, CSV, Nexus CSV, Motion-BIDS) share: bytes to text, line tables,
header checks and quoting a file's content in a message.

Every function is linear in the size of the file and never holds more than the file's bytes and
a few arrays of one number per line: a 2-hour 1000 Hz export is scanned in blocks.

- :func:`read_text_bytes`: the bytes of a text file, UTF-16 (Excel's "Unicode text") recoded
  to UTF-8 and lone CR line ends made LF; binary data refused.
- :func:`text_encoding`: ``utf-8``, ``utf-8-sig`` or ``gb18030``, checked over the whole file;
  undecodable bytes are refused naming the line.
- :func:`line_table`: per line, its start and end offsets and how many separators and quotes
  it holds (numpy, blockwise).
- :func:`check_header_cells`: a header row of at most :data:`MAX_COLUMNS` cells, none named twice.
- :func:`quoted`: file content in a message: truncated, escaped, quoted.
"""

from __future__ import annotations

import codecs
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import refuse_binary

__all__ = [
    "MAX_COLUMNS",
    "LineTable",
    "check_header_cells",
    "line_table",
    "quoted",
    "read_text_bytes",
    "text_encoding",
]

#: the most columns a header row may name: 10,000 markers (the largest real exports, full-body
#: sets with modelled points, name a few thousand); more is refused before any is read
MAX_COLUMNS = 30_000
_BLOCK_BYTES = 32 << 20  # the line scan works on blocks of this size
_SHOWN_CHARACTERS = 40


def quoted(text: str, limit: int = _SHOWN_CHARACTERS) -> str:
    """A piece of a file for a message: at most ``limit`` characters, control characters and
    non-ASCII escaped, in quotes (``'abc'``, ``'a\\x1b[31m…'``).

    >>> quoted("LASI_x"), quoted("a" * 50, 5), quoted("bad\\nline")
    ("'LASI_x'", "'aaaaa…'", "'bad\\\\nline'")
    """
    text = str(text)
    cut = text[:limit]
    shown = cut.encode("unicode_escape").decode("ascii") if not cut.isprintable() else cut
    shown = shown.replace("'", "\\'")
    return f"'{shown}{'…' if len(text) > limit else ''}'"


def read_text_bytes(path: Path, kind: str) -> bytes:
    """The bytes of a text file: UTF-16 with its BOM recoded to UTF-8, lone CR line ends (old
    Mac, mixed edits) made LF; binary data refused (see
    :func:`~waistmodel.ingest.capture.refuse_binary`)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(
            f"{path}: cannot be read ({exc.strerror or exc}); check the file"
        ) from None
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with its BOM (Excel's "Unicode text")
        try:
            raw = raw.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(
                f"{path}: not a {kind} file: its UTF-16 text is damaged at byte {exc.start}"
            ) from None
    refuse_binary(path, raw, kind)
    if raw.count(b"\r") != raw.count(b"\r\n"):
        raw = raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    return raw


def _valid(raw: bytes, encoding: str) -> int | None:
    """None when the whole of ``raw`` decodes in ``encoding``, else the offset of the first bad
    byte (decoded blockwise: no copy of the text is kept)."""
    decoder = codecs.getincrementaldecoder(encoding)()
    view = memoryview(raw)
    for start in range(0, len(raw), _BLOCK_BYTES):
        try:
            decoder.decode(
                view[start : start + _BLOCK_BYTES], final=start + _BLOCK_BYTES >= len(raw)
            )
        except UnicodeDecodeError as exc:
            return start + exc.start
    return None


def text_encoding(path: Path, raw: bytes, kind: str) -> str:
    """``"utf-8-sig"`` (a UTF-8 BOM), ``"utf-8"`` or ``"gb18030"``: the encoding the whole file
    decodes in; refused naming the line of the first undecodable byte."""
    if raw.startswith(b"\xef\xbb\xbf"):
        bad = _valid(raw[3:], "utf-8")
        if bad is None:
            return "utf-8-sig"
        bad += 3
    else:
        bad = _valid(raw, "utf-8")
        if bad is None:
            return "utf-8"
        if _valid(raw, "gb18030") is None:
            return "gb18030"
    line = raw.count(b"\n", 0, bad) + 1
    raise InputError(
        f"{path}: line {line}: bytes that are not UTF-8 text (nor GB18030) at byte {bad}; "
        f"save the {kind} file as UTF-8"
    )


@dataclass(frozen=True)
class LineTable:
    """Per line of a byte buffer (from ``offset``): start and end offsets in the buffer (the LF
    and a CR before it excluded), the number of separators and of quote characters, and whether
    it holds anything but blanks (space, tab, CR)."""

    starts: np.ndarray
    ends: np.ndarray
    separators: np.ndarray
    quotes: np.ndarray
    content: np.ndarray

    @property
    def n_lines(self) -> int:
        """Number of lines."""
        return int(self.starts.size)


def _block_table(block: np.ndarray, separator: int) -> tuple[np.ndarray, ...]:
    newlines = np.flatnonzero(block == 10)
    ends = newlines if block.size == 0 or block[-1] == 10 else np.append(newlines, block.size)
    starts = np.concatenate(([0], newlines + 1))[: ends.size]
    lines = ends.size

    def per_line(mask: np.ndarray) -> np.ndarray:
        at = np.flatnonzero(mask)
        return np.bincount(np.searchsorted(ends, at), minlength=lines)[:lines].astype(np.int32)

    blank = (block == 9) | (block == 10) | (block == 13) | (block == 32)
    content = per_line(~blank) > 0
    separators = per_line(block == separator) if separator else np.zeros(lines, np.int32)
    quotes = per_line(block == 34)
    carriage = (ends > starts) & (block[np.maximum(ends - 1, 0)] == 13)
    return starts, ends - carriage, separators, quotes, content


def line_table(raw: bytes, offset: int = 0, separator: str | None = None) -> LineTable:
    """The :class:`LineTable` of ``raw[offset:]`` (offsets relative to ``raw``), scanned in
    blocks cut at line ends so that the temporary arrays stay small."""
    buffer = np.frombuffer(raw, dtype=np.uint8)
    code = ord(separator) if separator else 0
    parts: list[tuple[np.ndarray, ...]] = []
    start = offset
    while start < buffer.size:
        stop = min(start + _BLOCK_BYTES, buffer.size)
        if stop < buffer.size:
            newline = raw.find(b"\n", stop)
            stop = buffer.size if newline < 0 else newline + 1
        found = _block_table(buffer[start:stop], code)
        parts.append((found[0] + start, found[1] + start, *found[2:]))
        start = stop
    if not parts:
        empty = np.zeros(0, np.int64)
        return LineTable(empty, empty, empty.astype(np.int32), empty.astype(np.int32), empty > 0)
    return LineTable(*(np.concatenate(column) for column in zip(*parts, strict=True)))


def check_header_cells(path: Path, cells: Sequence[str], where: str) -> None:
    """Refuse a header row of more than :data:`MAX_COLUMNS` cells, or one naming a cell twice
    (both checks linear in the number of cells)."""
    if len(cells) > MAX_COLUMNS:
        raise InputError(
            f"{path}: {where} names {len(cells):,} columns, more than the {MAX_COLUMNS:,} a "
            "marker file may hold; check the separators, or export fewer channels"
        )
    counts = Counter(cells)
    repeated = [cell for cell, n in counts.items() if cell and n > 1]
    if repeated:
        shown = ", ".join(quoted(cell) for cell in sorted(repeated)[:5])
        more = f" and {len(repeated) - 5} more" if len(repeated) > 5 else ""
        raise InputError(
            f"{path}: column(s) {shown}{more} appear more than once in {where}; keep one of each"
        )
