"""Parameters as runtime inputs of the CasADi kernels.

Every continuous parameter of the schema is an entry of one vector ``p`` (order :data:`CONTINUOUS`);
``n_nodes`` and the mode selection stay structural. A kernel reads its values through a
:class:`ParameterView`, which gives the entries of a CasADi symbol with the same names and derived
quantities as :class:`~casadi_tyre.parameters.Parameters` (the derived formulas are Parameters' own).
So one built (and compiled) function serves every parameter value, and a derivative with respect to
``p`` is a derivative with respect to the physical parameters.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..parameters import SCHEMA, Parameters

#: The continuous parameters, in schema order: the entries of every kernel's input ``p``.
CONTINUOUS: tuple[str, ...] = tuple(name for name, spec in SCHEMA.items() if not spec.integer)
N_P = len(CONTINUOUS)
_INDEX = {name: i for i, name in enumerate(CONTINUOUS)}


def parameter_vector(params: Parameters) -> np.ndarray:
    """The values of ``params`` as the kernels' input ``p`` (SI units, order :data:`CONTINUOUS`)."""
    return np.array([params[name] for name in CONTINUOUS], dtype=float)


class ParameterView:
    """Named access to a symbolic parameter vector ``p`` (SX or MX, length :data:`N_P`).

    ``view.k_r`` is ``p[index of k_r]``; ``D``, ``K``, ``N``, ``m``, ``ds`` are Parameters' formulas
    evaluated on the entries; ``n_nodes`` (structural) is a plain int.
    """

    def __init__(self, p: Any, n_nodes: int):
        if p.numel() != N_P:
            raise ValueError(f"parameter vector has {p.numel()} entries, expected {N_P}")
        self.p = p
        self.n_nodes = int(n_nodes)

    def __getattr__(self, name: str):
        if name in _INDEX:
            return self.p[_INDEX[name]]
        raise AttributeError(name)

    D = property(Parameters.D.fget)
    K = property(Parameters.K.fget)
    N = property(Parameters.N.fget)
    m = property(Parameters.m.fget)
    ds = property(Parameters.ds.fget)


def symbolic(n_nodes: int, kind=ca.SX) -> tuple[Any, ParameterView]:
    """A fresh parameter symbol ``p`` and its view."""
    p = kind.sym("p", N_P)
    return p, ParameterView(p, n_nodes)


def bind(kernel: ca.Function, p: np.ndarray) -> ca.Function:
    """``kernel`` with its last input ``p`` fixed to numeric values: a Function of the other inputs,
    under the same name and input/output names (for numeric evaluation and tests)."""
    names = kernel.name_in()[:-1]
    args = [ca.SX.sym(n, kernel.sparsity_in(i)) for i, n in enumerate(names)]
    return ca.Function(kernel.name(), args, kernel.call(args + [ca.DM(p)]), names, kernel.name_out())
