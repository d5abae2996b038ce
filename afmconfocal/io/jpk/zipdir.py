"""A minimal, fast read-only zip reader for large JPK maps.

``zipfile.ZipFile`` builds a Python object per entry; a 32×32 force map has
~17 000 entries and a 128×128 QI file ~330 000, so opening one costs 70 ms to
seconds before any curve is read. This reader parses the central directory
with numpy (entry positions, sizes and offsets vectorised; names decoded in one
pass), supports ZIP64, stored and deflated entries and checks CRC-32 on read.
Anything it does not handle raises :class:`zipfile.BadZipFile`, and the caller
falls back to :mod:`zipfile`.
"""

from __future__ import annotations

import os
import struct
import zipfile
import zlib

import numpy as np

__all__ = ["FastZip"]

_EOCD = b"PK\x05\x06"
_EOCD64_LOCATOR = b"PK\x06\x07"
_CD_SIG = np.frombuffer(b"PK\x01\x02", dtype=np.uint8)


def _u16(a: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return a[pos].astype(np.int64) | (a[pos + 1].astype(np.int64) << 8)


def _u32(a: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return _u16(a, pos) | (_u16(a, pos + 2) << 16)


class FastZip:
    """Read-only zip archive: :meth:`namelist` and :meth:`read`, like ``zipfile.ZipFile``.

    Raises
    ------
    zipfile.BadZipFile
        On any structure this reader does not understand (the caller may fall back).
    """

    def __init__(self, path: str) -> None:
        self._fh = open(path, "rb")  # noqa: SIM115 - closed by close()
        try:
            self._parse()
        except (zipfile.BadZipFile, ValueError, IndexError, struct.error, OSError,
                OverflowError, UnicodeDecodeError) as exc:
            self._fh.close()
            raise zipfile.BadZipFile(f"fast zip reader: {exc}") from None

    def _parse(self) -> None:
        fh = self._fh
        size = os.fstat(fh.fileno()).st_size
        tail_len = min(size, 65535 + 22)
        fh.seek(size - tail_len)
        tail = fh.read(tail_len)
        at = tail.rfind(_EOCD)
        if at < 0 or len(tail) - at < 22:
            raise zipfile.BadZipFile("no end-of-central-directory record")
        (_, disk, _, _, count, cd_size, cd_offset, _) = struct.unpack_from("<4s4H2IH", tail, at)
        if disk != 0:
            raise zipfile.BadZipFile("multi-disk archive")
        if count == 0xFFFF or cd_size == 0xFFFFFFFF or cd_offset == 0xFFFFFFFF:
            loc = at - 20
            if loc < 0 or tail[loc:loc + 4] != _EOCD64_LOCATOR:
                raise zipfile.BadZipFile("ZIP64 locator missing")
            (eocd64,) = struct.unpack_from("<Q", tail, loc + 8)
            fh.seek(eocd64)
            rec = fh.read(56)
            if rec[:4] != b"PK\x06\x06":
                raise zipfile.BadZipFile("ZIP64 end record missing")
            count, cd_size, cd_offset = struct.unpack_from("<QQQ", rec, 32)
        if cd_offset + cd_size > size:
            raise zipfile.BadZipFile("central directory beyond the end of the file")
        fh.seek(cd_offset)
        cd = fh.read(cd_size)
        a = np.frombuffer(cd, dtype=np.uint8)
        if count == 0:
            self._entries = {}
            return
        # candidate entry starts, then verify the chain start + 46 + n + m + k
        hits = np.flatnonzero((a[:-3] == _CD_SIG[0]) & (a[1:-2] == _CD_SIG[1])
                              & (a[2:-1] == _CD_SIG[2]) & (a[3:] == _CD_SIG[3]))
        hits = hits[hits + 46 <= len(a)]
        if len(hits) < count:
            raise zipfile.BadZipFile("fewer central-directory entries than announced")
        if len(hits) > count:  # a signature inside a name: walk the chain explicitly
            pos, starts = 0, []
            for _ in range(count):
                if cd[pos:pos + 4] != b"PK\x01\x02":
                    raise zipfile.BadZipFile("broken central directory")
                n, m, k = struct.unpack_from("<3H", cd, pos + 28)
                starts.append(pos)
                pos += 46 + n + m + k
            hits = np.asarray(starts, dtype=np.int64)
        pos = hits.astype(np.int64)
        n = _u16(a, pos + 28)
        m = _u16(a, pos + 30)
        k = _u16(a, pos + 32)
        nxt = pos + 46 + n + m + k
        if np.any(nxt[:-1] != pos[1:]) or nxt[-1] > len(a):
            raise zipfile.BadZipFile("inconsistent central directory")
        flags = _u16(a, pos + 8)
        if np.any(flags & 0x1):
            raise zipfile.BadZipFile("encrypted entries")
        method = _u16(a, pos + 10)
        crc = _u32(a, pos + 16)
        csize = _u32(a, pos + 20)
        usize = _u32(a, pos + 24)
        offset = _u32(a, pos + 42)
        big = (csize == 0xFFFFFFFF) | (usize == 0xFFFFFFFF) | (offset == 0xFFFFFFFF)
        text = cd.decode("latin-1")  # one decode; slices of str are cheap
        starts = (pos + 46).tolist()
        names = [text[p:p + ln] for p, ln in zip(starts, n.tolist(), strict=True)]
        if not text.isascii():  # re-decode the non-ASCII names by their flag
            for i, (p, ln, f) in enumerate(zip(starts, n.tolist(), flags.tolist(),
                                               strict=True)):
                if not names[i].isascii():
                    names[i] = cd[p:p + ln].decode("utf-8" if f & 0x800 else "cp437")
        if np.any(big):
            for i in np.flatnonzero(big).tolist():
                csize[i], usize[i], offset[i] = self._zip64_extra(
                    cd, int(pos[i] + 46 + n[i]), int(m[i]), int(usize[i]), int(csize[i]),
                    int(offset[i]))
        self._entries = {
            name: (o, c, u, me, cr) for name, o, c, u, me, cr in zip(
                names, offset.tolist(), csize.tolist(), usize.tolist(), method.tolist(),
                crc.tolist(), strict=True)}

    @staticmethod
    def _zip64_extra(cd: bytes, start: int, length: int, usize: int, csize: int, offset: int
                     ) -> tuple[int, int, int]:
        p, end = start, start + length
        while p + 4 <= end:
            tag, ln = struct.unpack_from("<2H", cd, p)
            if tag == 1:
                vals = list(struct.unpack_from(f"<{ln // 8}Q", cd, p + 4))
                if usize == 0xFFFFFFFF:
                    usize = vals.pop(0)
                if csize == 0xFFFFFFFF:
                    csize = vals.pop(0)
                if offset == 0xFFFFFFFF:
                    offset = vals.pop(0)
                return csize, usize, offset
            p += 4 + ln
        raise zipfile.BadZipFile("ZIP64 sizes without a ZIP64 extra field")

    def namelist(self) -> list[str]:
        """Entry names in directory order."""
        return list(self._entries)

    def sizes(self, name: str) -> tuple[int, int, int]:
        """(compressed, declared uncompressed, method) of entry ``name`` (KeyError if absent)."""
        _, csize, usize, method, _ = self._entries[name]
        return csize, usize, method

    def read(self, name: str) -> bytes:
        """The uncompressed bytes of entry ``name`` (CRC-checked).

        Raises
        ------
        KeyError
            No such entry.
        zipfile.BadZipFile
            Damaged entry.
        NotImplementedError
            A compression method other than stored or deflated.
        """
        offset, csize, usize, method, crc = self._entries[name]
        fh = self._fh
        fh.seek(offset)
        head = fh.read(30)
        if len(head) < 30 or head[:4] != b"PK\x03\x04":
            raise zipfile.BadZipFile(f"{name}: bad local header")
        n, m = struct.unpack_from("<2H", head, 26)
        fh.seek(offset + 30 + n + m)
        data = fh.read(csize)
        if len(data) != csize:
            raise zipfile.BadZipFile(f"{name}: truncated entry")
        if method == 8:
            d = zlib.decompressobj(-15)
            data = d.decompress(data, usize + 1)  # never beyond the declared size (+1 to see it)
        elif method != 0:
            raise NotImplementedError(f"{name}: compression method {method}")
        if len(data) != usize or (zlib.crc32(data) & 0xFFFFFFFF) != crc:
            raise zipfile.BadZipFile(f"{name}: CRC or size mismatch")
        return data

    def close(self) -> None:
        """Close the file."""
        self._fh.close()
