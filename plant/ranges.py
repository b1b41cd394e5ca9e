"""Allowed ranges of scenario fields, declared beside each field.

A field of a parameter dataclass is declared with :func:`param`, which keeps
its unit, a one-line description, its :class:`Range` and any assumption its
default rests on in the field's metadata; the scenario checks, the scenario
reference and the reproduction's report read them from there.
"""

from __future__ import annotations

import dataclasses as dc
import math
import re

__all__ = ["Range", "param", "field_range", "field_unit", "field_doc", "field_assumption",
           "assumptions", "is_finite_number"]


def is_finite_number(value) -> bool:
    """A finite int or float, not a bool; an int beyond any float is not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


@dc.dataclass(frozen=True)
class Range:
    """What a field may hold.

    ``low`` and ``high`` are numbers or the dotted path of another field of
    the scenario (``"simulation.time_step_s"``), each bound closed unless
    ``low_open``/``high_open``. ``choices`` lists the allowed strings,
    ``pattern`` is a regular expression a string must match in full, and
    ``length`` is the number of items of a list field (each item then meets
    the bounds); ``broadcast_length`` allows one number or a list of that many
    (a per-leg value, given once for all legs or one each), each meeting the
    bounds. Either length may be the dotted path of a number of the scenario
    (``"rig.legs"``: one per leg). ``row_length`` makes each item a row of
    that many numbers (points), and ``empty_ok`` allows an empty list beside
    the full one. ``pattern_text`` says in words what ``pattern`` allows.
    """

    low: float | str | None = None
    high: float | str | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    pattern: str | None = None
    length: int | str | None = None
    broadcast_length: int | str | None = None
    row_length: int | None = None
    empty_ok: bool = False
    # What ``pattern`` means, in words, for messages.
    pattern_text: str = ""

    def bounds(self, resolve) -> tuple[float, float]:
        """The numeric bounds, ``resolve(path)`` giving other fields' values."""
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        return (resolve(low) if isinstance(low, str) else low,
                resolve(high) if isinstance(high, str) else high)

    def admits(self, value, resolve=None, item: int | None = None) -> bool:
        """True when one scalar ``value`` is allowed (``item``: its place in a
        list, for a bound that is another field's per-leg list)."""
        if self.choices:
            return value in self.choices
        if self.pattern is not None:
            return isinstance(value, str) and re.fullmatch(self.pattern, value) is not None
        if not is_finite_number(value):
            return False
        low, high = self.bounds(resolve)
        low, high = _item(low, item, max), _item(high, item, min)
        above = value > low if self.low_open else value >= low
        below = value < high if self.high_open else value <= high
        return above and below

    def lengths(self, resolve=None) -> tuple:
        """``(length, broadcast_length)`` as numbers (None where not set or
        not known without the scenario)."""
        def known(n):
            if isinstance(n, str):
                return None if resolve is None else int(resolve(n))
            return n
        return known(self.length), known(self.broadcast_length)

    def describe(self, unit: str = "", resolve=None) -> str:
        """``must be in (0, 10] m``; other fields' bounds with their value when
        ``resolve`` is given."""
        if self.choices:
            return f"must be one of {list(self.choices)}"
        if self.pattern is not None:
            return f"must be {self.pattern_text}" if self.pattern_text else \
                f"must match {self.pattern}"

        def bound(b, default):
            if b is None:
                return default
            if isinstance(b, str):
                if not resolve:
                    return b
                value = resolve(b)
                shown = (f"[{', '.join(f'{v:g}' for v in value)}]"
                         if isinstance(value, (list, tuple)) else f"{value:g}")
                return f"{b} = {shown}"
            return f"{b:g}"

        text = (f"{'(' if self.low_open or self.low is None else '['}"
                f"{bound(self.low, '-inf')}, {bound(self.high, 'inf')}"
                f"{')' if self.high_open or self.high is None else ']'}")
        unit_text = f" {unit}" if unit and unit != "1" else ""
        length, broadcast = self.lengths(resolve)
        per_leg = " (one per leg)" if "legs" in str(self.length or self.broadcast_length) else ""
        if self.broadcast_length:
            many = (f"{broadcast} such numbers{per_leg}" if broadcast is not None
                    else "one such number per leg")
            return f"must be a finite number in {text}{unit_text}, or {many}"
        if self.row_length:
            rows = (f"{length} rows" if length is not None else "one row per leg") + \
                f" of {self.row_length} finite numbers"
            empty = "empty, or " if self.empty_ok else ""
            return f"must be {empty}{rows}, each in {text}{unit_text}"
        if self.length:
            many = (f"{length} finite numbers{per_leg}" if length is not None
                    else "one finite number per leg")
            each = f"{many}, each in "
        else:
            each = "a finite number in "
        return f"must be {each}{text}{unit_text}"

    def admits_value(self, value, resolve=None) -> bool:
        """True when a field's whole ``value`` is allowed: a scalar, or a list
        of ``length`` allowed items (rows of ``row_length``), or either of
        these with ``broadcast_length``. A length that names another field is
        checked only where ``resolve`` is given."""
        length, broadcast = self.lengths(resolve)
        if self.pattern is not None and isinstance(value, (list, tuple)):
            return all(self.admits(v, resolve) for v in value)
        if self.length is None and self.broadcast_length is None:
            return self.admits(value, resolve)
        if self.broadcast_length is not None and not isinstance(value, (list, tuple)):
            return self.admits(value, resolve)
        if not isinstance(value, (list, tuple)):
            return False
        if self.empty_ok and len(value) == 0:
            return True
        wanted = length if self.length is not None else broadcast
        if wanted is not None and len(value) != wanted:
            return False
        if self.row_length:
            return all(isinstance(row, (list, tuple)) and len(row) == self.row_length
                       and all(self.admits(v, resolve) for v in row) for row in value)
        return all(self.admits(v, resolve, k) for k, v in enumerate(value))


def _item(bound, item, strictest):
    """A bound that is another field's per-leg list: its ``item``-th value,
    or for one number standing for every leg the ``strictest`` of them."""
    if isinstance(bound, (list, tuple)):
        return float(bound[item]) if item is not None and item < len(bound) else \
            float(strictest(bound))
    return bound


def param(default=None, *, unit: str, doc: str, factory=None, assumed: str = "",
          **range_args):
    """A dataclass field with its unit, description, :class:`Range` and, for a
    value the paper does not give, the assumption it rests on.

    Parameters
    ----------
    default
        The default value; a list is copied for each instance.
    unit
        The unit as written in the field name's suffix ("m", "V/(mm/s)"; "1"
        for a pure number).
    doc
        One line: what the field is and where its default comes from.
    factory
        Makes the default instead of ``default``.
    assumed
        Why the default is what it is, where the paper does not say: the
        reproduction's report and the scenario reference list these.
    **range_args
        The fields of :class:`Range`.
    """
    metadata = {"unit": unit, "doc": doc, "range": Range(**range_args), "assumed": assumed}
    if factory is None and isinstance(default, list):
        factory = default.copy
    if factory is not None:
        return dc.field(default_factory=factory, metadata=metadata)
    return dc.field(default=default, metadata=metadata)


def field_range(f: dc.Field) -> Range | None:
    return f.metadata.get("range")


def field_unit(f: dc.Field) -> str:
    return f.metadata.get("unit", "")


def field_doc(f: dc.Field) -> str:
    return f.metadata.get("doc", "")


def field_assumption(f: dc.Field) -> str:
    """The assumption a field's default rests on, or ``""``."""
    return f.metadata.get("assumed", "")


def assumptions(schema) -> list[tuple[str, str]]:
    """``(Class.field, reason)`` of every assumed field of dataclass
    ``schema`` and of the dataclasses it holds (each choice of a union too),
    each once, in declaration order."""
    import typing

    seen, out = set(), []

    def walk(cls):
        if cls in seen:
            return
        seen.add(cls)
        hints = typing.get_type_hints(cls)
        for f in dc.fields(cls):
            if field_assumption(f):
                out.append((f"{cls.__name__}.{f.name}", field_assumption(f)))
            tp = hints[f.name]
            for member in (typing.get_args(tp) if typing.get_origin(tp) is typing.Union
                           else (tp,)):
                if dc.is_dataclass(member):
                    walk(member)

    walk(schema)
    return out
