"""The coupled model compiled for the default bit-rock law (RGD), as a module: every public
name of ``coupled_model.instance(rgd)`` (the model's constants and functions, the engine's
``advance`` and ``push_breaking_point``), the law's modes, plus the short names ``delay_phase``
and ``delayed_phase``. For the callers that know only that law (the fused drilling-system loop,
benchmarks, tests). Nothing is defined here: the model is :mod:`.coupled_model`, the law
:mod:`fmu_drill.physics.laws.rgd`, the stepping :mod:`.stepper`."""

from __future__ import annotations

from ..physics.laws.rgd import (  # noqa: F401 (the law's modes)
    AIR,
    AIRSTICK,
    BDOWN,
    BSTICK,
    BUP,
    EVENT_NAMES,
    MODE_NAMES,
    SLIDE,
    SMOOTH,
    STICK,
    VMINUS,
    VPLUS,
)
from .coupled_model import rgd as _rgd

_G = _rgd()
globals().update({k: v for k, v in vars(_G).items() if not k.startswith("_")
                  and k not in ("L", "law", "TEMPLATES", "template", "instance", "rgd")})
L = _G.L
delay_phase = _G.phase_of
delayed_phase = _G.delayed_phase_of
