"""Deprecated alias: moved to :mod:`granflow.measure.rheology` (granflow 0.2), where the
measurements live; this alias will be removed in granflow 0.3."""

import warnings

from .measure import rheology as _moved

warnings.warn(
    "granflow.rheology moved to granflow.measure.rheology; import it from there",
    DeprecationWarning,
    stacklevel=2,
)


def __getattr__(name: str):
    return getattr(_moved, name)
