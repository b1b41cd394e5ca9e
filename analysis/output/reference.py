"""The scenario reference, docs/scenario.md, generated from the parameter
dataclasses: every key with its unit, default, allowed range and source.

Run ``python -m hpm.analysis.output.reference`` to write it again; a test
checks that the committed file is what the dataclasses say.
"""

from __future__ import annotations

import dataclasses as dc
import sys
import typing
from pathlib import Path

from hpm.plant.parameters import Scenario
from hpm.plant.ranges import assumptions, field_doc, field_range, field_unit

from ..errors import ScenarioReferenceError
from .files import atomic_write_text

__all__ = ["reference_rows", "reference_markdown", "main"]

HEADER = """# Scenario reference

Every key a scenario file (YAML) can set, generated from the parameter dataclasses in
`plant/parameters.py` by `python -m hpm.analysis.output.reference`; do not edit by hand.
Keys are dotted paths (`rig.valve.k1_V_per_mm_s`), as `--set KEY=VALUE` takes them; a key
left out keeps its default. Units are SI unless the key's name says otherwise. A value marked
(assumed) is not in the paper: the reason is given in `plant/parameters.py` beside the field
and in the reproduction's report. A key `!Name` is a tagged choice: write the tag and then
that choice's own keys (`actuator: !CompressibleActuator {bulk_modulus_Pa: 5.0e8}`).
"""


def _default(f: dc.Field):
    if f.default is not dc.MISSING:
        return f.default
    if f.default_factory is not dc.MISSING:
        return f.default_factory()
    return None


def reference_rows(schema=Scenario, prefix: str = "", assumed=None):
    """``(key, unit, default, allowed, description)`` of every leaf field of
    ``schema``; a union of dataclasses contributes each choice's fields,
    tagged. Raises :class:`ScenarioReferenceError` for a field without unit or doc."""
    assumed = {f for f, _ in assumptions(Scenario)} if assumed is None else assumed
    hints = typing.get_type_hints(schema)
    rows = []
    for f in dc.fields(schema):
        key, tp = f"{prefix}{f.name}", hints[f.name]
        options = typing.get_args(tp) if typing.get_origin(tp) is typing.Union else ()
        if options and all(dc.is_dataclass(o) for o in options):
            for option in options:
                rows.append((f"{key}: !{option.__name__}", "", "default" if option is options[0]
                             else "", "one choice of the union",
                             " ".join((option.__doc__ or "").split())))
                rows += reference_rows(option, f"{key}.", assumed)
            continue
        if dc.is_dataclass(tp):
            rows += reference_rows(tp, f"{key}.", assumed)
            continue
        unit, doc, allowed = field_unit(f), field_doc(f), field_range(f)
        if not doc or "unit" not in f.metadata or allowed is None:
            missing = [name for name, value in (("doc", doc), ("unit", "unit" in f.metadata),
                                                ("range", allowed)) if not value]
            raise ScenarioReferenceError(f"{schema.__name__}.{f.name} ({key}) has no {', '.join(missing)}: "
                                 f"declare it with hpm.plant.ranges.param(...)")
        text = allowed.describe(unit).removeprefix("must be ")
        if f"{schema.__name__}.{f.name}" in assumed and "assumed" not in doc:
            doc = f"{doc} (assumed)"
        rows.append((key, unit, repr(_default(f)), text, doc))
    return rows


def reference_markdown() -> str:
    lines = [HEADER, "| key | unit | default | allowed | what it is, and its source |",
             "|---|---|---|---|---|"]
    for row in reference_rows():
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    path = Path(argv[0]) if argv else Path(__file__).resolve().parents[2] / "docs" / "scenario.md"
    atomic_write_text(path, reference_markdown())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
