"""Documented error types of the loaders.

Every loader error derives from :class:`LoaderError` (itself an ``Exception``),
names the file (``path``) and, where it applies, the channel and segment, so a
batch can report it and go on with the other files.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "LoaderError",
    "UnknownFormatError",
    "CorruptFileError",
    "MissingCalibrationError",
    "MissingChannelError",
    "TruncatedDataError",
    "EmptySegmentError",
    "UnknownSlotError",
    "TruncatedDataWarning",
    "HeaderMismatchWarning",
    "SizeLimitError",
    "malformed",
    "EmptyStackError",
    "MissingPixelSizeError",
]


class LoaderError(Exception):
    """Base class of every error raised while reading an instrument file.

    Parameters
    ----------
    message : str
        What is wrong.
    path : str or Path, optional
        The file concerned.
    channel : str, optional
        The channel concerned.
    segment : int, optional
        The segment index concerned.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        channel: str | None = None,
        segment: int | None = None,
    ) -> None:
        self.path = None if path is None else str(path)
        self.channel = channel
        self.segment = segment
        self.reason = message
        where = []
        if self.path is not None:
            where.append(self.path)
        if segment is not None:
            where.append(f"segment {segment}")
        if channel is not None:
            where.append(f"channel {channel!r}")
        super().__init__(f"{': '.join([', '.join(where)] if where else [])}{': ' if where else ''}"
                         f"{message}")


class UnknownFormatError(LoaderError):
    """The file is not in any format the loaders know (or not the one its extension claims)."""


class CorruptFileError(LoaderError):
    """The container or a header is damaged: a bad zip, a malformed properties file, a
    missing header, or values that cannot be parsed."""


class MissingCalibrationError(LoaderError):
    """A calibration value needed for the requested slot is not in the file.

    ``missing`` lists the names (``"spring constant"``, ``"sensitivity"``).
    """

    def __init__(self, message: str, *, missing: tuple[str, ...] = (), **kw) -> None:
        self.missing = tuple(missing)
        super().__init__(message, **kw)


class MissingChannelError(LoaderError, KeyError):
    """A requested channel is not in the segment, or its data file is absent."""

    def __str__(self) -> str:  # KeyError would quote the message
        return Exception.__str__(self)


class TruncatedDataError(LoaderError):
    """A data block holds fewer (or more) bytes than its header promises."""


class EmptySegmentError(LoaderError):
    """A segment holds no data points."""


class UnknownSlotError(LoaderError, KeyError):
    """A requested calibration slot is not defined for the channel."""

    def __str__(self) -> str:
        return Exception.__str__(self)


class TruncatedDataWarning(UserWarning):
    """Issued instead of :class:`TruncatedDataError` when truncated data is allowed."""


class HeaderMismatchWarning(UserWarning):
    """A header disagrees with the data it describes (a point count with the rows, an
    unlisted member in a JPK zip); the data is read as it is, the warning names both."""


class SizeLimitError(CorruptFileError):
    """A file declares more data than its real size can hold, or than a cap allows
    (see :mod:`afmconfocal.io.limits`); nothing was allocated."""


#: Exceptions that malformed header values or data raise inside parsing code.
_PARSE_ERRORS = (ValueError, TypeError, KeyError, IndexError, OverflowError, ZeroDivisionError,
                 MemoryError, UnicodeError, AttributeError)


@contextmanager
def malformed(path: str | Path | None, *, channel: str | None = None,
              segment: int | None = None) -> Iterator[None]:
    """Turn a stray parsing exception into a :class:`CorruptFileError` naming the file.

    :class:`LoaderError` passes through unchanged.
    """
    try:
        yield
    except LoaderError:
        raise
    except _PARSE_ERRORS as exc:
        raise CorruptFileError(f"malformed header or data ({type(exc).__name__}: {exc})",
                               path=path, channel=channel, segment=segment) from None


class EmptyStackError(LoaderError):
    """A confocal stack holds no frames (or frames with no pixels)."""


class MissingPixelSizeError(LoaderError):
    """A confocal stack lacks a physical pixel size (x or z) and none was supplied.

    ``missing`` lists the names (``"pixel_size_x_m"``, ``"pixel_size_z_m"``); pass them
    to :func:`afmconfocal.io.load_stack` as keywords (or ``--pixel-size-x`` /
    ``--pixel-size-z`` on the command line).
    """

    def __init__(self, message: str, *, missing: tuple[str, ...] = (), **kw) -> None:
        self.missing = tuple(missing)
        super().__init__(message, **kw)
