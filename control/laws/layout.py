"""Named, flat vector layouts of a compiled law's state, parameters, reference and log.

A :class:`Layout` is an ordered list of blocks ``(name, shape, unit, text)``;
a block is stored column-major (CasADi's order) in one flat float vector.
The same object packs numpy values, splits a CasADi symbol into named
blocks and writes the table of a generated C header, so that the Python
wrapper, the compiled function and the deployable C agree on one layout.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["Block", "Layout"]


@dataclass(frozen=True)
class Block:
    """One named entry: ``shape`` (rows, cols), SI ``unit``, one-line ``text``."""
    name: str
    shape: tuple
    unit: str = ""
    text: str = ""

    @property
    def size(self) -> int:
        return int(self.shape[0] * self.shape[1])


class Layout:
    """Blocks laid end to end in one vector (each column-major)."""

    def __init__(self, name: str, blocks):
        self.name = name
        self.blocks = tuple(Block(b[0], (b[1], 1) if np.ndim(b[1]) == 0 else tuple(b[1]), *b[2:])
                            for b in blocks)
        self.offsets = {}
        k = 0
        for b in self.blocks:
            self.offsets[b.name] = (k, b)
            k += b.size
        self.size = k

    def names(self) -> list:
        return [b.name for b in self.blocks]

    def pack(self, values: dict) -> np.ndarray:
        """Flat vector from {name: array}; every block must be given, of its shape."""
        out = np.zeros(self.size)
        missing = [b.name for b in self.blocks if b.name not in values]
        if missing:
            raise InputValueError(f"{self.name}: missing {', '.join(missing)}")
        for name, (k, b) in self.offsets.items():
            a = np.asarray(values[name], float)
            if a.size != b.size or (a.ndim == 2 and a.shape != b.shape):
                raise InputValueError(f"{self.name}.{name} must have shape {b.shape}, got {a.shape}")
            out[k:k + b.size] = a.reshape(-1, order="F") if a.ndim == 2 else a.ravel()
        return out

    def unpack(self, vector) -> dict:
        """{name: array} from a flat vector (2-D blocks as matrices; copies)."""
        v = np.asarray(vector, float)
        return {name: (v[k:k + b.size].reshape(b.shape, order="F").copy() if b.shape[1] > 1
                       else v[k:k + b.size].copy())
                for name, (k, b) in self.offsets.items()}

    def columns(self, rows: np.ndarray, name: str) -> np.ndarray:
        """Block ``name`` of many vectors stacked as rows (N, size) → (N, *shape)."""
        k, b = self.offsets[name]
        a = np.asarray(rows)[:, k:k + b.size]
        return a.reshape((-1, b.shape[1], b.shape[0])).transpose(0, 2, 1) if b.shape[1] > 1 else a

    def split(self, sym) -> dict:
        """{name: CasADi expression} of a symbol of this layout's size."""
        return {name: ca.reshape(sym[k:k + b.size], b.shape[0], b.shape[1])
                for name, (k, b) in self.offsets.items()}

    def join(self, values: dict):
        """One dense column from {name: expression}, in layout order (dense:
        the compiled code writes structural zeros too)."""
        parts = [ca.densify(ca.vec(values[b.name])) for b in self.blocks]
        return ca.vertcat(*parts) if parts else ca.MX(0, 1)

    def table(self) -> str:
        """A text table (index range, name, shape, unit, text) for a C header."""
        lines = []
        for name, (k, b) in self.offsets.items():
            rng = f"[{k}]" if b.size == 1 else f"[{k}..{k + b.size - 1}]"
            shape = "" if b.size == 1 else f" {b.shape[0]}x{b.shape[1]}" + (" col-major" if b.shape[1] > 1 else "")
            lines.append(f"{rng:12s} {name}{shape} ({b.unit or '1'}): {b.text}")
        return "\n".join(lines)
