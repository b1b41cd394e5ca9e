"""Motions as data: each of the rig's coordinates its home value plus a sum
of sines, over a duration, evaluated analytically so that rates and
accelerations are exact.

A motion file (YAML; the shipped ones are in ``scenarios/motions/``)::

    duration_s: 10.0
    motion:                  # offsets about the rig's home, by coordinate
      z_m:                   # the coordinate's name and unit, as in log.csv
        - {amplitude: 0.05, frequency_hz: 0.5, phase_rad: 0.0}

gives ``z(t) = z_home + 0.05 sin(2 pi 0.5 t + 0)`` [m] for 0 <= t <= 10 s;
coordinates it leaves out stay at home, amplitudes are in the coordinate's
unit (m or rad). The file is read and checked alone (:func:`read_motion`:
every field known, of its type and in its range), then placed on a scenario
(:meth:`Motion.on`: the rig must have each coordinate, every frequency must
lie below the controller's Nyquist rate), giving a :class:`SineMotion`, the
:class:`~hpm.systems.trajectories.Trajectory` the blocks follow. Past its
duration a motion holds its last pose at rest, as a waypoint path does.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np

from hpm import data_path
from hpm.plant.errors import InputError, TrajectoryError, excerpt
from hpm.plant.parameters import Scenario

from .trajectories import COORDINATE_KEYS, Trajectory, resolve_trajectory

__all__ = ["MOTION_DIR", "Sine", "Motion", "SineMotion", "read_motion", "motion_from_document",
           "motion_names", "resolve_path"]

MOTION_DIR = data_path("scenarios", "motions")

# What a motion file may hold, and each number's range: (low, high, unit).
_MAX_DURATION_S = 3600.0
_AMPLITUDE = (-10.0, 10.0)
_PHASE_RAD = (-10.0, 10.0)
_TERM_KEYS = ("amplitude", "frequency_hz", "phase_rad")


@dc.dataclass(frozen=True)
class Sine:
    """One term ``amplitude sin(2 pi frequency_hz t + phase_rad)``."""

    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0


@dc.dataclass(frozen=True)
class Motion:
    """A motion file's content: ``sines`` by coordinate key (``"z_m"``), the
    ``duration_s``, its ``name`` and ``source`` (what messages call it)."""

    name: str
    duration_s: float
    sines: dict
    source: str = "<motion>"

    def document(self) -> dict:
        """The file's plain data, which :func:`motion_from_document` reads back."""
        return {"duration_s": self.duration_s,
                "motion": {key: [dc.asdict(term) for term in terms]
                           for key, terms in self.sines.items()}}

    def on(self, scenario: Scenario) -> "SineMotion":
        """This motion about ``scenario``'s home pose: the rig must have each
        coordinate, and every frequency must lie below the Nyquist rate of
        the controller's sampling. Raises :class:`TrajectoryError` naming
        the field."""
        rig = scenario.rig
        names = rig.coordinates
        keys = [COORDINATE_KEYS[n] for n in names]
        nyquist = 0.5 / scenario.controller.sample_period_s
        for key, terms in self.sines.items():
            if key not in keys:
                raise _error(self.source, f"motion.{key}", [dc.asdict(t) for t in terms],
                             f"the rig of scenario {excerpt(scenario.name)} has no coordinate "
                             f"'{key}'; it has {', '.join(keys)}")
            for k, term in enumerate(terms):
                if not term.frequency_hz < nyquist:
                    raise _error(self.source, f"motion.{key}[{k}].frequency_hz",
                                 term.frequency_hz,
                                 f"must be in [0, {nyquist:g}) Hz: below the Nyquist rate of "
                                 f"the controller's sampling (controller.sample_period_s = "
                                 f"{scenario.controller.sample_period_s:g} s)")
        return SineMotion(self, rig.support.home_pose, names)


class SineMotion(Trajectory):
    """A :class:`Motion` placed on a rig: ``q(t) = home + sum_k A_k sin(2 pi
    f_k t + phi_k)`` per coordinate for ``0 <= t <= duration_s``, with its
    exact first and second derivatives; outside, the pose at the nearer end,
    at rest."""

    def __init__(self, motion: Motion, home, coordinates):
        self.motion = motion
        self.name = motion.name
        self.duration_s = motion.duration_s
        self.coordinates = tuple(coordinates)
        self.home = np.array(home, float)
        self.home.setflags(write=False)
        index = {COORDINATE_KEYS[n]: j for j, n in enumerate(self.coordinates)}
        self._terms = [(index[key], term.amplitude, 2.0 * math.pi * term.frequency_hz,
                        term.phase_rad) for key, terms in motion.sines.items() for term in terms]

    def document(self) -> dict:
        return self.motion.document()

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        inside = ((t >= 0.0) & (t <= self.duration_s))[..., None]
        clipped = np.clip(t, 0.0, self.duration_s)
        shape = t.shape + (len(self.coordinates),)
        q = np.broadcast_to(self.home, shape).copy()
        qd, qdd = np.zeros(shape), np.zeros(shape)
        for j, amplitude, omega, phase in self._terms:
            angle = omega * clipped + phase
            s, c = np.sin(angle), np.cos(angle)
            q[..., j] += amplitude * s
            qd[..., j] += amplitude * omega * c
            qdd[..., j] -= amplitude * omega * omega * s
        return q, np.where(inside, qd, 0.0), np.where(inside, qdd, 0.0)


def _error(source: str, field: str, value, allowed: str) -> TrajectoryError:
    return TrajectoryError(f"{source}: field '{field}' = {excerpt(value)}: {allowed}")


def _number(value, source: str, field: str, low: float, high: float, unit: str, *,
            low_open: bool = False) -> float:
    """``value`` as a float in ``[low, high]`` (``(low, high]`` when
    ``low_open``), or the one line naming the field."""
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (value > low if low_open else value >= low)
          and value <= high)
    if not ok:
        bracket = "(" if low_open else "["
        raise _error(source, field, value, f"must be a finite number in {bracket}{low:g}, "
                     f"{high:g}] {unit}".rstrip())
    return float(value)


def _terms(value, source: str, key: str) -> tuple:
    """The sines of coordinate ``key``: a list of ``{amplitude, frequency_hz,
    phase_rad}`` (phase optional)."""
    unit = key.rsplit("_", 1)[1]
    if not isinstance(value, list):
        raise _error(source, f"motion.{key}", value, "must be a list of sines, each "
                     "{amplitude, frequency_hz, phase_rad}")
    terms = []
    for k, term in enumerate(value):
        field = f"motion.{key}[{k}]"
        if not (isinstance(term, dict) and {"amplitude", "frequency_hz"} <= set(term)
                and set(term) <= set(_TERM_KEYS)):
            raise _error(source, field, term, "must have the keys amplitude and frequency_hz, "
                         "and may have phase_rad")
        terms.append(Sine(
            _number(term["amplitude"], source, f"{field}.amplitude", *_AMPLITUDE, unit),
            _number(term["frequency_hz"], source, f"{field}.frequency_hz", 0.0, 1.0e6, "Hz"),
            _number(term.get("phase_rad", 0.0), source, f"{field}.phase_rad", *_PHASE_RAD,
                    "rad")))
    return tuple(terms)


def motion_from_document(document, source: str, name: str) -> Motion:
    """A checked :class:`Motion` from a motion file's plain data."""
    if not isinstance(document, dict):
        raise _error(source, "document", document, "must be a mapping of duration_s and motion")
    for key in document:
        if key not in ("duration_s", "motion"):
            raise _error(source, str(key)[:40], document[key], "unknown key; a motion "
                         "file has duration_s and motion")
    for key in ("duration_s", "motion"):
        if key not in document:
            raise _error(source, key, None, "is missing: a motion file has duration_s and "
                         "motion")
    duration = _number(document["duration_s"], source, "duration_s", 0.0, _MAX_DURATION_S, "s",
                       low_open=True)
    offsets = document["motion"]
    if not isinstance(offsets, dict):
        raise _error(source, "motion", offsets, "must be a mapping of coordinates (z_m, "
                     "roll_rad, ...) to their sines")
    sines = {}
    for key, value in offsets.items():
        if key not in COORDINATE_KEYS.values():
            raise _error(source, f"motion.{str(key)[:40]}", value, "unknown coordinate; "
                         f"coordinates are {', '.join(COORDINATE_KEYS.values())}")
        sines[key] = _terms(value, source, key)
    return Motion(name, duration, sines, source)


def read_motion(path, field: str = "motion file") -> Motion:
    """The motion file at ``path``, read by the one input reader
    (:mod:`hpm.plant.files`) and checked alone."""
    from hpm.plant.files import read_yaml_file

    path = Path(path)
    try:
        document = read_yaml_file(path, field)
    except InputError as err:
        raise TrajectoryError(str(err)) from None
    return motion_from_document(document, str(path), path.stem)


def motion_names() -> list[str]:
    """The motions shipped in ``scenarios/motions``, by name (``heave``)."""
    return sorted(p.stem for p in MOTION_DIR.glob("*.yaml"))


def resolve_path(value, scenario: Scenario | None = None, *, here=None,
                 field: str = "trajectory") -> Trajectory:
    """The trajectory ``value`` names, as
    :func:`~hpm.systems.trajectories.resolve_trajectory` resolves it, and
    besides a motion: the name of one shipped (:func:`motion_names`) or a
    file ``*.yaml`` that has ``motion:``, placed on ``scenario``
    (:meth:`Motion.on`). Raises :class:`TrajectoryError` naming ``field``."""
    from hpm.plant.files import read_yaml_file

    allowed = (f"must be 1, 2, a motion ({', '.join(motion_names())}) or a waypoint or motion "
               "file *.yaml")
    text = str(value) if isinstance(value, (str, Path)) else None
    paper = not isinstance(value, bool) and value in (1, 2, "1", "2")
    if isinstance(value, Trajectory) or paper:
        return resolve_trajectory(value, here=here, field=field)
    if text is not None and text.endswith((".yaml", ".yml")):
        path = Path(here) / text if here is not None and (Path(here) / text).exists() \
            else Path(text)
    elif text is not None and text in motion_names():
        path = MOTION_DIR / f"{text}.yaml"
    else:
        raise TrajectoryError(f"{field} = {excerpt(value)}: {allowed}", allowed)
    try:
        document = read_yaml_file(path, field) if path.is_file() else None
    except InputError:
        document = None  # the waypoint reader names what is wrong with it
    if not (isinstance(document, dict) and "motion" in document):
        return resolve_trajectory(value, here=here, field=field)
    if scenario is None:
        raise TrajectoryError(f"{field} = {excerpt(text)}: a motion is about a rig's home pose; "
                              "give the scenario it runs on")
    return motion_from_document(document, str(path), path.stem).on(scenario)
