"""Python front of the firmware agent: picks a fixed-size or run-time-size build.

The compiled module holds several instantiations of the same C++ templates:
run-time sizes (``AgentDynamic``) and fixed sizes for (n, w, v) = (1, 1, 1) and
(2, 2, 1) (``Agent_1_1_1``, ``Agent_2_2_1``), which are what a microcontroller
build uses. They give bit-identical results; ``storage`` chooses between them.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .errors import ConfigError
from ._util import check_real_entries as _check_real_entries

__all__ = ["AgentModel", "Agent", "LinearPlant", "FIXED_SIZES"]

#: (n, w, v) combinations compiled with fixed-size Eigen storage.
FIXED_SIZES = {(1, 1, 1): "_1_1_1", (2, 2, 1): "_2_2_1"}


def _sizes(A, B, C):
    for name, value in (("A", A), ("B", B), ("C", C)):
        _check_real_entries(name, value)  # complex/bool/text: ConfigError here, as in Scenario
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    w = 1 if B.ndim < 2 else B.shape[1]
    v = C.shape[0] if C.ndim == 2 else 1
    return n, w, v


def _suffix(A, B, C, storage: str) -> str:
    if storage not in ("auto", "fixed", "dynamic"):
        raise ConfigError("storage", f"expected 'auto', 'fixed' or 'dynamic', got {storage!r}")
    sizes = _sizes(A, B, C)
    if storage == "dynamic":
        return "Dynamic"
    if sizes in FIXED_SIZES:
        return FIXED_SIZES[sizes]
    if storage == "fixed":
        raise ConfigError("storage", f"no fixed-size build for (n, w, v) = {sizes}; available: {sorted(FIXED_SIZES)}")
    return "Dynamic"


def AgentModel(A, B, C, K, F=None, *, gamma1, gamma2, theta0, sigma, R, storage="auto"):
    """Shared configuration of a network's agents (the firmware ``AgentModel``).

    Parameters
    ----------
    A, B, C, K, F : array_like
        Plant (n x n, n x w, v x n), feedback gain (w x n) and observer gain
        (n x v); ``F=None`` selects the measured-state variant (C = I).
    gamma1, gamma2, theta0, sigma, R
        Zoom factors, initial scale and quantizer parameters.
    storage : {"auto", "fixed", "dynamic"}
        Fixed-size Eigen build when one exists for (n, w, v) ("auto"), always
        ("fixed", error if none) or never ("dynamic").

    Returns
    -------
    object
        A compiled model object; pass it to :func:`Agent`.
    """
    cls = getattr(_core, "AgentModel" + _suffix(A, B, C, storage))
    return cls(A, B, C, K, F, gamma1, gamma2, theta0, sigma, R)


def Agent(model, id, neighbours, weights, *, profile="full", config_id=0):
    """One firmware agent bound to ``model`` (kept alive by the agent).

    The agent runs the paper's scheme with the loss-recovery protocol of
    docs/recovery.md (slot states ``live``/``doubtful``/``stale``, verification
    by epoch and last-success age, refresh packets, θ adoption); with global DoS
    only it computes exactly the paper's scheme.

    Parameters
    ----------
    model : object from :func:`AgentModel`
    id : int
        This agent's id (sender field of its packets), 0..65535 (0..255 in the
        compact profile; a Python or NumPy integer; bools and floats are refused).
    neighbours : sequence of int
        Neighbour ids j.
    weights : sequence of float
        Weights a_ij > 0, one per neighbour (real numbers).
    profile : {"full", "compact"}
        Packet format version 2 profile of the packets it writes and accepts;
        it also sets the verification window (256 or 16 instants).
    config_id : int
        Network configuration id carried by every packet (0..65535 full,
        0..15 compact); packets of another id are refused.

    Raises
    ------
    ConfigError
        ``"model"`` if ``model`` is not from :func:`AgentModel`; ``"id"``,
        ``"neighbours"``, ``"weights"``, ``"profile"`` or ``"config_id"``
        naming a refused value.
    """
    name = type(model).__name__
    if not (name.startswith("AgentModel") and type(model) is getattr(_core, name, None)):
        raise ConfigError("model", f"expected a model made by qcdos.AgentModel, got {type(model).__name__}")
    if not isinstance(profile, str):
        raise ConfigError("profile", f"expected 'full' or 'compact', got {profile!r}")
    # The compiled constructor checks every id and weight (bools, floats as ids,
    # complex or text weights are refused there, naming the argument).
    return getattr(_core, "Agent" + name.removeprefix("AgentModel"))(model, id, neighbours, weights,
                                                                      profile=profile, config_id=config_id)


def LinearPlant(A, B, C, x0, storage="auto"):
    """Host plant x(k) = A x(k-1) + B u(k-1), y = C x (fixed or run-time sizes)."""
    return getattr(_core, "LinearPlant" + _suffix(A, B, C, storage))(A, B, C, x0)
