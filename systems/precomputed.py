"""Blocks whose input is known before the run: outputs precomputed per sample.

A block downstream of the trajectory source sees, at sample ``k``, the source's
row ``k`` of a :class:`~hpm.systems.tables.SampledMotion`. Such a block
evaluates its function for all rows before the run; at each sample it looks
its input up among the rows, to the bit, and returns the precomputed output
of the row it is, or evaluates the function on the input when it is none
(another source wired in). Its output is always its function of its input,
whatever the time; the precomputation only moves the work out of the loop.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .tables import SampledMotion, chunked

__all__ = ["PrecomputedMotionBlock"]


class PrecomputedMotionBlock(LeafSystem):
    """Input ``desired_motion`` (3 k, k the rig's coordinates: ``q``, ``q_dot``,
    ``q_ddot``); one output per entry of ``outputs``: ``name -> (size,
    function)``, ``function(motions (n, 3 k)) -> (n, size)`` vectorised.
    Direct feedthrough: evaluated when the rig computer samples it."""

    def __init__(self, motion: SampledMotion, outputs: dict):
        super().__init__()
        self._motion = motion
        self._functions = {name: function for name, (_, function) in outputs.items()}
        self._tables = {name: chunked(function, motion.motions)
                        for name, (_, function) in outputs.items()}
        self._input = self.DeclareVectorInputPort("desired_motion", motion.motions.shape[1])
        self._ports = {}
        for name, (size, _) in outputs.items():
            self._ports[name] = self.DeclareVectorOutputPort(
                name, BasicVector(size), self._make_calc(name),
                prerequisites_of_calc={self._input.ticket()})

    def _make_calc(self, name):
        function, index = self._functions[name], self._motion.index
        # One contiguous array per row: SetFromVector takes it without
        # converting, as it would a list.
        rows = list(np.ascontiguousarray(self._tables[name]))
        evaluate = self._input.Eval

        def calc(context, output):
            m = evaluate(context)
            k = index.get(tuple(m.tolist()))
            if k is None:
                output.SetFromVector(function(m[None, :])[0])
            else:
                output.SetFromVector(rows[k])

        return calc

    @property
    def motion(self) -> SampledMotion:
        return self._motion

    def table(self, name: str) -> np.ndarray:
        """The output ``name`` at every sample row (n, size)."""
        return self._tables[name]
