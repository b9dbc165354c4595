"""Is an MCAP file the file that was written? Its CRCs and framing, checked before it is read.

Example:
    >>> import os, tempfile
    >>> from neme.io.mcap_integrity import check_file
    >>> # check_file("data/demo/recordings/s01_session1.mcap")   # raises McapIntegrityError
    >>> # Integrity(data_crc=True, summary_crc=True, ...)           # what could be verified

The MCAP format carries three CRC-32s (https://mcap.dev/spec): one per chunk (of its records,
uncompressed), one of the whole data section (from the leading magic up to the Data End
record), and one of the summary section with the footer's offsets. A writer may leave any of
them 0 ("not computed"). NeME writes all three, so **any byte changed anywhere in a file NeME
wrote is detected**. Files from other writers are checked as far as they allow: every chunk
read is checked against its CRC when it has one (a zero CRC is reported in
:class:`Integrity`), and the framing (magic, footer, Data End record, chunk offsets and
lengths) always.

:func:`check_file` verifies the file-level parts (magic, footer, summary CRC, data-section
CRC) in one sequential pass over a memory map; :func:`check_chunk` verifies one chunk record
and returns its records, uncompressed. Every problem raises :class:`McapIntegrityError` with
the file, the byte offset and what did not match.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from neme.io import McapFormatError

MAGIC = b"\x89MCAP0\r\n"
OP_FOOTER, OP_CHUNK, OP_DATA_END = 0x02, 0x06, 0x0F
_RECORD = struct.Struct("<BQ")  # opcode, content length
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary_start, summary_offset_start, crc
_FOOTER_SIZE = _FOOTER.size  # 29
_DATA_END_SIZE = _RECORD.size + 4  # 13
_CRC_BLOCK = 8 << 20  # bytes per crc32 call (keeps the GIL released in long stretches)


class McapIntegrityError(McapFormatError):
    """A file whose bytes are not those its writer wrote (a CRC or the framing disagrees)."""


@dataclass(frozen=True)
class Integrity:
    """What :func:`check_file` could verify: each CRC True (matched) or False (the writer left
    it 0); ``size`` in bytes, ``summary_start`` (0: no summary section)."""

    size: int
    data_crc: bool
    summary_crc: bool
    summary_start: int


def _crc(buf, start: int, end: int, value: int = 0) -> int:
    view = memoryview(buf)
    for a in range(start, end, _CRC_BLOCK):
        value = zlib.crc32(view[a : min(a + _CRC_BLOCK, end)], value)
    return value


def check_buffer(buf, path: str | os.PathLike = "<bytes>", *, data: bool = True) -> Integrity:
    """:func:`check_file` of bytes already in memory (a ``bytes`` or a memory map)."""
    size = len(buf)
    where = str(path)
    if size < 2 * len(MAGIC) + _FOOTER_SIZE:
        raise McapIntegrityError(f"{where}: {size} bytes is too short for an MCAP file")
    if bytes(buf[: len(MAGIC)]) != MAGIC:
        raise McapIntegrityError(f"{where}: does not start with the MCAP magic bytes")
    if bytes(buf[size - len(MAGIC) :]) != MAGIC:
        raise McapIntegrityError(
            f"{where}: does not end with the MCAP magic bytes (truncated or damaged at the end)"
        )
    at = size - len(MAGIC) - _FOOTER_SIZE
    op, length, summary_start, summary_offset_start, summary_crc = _FOOTER.unpack_from(buf, at)
    if op != OP_FOOTER or length != _FOOTER_SIZE - _RECORD.size:
        raise McapIntegrityError(f"{where}: no footer record at byte {at} (damaged end)")
    if not (0 <= summary_start <= at and 0 <= summary_offset_start <= at):
        raise McapIntegrityError(
            f"{where}: the footer points outside the file (summary at byte {summary_start}, "
            f"offsets at {summary_offset_start}, footer at {at})"
        )
    if summary_crc:
        start = summary_start or at
        got = _crc(buf, start, at + _FOOTER_SIZE - 4)
        if got != summary_crc:
            raise McapIntegrityError(
                f"{where}: the summary section (bytes {start} to {at}) fails its CRC check "
                f"(stored {summary_crc:08x}, computed {got:08x}): the file is damaged"
            )
    end = (summary_start or at) - _DATA_END_SIZE
    if end < len(MAGIC):
        raise McapIntegrityError(f"{where}: no room for a data section before byte {end}")
    op, length = _RECORD.unpack_from(buf, end)
    if op != OP_DATA_END or length != 4:
        raise McapIntegrityError(
            f"{where}: no Data End record at byte {end}, where the footer says the data "
            "section ends (the file is damaged)"
        )
    (data_crc,) = struct.unpack_from("<I", buf, end + _RECORD.size)
    if data_crc and data:
        got = _crc(buf, 0, end)
        if got != data_crc:
            raise McapIntegrityError(
                f"{where}: the data section (bytes 0 to {end}) fails its CRC check "
                f"(stored {data_crc:08x}, computed {got:08x}): the file is damaged"
            )
    return Integrity(size, bool(data_crc) and data, bool(summary_crc), int(summary_start))


def check_file(path: str | os.PathLike, *, data: bool = True) -> Integrity:
    """Verify the magic bytes, the footer, the summary CRC and (unless ``data=False``, for a
    cheap listing) the data-section CRC of ``path`` (see the module docstring); raises
    :class:`McapIntegrityError`."""
    path = Path(path)
    with open(path, "rb") as f:
        if os.fstat(f.fileno()).st_size == 0:
            raise McapIntegrityError(f"{path} is empty (0 bytes): not an MCAP file")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            return check_buffer(buf, path, data=data)


def check_chunk(record: bytes, path: str | os.PathLike, offset: int) -> tuple[str, bytes]:
    """Check one Chunk record (header included) read at byte ``offset``: its opcode and
    lengths, its decompression and, when it has one, its CRC. Returns (compression, the
    uncompressed records)."""
    where = f"{path}: chunk at byte {offset}"
    try:
        op, length = _RECORD.unpack_from(record, 0)
        if op != OP_CHUNK or length != len(record) - _RECORD.size:
            raise McapIntegrityError(f"{where} is not a chunk record (the index is damaged)")
        p = _RECORD.size + 16
        usize, crc, clen = struct.unpack_from("<QII", record, p)
        p += 16
        compression = bytes(record[p : p + clen]).decode("ascii")
        p += clen
        (rlen,) = struct.unpack_from("<Q", record, p)
        p += 8
        if p + rlen != len(record):
            raise McapIntegrityError(f"{where}: its records' length does not match the chunk's")
        data = _decompress(compression, bytes(record[p : p + rlen]), usize, where)
    except (struct.error, UnicodeDecodeError) as e:
        raise McapIntegrityError(f"{where} is damaged ({e})") from e
    if len(data) != usize:
        raise McapIntegrityError(
            f"{where}: {len(data)} bytes uncompressed, the chunk says {usize} (damaged)"
        )
    if crc:
        got = zlib.crc32(data)
        if got != crc:
            raise McapIntegrityError(
                f"{where} fails its CRC check (stored {crc:08x}, computed {got:08x}): "
                "the file is damaged"
            )
    return compression, data


def _decompress(compression: str, data: bytes, size: int, where: str) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as e:
            raise McapIntegrityError(f"{where}: its zstd data do not decompress ({e})") from e
    if compression == "lz4":
        import lz4.frame

        try:
            return lz4.frame.decompress(data)
        except RuntimeError as e:  # what lz4.frame raises on damaged data
            raise McapIntegrityError(f"{where}: its lz4 data do not decompress ({e})") from e
    raise McapIntegrityError(f"{where}: unsupported chunk compression {compression!r}")
