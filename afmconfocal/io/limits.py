"""Size caps: what a damaged or hostile file may make the loaders allocate.

Every size a file declares (a zip member's inflated size, a raster channel's point
count, a TIFF's shape, a table's rows) is checked against the file's real size and
against a cap before anything is allocated. The caps (stated in the README) are
generous for real data and can be raised per process with an environment variable:

==================  ===============================  ==============================
cap                 default                          environment variable
==================  ===============================  ==============================
``member_bytes``    1 GiB inflated per zip member    ``AFMCONFOCAL_MAX_MEMBER_BYTES``
``array_bytes``     4 GiB per array (stack, channel) ``AFMCONFOCAL_MAX_ARRAY_BYTES``
``table_rows``      100 000 rows per rheology table  ``AFMCONFOCAL_MAX_TABLE_ROWS``
==================  ===============================  ==============================
"""

from __future__ import annotations

import os

from afmconfocal.io.errors import SizeLimitError

__all__ = ["DEFAULTS", "ENV", "cap", "hint", "check_array", "SizeLimitError", "MAX_RATIO"]

#: Largest plausible ratio of decoded to stored bytes (deflate's limit is 1032:1).
MAX_RATIO = 1100

#: Default caps.
DEFAULTS: dict[str, int] = {"member_bytes": 1 << 30, "array_bytes": 4 << 30,
                            "table_rows": 100_000}
#: The environment variable that overrides each cap.
ENV: dict[str, str] = {k: f"AFMCONFOCAL_MAX_{k.upper()}" for k in DEFAULTS}


def cap(name: str) -> int:
    """The cap ``name`` (see :data:`DEFAULTS`), or its environment override.

    Raises
    ------
    ValueError
        The override is not a positive number.
    """
    text = os.environ.get(ENV[name])
    if not text:
        return DEFAULTS[name]
    try:
        value = int(float(text))
    except ValueError:
        value = 0
    if value <= 0:
        raise ValueError(f"{ENV[name]}={text!r}: must be a positive number")
    return value


def hint(name: str) -> str:
    """How to raise cap ``name``: appended to a :class:`SizeLimitError` message."""
    return f"(cap {cap(name):,}; raise it with the environment variable {ENV[name]})"


def check_array(shape: tuple[int, ...], itemsize: int, path: str | os.PathLike, what: str,
                *, compressed: bool = True) -> None:
    """Refuse, before allocating, an array a file declares larger than it can hold.

    Raises
    ------
    SizeLimitError
        ``shape`` needs more bytes than the ``array_bytes`` cap, than the file's size
        (uncompressed data) or than :data:`MAX_RATIO` times its size (compressed data).
    """
    n = 1
    for d in shape:
        n *= max(int(d), 0)
    nbytes = n * int(itemsize)
    size = os.path.getsize(path)
    shape_txt = " × ".join(str(int(d)) for d in shape)
    if nbytes > cap("array_bytes"):
        raise SizeLimitError(f"{what} declares {shape_txt} values ({nbytes:,} bytes) "
                             + hint("array_bytes"), path=path)
    if nbytes > (MAX_RATIO * size if compressed else size) + 65536:
        raise SizeLimitError(f"{what} declares {shape_txt} values ({nbytes:,} bytes) but the "
                             f"file holds {size:,} bytes", path=path)
