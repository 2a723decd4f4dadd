"""Character files: a figure as a JSON document, read into a spec or written from one.

A file is one JSON object with ``"format": "bsr-gym-character"``, a ``"version"`` (this reader:
:data:`VERSION`), a ``"kind"`` (a key of :data:`KINDS`: ``"articulated"``, ``"mass_spring"`` or
``"urdf"``), a ``"name"`` and the fields of that kind's spec class, by the same names
(docs/characters.md is the reference). Every field is checked before anything is built: an
unknown field, a missing one or a value of the wrong form raises one :class:`CharacterFileError`
that names the file, the field and the form expected.
"""
from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np

from bsr_gym.characters.articulated import ArticulatedSpec, Rod
from bsr_gym.characters.mass_spring import MassSpringSpec
from bsr_gym.characters.urdf import UrdfJoint, UrdfSpec
from bsr_gym.registry import Registry

FORMAT = "bsr-gym-character"
VERSION = 1
# kind -> the spec class a file of that kind becomes; its nested records by field name
KINDS = Registry("character kind", {"articulated": ArticulatedSpec, "mass_spring": MassSpringSpec, "urdf": UrdfSpec})
_RECORDS: dict[tuple[type, str], type] = {(ArticulatedSpec, "rods"): Rod, (UrdfSpec, "joints"): UrdfJoint}
_HEADER = ("format", "version", "kind")
MAX_BYTES = 10_000_000  # a character file larger than this is refused before it is parsed

# The physical range of each quantity a file sets, (smallest, largest), both accepted; a value
# outside (or not finite) is refused naming the field and the range. The limits are far beyond any
# figure the simulators hold stably, and keep a typo (a mass of 1e300, friction -5) out of them.
LIMITS: dict[tuple[type, str], tuple[float, float]] = {
    **{(Rod, name): limits for name, limits in {
        "start": (-100.0, 100.0), "end": (-100.0, 100.0),  # m
        "mass": (1e-4, 1e4), "radius": (1e-4, 10.0), "max_torque": (1e-3, 1e5),  # kg, m, N m
        "theta_limits": (-math.pi, math.pi), "psi_limits": (-math.pi, math.pi),  # rad
        "contacts": (0.0, 1.0), "feet": (0.0, 1.0)}.items()},  # fractions along the rod
    **{(ArticulatedSpec, name): limits for name, limits in {
        "contact_radius": (1e-4, 1.0), "friction": (0.0, 10.0), "saturation": (1e-3, math.pi),
        "damping_time": (0.0, 10.0), "fall_height": (0.0, 1.0), "fall_tilt_cos": (-1.0, 1.0),
        "start_velocity": (-100.0, 100.0)}.items()},
    **{(MassSpringSpec, name): limits for name, limits in {
        "nodes": (-100.0, 100.0), "mass": (1e-4, 1e4), "radius": (1e-4, 10.0),
        "edge_stiffness": (0.0, 1e7), "edge_damping": (0.0, 1e5), "cross_stiffness": (0.0, 1e7),
        "cross_damping": (0.0, 1e5), "rest_range": (0.0, 1.0), "actuation_tau": (1e-4, 100.0),
        "friction": (0.0, 10.0), "side": (0.0, 100.0)}.items()},
    **{(UrdfSpec, name): limits for name, limits in {
        "friction": (0.0, 10.0), "saturation": (1e-3, math.pi), "damping_time": (0.0, 10.0),
        "fall_height": (0.0, 1.0), "fall_tilt_cos": (-1.0, 1.0), "start_velocity": (-100.0, 100.0)}.items()},
}
# The most of each list a file may hold: a figure past these is no figure a search could move
# (10,000 rods take seconds to build, then fail in the simulator).
SIZES: dict[tuple[type, str], tuple[int, int]] = {
    (ArticulatedSpec, "rods"): (2, 64), (MassSpringSpec, "nodes"): (2, 256), (MassSpringSpec, "springs"): (1, 4096),
    (Rod, "contacts"): (0, 16),
}


class CharacterFileError(ValueError):
    """A character file (or dict) that cannot become a figure; the message names where and why."""


def read_character(source: str | Path | dict, where: str | None = None):
    """The spec of a character file (a path) or of its parsed JSON (a dict)."""
    if isinstance(source, dict):
        return spec_from_dict(source, where or "character", base=Path.cwd())
    path = Path(source)
    where = where or str(path)
    from bsr_gym.inputs import read_json

    try:
        data = read_json(path, "character file", max_bytes=MAX_BYTES)
    except ValueError as error:
        raise CharacterFileError(str(error)) from None
    return spec_from_dict(data, where, base=path.parent)


def spec_from_dict(data: Any, where: str, base: Path | None = None):
    """The spec of one parsed character document; ``base`` is the folder relative paths start from."""
    if not isinstance(data, dict):
        raise CharacterFileError(f"{where}: a character is a JSON object, not {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise CharacterFileError(f"{where}: field 'format' must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise CharacterFileError(f"{where}: field 'version' must be {VERSION} (this bsr-gym reads version {VERSION}), "
                                 f"got {data.get('version')!r}")
    kind = data.get("kind")
    if kind not in KINDS:
        raise CharacterFileError(f"{where}: field 'kind' must be one of {sorted(KINDS)}, got {kind!r}")
    cls = KINDS[kind]
    fields = {k: v for k, v in data.items() if k not in _HEADER}
    if cls is UrdfSpec and "urdf" in fields and isinstance(fields["urdf"], str):
        fields["urdf"] = _resolve_urdf(fields["urdf"], base, where)
    return _build(cls, fields, where)


def spec_to_dict(spec) -> dict[str, Any]:
    """The JSON document of a spec (the inverse of :func:`spec_from_dict`, floats exact)."""
    kind = next(k for k, cls in KINDS.items() if isinstance(spec, cls))
    return {"format": FORMAT, "version": VERSION, "kind": kind, **_plain(spec)}


def write_character(spec, path: str | Path) -> None:
    """Write a spec as a character file (JSON; Python's float repr keeps every value exact)."""
    Path(path).write_text(dumps(spec_to_dict(spec)) + "\n")


def dumps(value: Any, indent: str = "") -> str:
    """JSON laid out for people: objects one field a line, lists of plain values on one line."""
    inner = indent + "  "
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value)


def _plain(value: Any) -> Any:
    """A spec value as JSON data: dataclasses as objects of their non-default fields."""
    if dataclasses.is_dataclass(value):
        out = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            default = f.default if f.default is not dataclasses.MISSING else dataclasses.MISSING
            if default is dataclasses.MISSING or not _same(v, default):
                out[f.name] = _plain(v)
        return out
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object)))
    except (ValueError, TypeError):
        return a == b


def _build(cls: type, fields: dict, where: str):
    """An instance of dataclass ``cls`` from JSON fields, every field checked against its type hint."""
    if not isinstance(fields, dict):
        raise CharacterFileError(f"{where}: expected a JSON object of {cls.__name__} fields, got {fields!r}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(fields) - set(known))
    if unknown:
        raise CharacterFileError(f"{where}: unknown field {unknown[0]!r}; the fields of {cls.__name__} are "
                                 f"{', '.join(known)}")
    missing = [name for name, f in known.items() if name not in fields
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise CharacterFileError(f"{where}: missing field {missing[0]!r} ({_form(hints[missing[0]])})")
    values = {}
    for name, value in fields.items():
        record = _RECORDS.get((cls, name))
        label = f"{where}: field {name!r}"
        if (cls, name) in SIZES:
            _check_size(value, SIZES[cls, name], label)
        if record is not None:
            if not isinstance(value, list) or not value:
                raise CharacterFileError(f"{label} must be a non-empty list of {record.__name__} objects")
            values[name] = tuple(_build(record, item, f"{where}: {name}[{i}]") for i, item in enumerate(value))
        else:
            values[name] = _convert(value, hints[name], label)
            if (cls, name) in LIMITS:
                _check_range(values[name], LIMITS[cls, name], label)
    try:
        return cls(**values)
    except (ValueError, TypeError) as error:  # the spec's own consistency checks
        raise CharacterFileError(f"{where}: {error}") from None


def _check_size(value: Any, sizes: tuple[int, int], label: str) -> None:
    low, high = sizes
    if isinstance(value, list) and not low <= len(value) <= high:
        raise CharacterFileError(f"{label} must hold {low} to {high} entries, got {len(value)}")


def _check_range(value: Any, limits: tuple[float, float], label: str) -> None:
    """Every number of ``value`` (a number, a tuple or an array of them) within ``limits``."""
    low, high = limits
    numbers = np.asarray(value, dtype=float).ravel() if value is not None else np.empty(0)
    outside = numbers[~((numbers >= low) & (numbers <= high))]
    if outside.size:
        raise CharacterFileError(f"{label} must be within [{low:g}, {high:g}], got {outside[0]:g}")


def _form(hint: Any) -> str:
    """The expected JSON form of a type hint, in words."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is bool:
        return "true or false"
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is str:
        return "a string"
    if hint is np.ndarray:
        return "a list of [x, y, z] points"
    if origin is typing.Union or origin is types.UnionType:
        return " or ".join("null" if a is type(None) else _form(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of ({_form(args[0])})"
        return f"a list of {len(args)}: [{', '.join(_form(a) for a in args)}]"
    if origin is dict:
        return f"an object of {_form(args[1])}"
    return getattr(hint, "__name__", str(hint))


def _convert(value: Any, hint: Any, label: str) -> Any:
    """``value`` checked against ``hint`` and converted to the spec's type (tuples, arrays, floats)."""
    wrong = CharacterFileError(f"{label} must be {_form(hint)}, got {json.dumps(value)[:80]}")
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        for arg in (a for a in args if a is not type(None)):
            try:
                return _convert(value, arg, label)
            except CharacterFileError:
                pass
        raise wrong
    if hint is bool:
        if not isinstance(value, bool):
            raise wrong
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise wrong
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong
        return value
    if hint is str:
        if not isinstance(value, str):
            raise wrong
        return value
    if hint is np.ndarray:
        array = np.asarray(value, dtype=float) if _is_points(value) else None
        if array is None or not np.isfinite(array).all():
            raise wrong
        return array
    if origin is tuple:
        if not isinstance(value, list):
            raise wrong
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{label}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise wrong
        return tuple(_convert(v, a, f"{label}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict:
        if not isinstance(value, dict):
            raise wrong
        return {str(k): _convert(v, args[1], f"{label}[{k!r}]") for k, v in value.items()}
    raise TypeError(f"{label}: no reader for {hint}")  # a spec field this module does not know


def _is_points(value: Any) -> bool:
    return (isinstance(value, list) and len(value) > 0 and all(
        isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        for v in value))


def _resolve_urdf(name: str, base: Path | None, where: str) -> str:
    """A URDF path as written in a file: relative to the file's folder, else inside pybullet_data."""
    from bsr_gym.engines import require_pybullet

    for folder in [base] if base is not None else []:
        candidate = Path(folder) / name
        if candidate.is_file():
            return str(candidate.resolve())
    # pybullet_data ships inside PyBullet; a URDF beside its character file runs on MuJoCo alone
    require_pybullet(f"{where}: the URDF robot {name!r} (its files ship in pybullet_data)")
    import pybullet_data

    candidate = Path(pybullet_data.getDataPath()) / name
    if candidate.is_file():
        return str(candidate.resolve())
    raise CharacterFileError(f"{where}: field 'urdf': no file {name!r} beside the character file or in pybullet_data")
