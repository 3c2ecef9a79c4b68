"""qcdos: dynamic quantized consensus of multi-agent systems under DoS.

The compiled core (``qcdos._core``) holds the very firmware classes that run on
a microcontroller; the rest of the package is NumPy/SciPy: scenarios, the DoS
model, the design calculator, a NumPy reference model, simulation, figures.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import _core, dos, examples, reference
from ._core import (
    Observer,
    Packet,
    Quantizer,
    QuantizerF32,
    StateDecoder,
    StateEncoder,
    ZoomParameter,
    ZoomParameterF32,
    decode_packet,
    encode_packet,
    packet_size,
)
from .agent import Agent, AgentModel, LinearPlant
from .dos import DosFit, DosSchedule, DosStatistics, periodic, random_schedule
from .errors import AgentStateError, ConfigError, DesignError, PacketError, QcdosError
from .scenario import Scenario
from .simulate import simulate
from .batch import simulate_many, summarize
from .trace import Trace

__version__ = "0.1.0"

# Submodules not imported above (they pull in tomllib, argparse, SciPy or, for
# plot, matplotlib on first use): ``qcdos.config``, ``qcdos.design``,
# ``qcdos.plot``, ``qcdos.cli``, ``qcdos.paper``, ``qcdos.report``,
# ``qcdos.dos_families``, ``qcdos.limits`` and ``qcdos.study`` still work after
# a plain ``import qcdos``.
_LAZY_SUBMODULES = ("adversary", "cli", "config", "design", "dos_families", "limits", "paper", "plot", "report",
                    "study")

if TYPE_CHECKING:  # type checkers see them as the submodules they are
    from types import ModuleType

    from . import adversary, cli, config, design, dos_families, limits, paper, plot, report, study


def __getattr__(name: str) -> ModuleType:
    if name in _LAZY_SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'qcdos' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_SUBMODULES))

__all__ = [
    "Agent", "AgentModel", "DosFit", "DosSchedule", "DosStatistics", "periodic", "random_schedule", "AgentStateError", "ConfigError", "DesignError", "LinearPlant", "Observer", "Packet", "PacketError",
    "QcdosError", "Quantizer", "QuantizerF32", "Scenario", "StateDecoder", "StateEncoder", "Trace", "ZoomParameter", "ZoomParameterF32",
    "decode_packet", "encode_packet", "packet_size", "simulate", "simulate_many", "summarize",
]
