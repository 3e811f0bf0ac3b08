"""Bit-rock laws as units (:mod:`.base`), found through a pluggy hook (:mod:`.hookspec`,
:mod:`.registry`): ``rgd`` (:mod:`.rgd`, the default) and ``velocity-weakening``
(:mod:`.velocity_weakening`) are built in; third-party laws register the same way."""

from .base import BHA, BitLaw  # noqa: F401
from .registry import DEFAULT, get, law_of, laws  # noqa: F401
