"""What the text readers (TRC, CSV, Nexus CSV, Motion-BIDS) share: bytes to text, line tables,
header checks and quoting a file's content in a message.

Every function is linear in the size of the file and streams it in blocks: none holds the file's
bytes, only a few arrays of one number per line (a 2-hour 1000 Hz export stays on disk).

- :func:`open_text_file`: a :class:`TextSource` for a text file (read from disk in blocks;
  UTF-16, Excel's "Unicode text", recoded to UTF-8 and lone CR line ends made LF, in memory);
  binary data refused.
- :func:`text_encoding`: ``utf-8``, ``utf-8-sig`` or ``gb18030``, checked over the whole file;
  undecodable bytes are refused naming the line.
- :func:`line_table`: per line, its start and end offsets and how many separators and quotes
  it holds (numpy, blockwise).
- :func:`check_header_cells`: a header row of at most :data:`MAX_COLUMNS` cells, none named twice.
- :func:`quoted`: file content in a message: truncated, escaped, quoted.
"""

from __future__ import annotations

import codecs
import io
import itertools
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import refuse_binary

__all__ = [
    "MAX_COLUMNS",
    "MISSING_WORDS",
    "LineTable",
    "TextSource",
    "check_header_cells",
    "head_lines",
    "iter_lines",
    "line_table",
    "open_text_file",
    "quoted",
    "text_encoding",
]

#: the most columns a header row may name: 10,000 markers (the largest real exports, full-body
#: sets with modelled points, name a few thousand); more is refused before any is read
MAX_COLUMNS = 30_000
#: cells that mean "no value" in the text exports of capture software, besides an empty cell:
#: NaN in any letter case, with or without a sign (OpenSim writes ``NaN``, other tools ``nan``,
#: ``NAN`` or ``Nan``), and the words of MSVC's printf (``1.#INF``, ``-1.#IND``, ``1.#QNAN``);
#: pandas reads ``inf``/``Infinity`` in any case by itself. Infinite and missing samples both
#: end as NaN (:func:`~waistmodel.ingest.capture.finish_points`).
MISSING_WORDS: tuple[str, ...] = (
    *(
        sign + "".join(cased)
        for sign in ("", "-", "+")
        for cased in itertools.product(*"nN aA nN".split())
    ),
    *("1.#INF", "-1.#INF", "1.#IND", "-1.#IND", "1.#QNAN", "-1.#QNAN"),
)
_BLOCK_BYTES = 4 << 20  # the line scan works on blocks of this size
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


class TextSource:
    """A text file's bytes, read from disk as needed (or held, when they had to be recoded).

    ``size`` is the number of bytes; :meth:`read` gives a range, :meth:`blocks` the whole in
    blocks cut anywhere, :meth:`open` a binary handle for pandas.
    """

    def __init__(self, path: Path, data: bytes | None = None) -> None:
        self.path = path
        self.data = data
        self.size = len(data) if data is not None else path.stat().st_size

    def read(self, start: int, stop: int) -> bytes:
        """Bytes ``start`` to ``stop`` (clipped to the file)."""
        start, stop = max(0, start), min(stop, self.size)
        if stop <= start:
            return b""
        if self.data is not None:
            return self.data[start:stop]
        with self.path.open("rb") as handle:
            handle.seek(start)
            return handle.read(stop - start)

    def blocks(self, start: int = 0, size: int = 0) -> Iterator[tuple[int, bytes]]:
        """(offset, bytes) of consecutive blocks from ``start`` to the end."""
        size = size or _BLOCK_BYTES
        if self.data is not None:
            for offset in range(start, self.size, size):
                yield offset, self.data[offset : offset + size]
            return
        with self.path.open("rb") as handle:
            handle.seek(start)
            offset = start
            while block := handle.read(size):
                yield offset, block
                offset += len(block)

    def open(self) -> BinaryIO:
        """A binary handle at byte 0 (the caller closes it)."""
        return io.BytesIO(self.data) if self.data is not None else self.path.open("rb")

    def find(self, sub: bytes, start: int) -> int:
        """Offset of the first ``sub`` (one byte) at or after ``start``, or -1."""
        for offset, block in self.blocks(start, 1 << 16):
            found = block.find(sub)
            if found >= 0:
                return offset + found
        return -1


def _lone_carriage_returns(source: TextSource) -> bool:
    previous = b""
    for _, block in source.blocks():
        joined = previous + block
        if joined.count(b"\r") != joined.count(b"\r\n") + (joined.endswith(b"\r")):
            return True
        previous = joined[-1:] if joined.endswith(b"\r") else b""
    return previous == b"\r"


def open_text_file(path: Path, kind: str) -> TextSource:
    """A text file as a :class:`TextSource`: UTF-16 with its BOM recoded to UTF-8, lone CR line
    ends (old Mac, mixed edits) made LF; binary data refused (see
    :func:`~waistmodel.ingest.capture.refuse_binary`)."""
    try:
        source = TextSource(path)
        head = source.read(0, 4096)
    except OSError as exc:
        raise InputError(
            f"{path}: cannot be read ({exc.strerror or exc}); check the file"
        ) from None
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with its BOM (Excel's "Unicode text")
        try:
            raw = path.read_bytes().decode("utf-16").encode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(
                f"{path}: not a {kind} file: its UTF-16 text is damaged at byte {exc.start}"
            ) from None
        source, head = TextSource(path, raw), raw[:4096]
    refuse_binary(path, head, kind)
    if _lone_carriage_returns(source):
        raw = source.read(0, source.size)
        source = TextSource(path, raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n"))
    return source


def _valid(source: TextSource, encoding: str, start: int = 0) -> int | None:
    """None when the whole of the file from ``start`` decodes in ``encoding``, else the offset
    of the first bad byte (decoded blockwise: no copy of the text is kept)."""
    decoder = codecs.getincrementaldecoder(encoding)()
    for offset, block in source.blocks(start):
        try:
            decoder.decode(block)
        except UnicodeDecodeError as exc:
            return offset + max(exc.start, 0)
    try:
        decoder.decode(b"", final=True)
    except UnicodeDecodeError:
        return source.size - 1
    return None


def text_encoding(path: Path, source: TextSource, kind: str) -> str:
    """``"utf-8-sig"`` (a UTF-8 BOM), ``"utf-8"`` or ``"gb18030"``: the encoding the whole file
    decodes in; refused naming the line of the first undecodable byte."""
    if source.read(0, 3) == b"\xef\xbb\xbf":
        bad = _valid(source, "utf-8", 3)
        if bad is None:
            return "utf-8-sig"
    else:
        bad = _valid(source, "utf-8")
        if bad is None:
            return "utf-8"
        if _valid(source, "gb18030") is None:
            return "gb18030"
    line = sum(block.count(b"\n") for _, block in _before(source, bad)) + 1
    raise InputError(
        f"{path}: line {line}: bytes that are not UTF-8 text (nor GB18030) at byte {bad}; "
        f"save the {kind} file as UTF-8"
    )


def _before(source: TextSource, stop: int) -> Iterator[tuple[int, bytes]]:
    for offset, block in source.blocks():
        if offset >= stop:
            return
        yield offset, block[: stop - offset]


def iter_lines(source: TextSource, encoding: str, start: int = 0) -> Iterator[tuple[str, int]]:
    """(line, offset after it) from byte ``start`` on, one at a time (CR/LF removed)."""
    position = start
    while position < source.size:
        end = source.find(b"\n", position)
        end = source.size if end < 0 else end
        text = source.read(position, end).decode(encoding, errors="replace")
        position = end + 1
        yield text.removeprefix("\ufeff").rstrip("\r"), min(position, source.size)


def head_lines(
    source: TextSource, encoding: str, count: int, start: int = 0
) -> tuple[list[str], int]:
    """The first ``count`` lines from byte ``start`` (CR/LF removed) and the offset after them."""
    lines, position = [], start
    for line, after in iter_lines(source, encoding, start):
        lines.append(line)
        position = after
        if len(lines) == count:
            break
    return lines, position


@dataclass(frozen=True)
class LineTable:
    """Per line of a file (from ``offset``): start and end offsets in the file (the LF and a CR
    before it excluded), the number of separators, of quote characters and of runs of non-blank
    characters (tokens), whether it holds anything but blanks (space, tab, CR), and its last
    byte before the end (0 for an empty line)."""

    starts: np.ndarray
    ends: np.ndarray
    separators: np.ndarray
    quotes: np.ndarray
    tokens: np.ndarray
    content: np.ndarray
    last: np.ndarray

    @property
    def n_lines(self) -> int:
        """Number of lines."""
        return int(self.starts.size)


def _block_table(
    block: np.ndarray, separator: int, separator_blank: bool = False
) -> tuple[np.ndarray, ...]:
    newlines = np.flatnonzero(block == 10)
    ends = newlines if block[-1] == 10 else np.append(newlines, block.size)
    starts = np.concatenate(([0], newlines + 1))[: ends.size]

    def per_line(mask: np.ndarray) -> np.ndarray:
        # each line's segment runs from its start to the next one's (its LF included), never
        # empty: one sum per line, no array of positions
        return np.add.reduceat(mask, starts, dtype=np.int32)

    filled = block == 32
    filled |= block == 9
    filled |= block == 10
    filled |= block == 13
    if separator_blank and separator:
        filled |= block == separator
    np.logical_not(filled, out=filled)
    tokens = per_line(filled & ~np.concatenate(([False], filled[:-1])))
    del filled
    separators = per_line(block == separator) if separator else np.zeros(ends.size, np.int32)
    quotes = per_line(block == 34)
    carriage = (ends > starts) & (block[np.maximum(ends - 1, 0)] == 13)
    ends = ends - carriage
    last = np.where(ends > starts, block[np.maximum(ends - 1, 0)], 0).astype(np.uint8)
    return starts, ends, separators, quotes, tokens, tokens > 0, last


def line_table(
    source: TextSource,
    offset: int = 0,
    separator: str | None = None,
    *,
    separator_blank: bool = False,
) -> LineTable:
    """The :class:`LineTable` of the file from byte ``offset`` (offsets are the file's), read
    in blocks cut at line ends so that the temporary arrays stay small. ``separator_blank``:
    the separator counts as blank space (a line of commas only holds nothing)."""
    code = ord(separator) if separator else 0
    parts: list[tuple[np.ndarray, ...]] = []
    pending: list[bytes] = []  # the start of a line longer than a block, joined once it ends
    carry_at = offset
    for _, block in source.blocks(offset):
        if block.rfind(b"\n") < 0:
            pending.append(block)
            continue
        joined = b"".join([*pending, block]) if pending else block
        pending = []
        cut = joined.rfind(b"\n") + 1
        found = _block_table(np.frombuffer(joined, np.uint8, count=cut), code, separator_blank)
        parts.append((found[0] + carry_at, found[1] + carry_at, *found[2:]))
        if cut < len(joined):
            pending.append(joined[cut:])
        carry_at += cut
    carry = b"".join(pending)
    if carry:
        found = _block_table(np.frombuffer(carry, np.uint8), code, separator_blank)
        parts.append((found[0] + carry_at, found[1] + carry_at, *found[2:]))
    if not parts:
        empty = np.zeros(0, np.int64)
        small = empty.astype(np.int32)
        return LineTable(empty, empty, small, small, small, empty > 0, empty.astype(np.uint8))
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
