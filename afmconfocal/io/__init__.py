"""Instrument-file loaders (placeholder: the JPK loader is being written)."""

from __future__ import annotations


def load(path, **calibration_overrides):  # pragma: no cover - replaced by the JPK loader
    raise NotImplementedError
