"""State as data: what a checkpoint holds, in one ``.npz`` that never holds a pickle.

A checkpoint must not be able to run code when it is opened (run folders are shared and
downloaded), so nothing here is a pickle. A state is a tree of plain values: ``None``, bools,
ints, floats, strings, bytes, lists, tuples, dicts, deques, numpy arrays and scalars (never of
dtype object), numpy random generators (their bit generator's state) and the attributes of plain
objects. :func:`dumps` writes the tree as JSON beside its arrays in an ``.npz``; :func:`loads`
reads it back with numpy's ``allow_pickle=False``.

Objects are never made from a file: :func:`state_of` reads an object's attributes, and
:func:`restore` writes them back into an object made by its own constructor from the run's
configuration (a fresh optimizer, a fresh agent), so what a file can do is set data attributes
that the object's own code then reads.
"""
from __future__ import annotations

import base64
import collections
import io
import json
import math
import types
import zipfile
from typing import Any, Callable

import numpy as np

# the bit generators a saved generator may name (numpy's own)
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
_TREE = "tree"  # the .npz entry holding the JSON tree (UTF-8 bytes); arrays are "a0", "a1", ...


class NotData(TypeError):
    """A value that is not data (a function, an open file, a library's object): it cannot be saved."""


class Saved(dict):
    """An object's attributes as data (:func:`state_of`, or read back by :func:`loads`): what
    :func:`restore` writes into an object of the same class made by its constructor."""


def _encode(value: Any, arrays: list[np.ndarray], where: str) -> Any:
    """``value`` as JSON, its arrays appended to ``arrays``; :class:`NotData` for what is not data."""
    if value is None or type(value) in (bool, int, str):
        return value
    if type(value) is float:
        return value if math.isfinite(value) else {"$float": repr(value)}
    if type(value) is bytes:
        return {"$bytes": base64.b64encode(value).decode()}
    if isinstance(value, (np.ndarray, np.generic)):
        array = np.asarray(value)
        if array.dtype.hasobject:
            raise NotData(f"{where}: an array of Python objects is not data")
        arrays.append(array)
        return {"$array": len(arrays) - 1}
    if type(value) in (list, tuple):
        items = [_encode(v, arrays, f"{where}[{k}]") for k, v in enumerate(value)]
        return items if type(value) is list else {"$tuple": items}
    if type(value) is collections.deque:
        return {"$deque": [_encode(v, arrays, f"{where}[{k}]") for k, v in enumerate(value)], "maxlen": value.maxlen}
    if type(value) is Saved:
        return {"$object": {k: _encode(v, arrays, f"{where}.{k}") for k, v in value.items()}}
    if type(value) is dict:
        if all(type(k) is str and not k.startswith("$") for k in value):
            return {k: _encode(v, arrays, f"{where}.{k}") for k, v in value.items()}
        return {"$items": [[_encode(k, arrays, where), _encode(v, arrays, f"{where}[{k!r}]")] for k, v in value.items()]}
    if isinstance(value, np.random.Generator):
        return {"$generator": _encode(value.bit_generator.state, arrays, where)}
    if isinstance(value, np.random.RandomState):
        return {"$random_state": _encode(value.get_state(legacy=False), arrays, where)}
    if isinstance(value, (types.FunctionType, types.MethodType, types.BuiltinFunctionType, type, types.ModuleType)):
        raise NotData(f"{where}: {type(value).__name__} {getattr(value, '__name__', '')!r} is code, not data")
    raise NotData(f"{where}: a {type(value).__module__}.{type(value).__qualname__} is not data")


_HEAP_TYPE = 1 << 9  # CPython's Py_TPFLAGS_HEAPTYPE: a class written in Python, not in C


def _plain_object(value: Any) -> bool:
    """An instance of classes written in Python whose whole state is their attributes (not a tensor,
    whose data lives in C, nor a function or a class)."""
    return (hasattr(value, "__dict__") and not callable(value)
            and all(cls is object or (cls.__flags__ & _HEAP_TYPE and "__slots__" not in vars(cls))
                    for cls in type(value).__mro__))


def _as_data(value: Any, where: str, skip: Callable[[Any], bool] | None, lenient: bool) -> Any:
    """``value`` with the plain objects in it as their :class:`Saved` states; NotData if it is not data."""
    if _plain_object(value):
        if where.count(".") > 32:
            raise NotData(f"{where}: objects nested this deep (or a cycle) are not data")
        return state_of(value, skip, lenient, where=where)
    if type(value) in (list, tuple):
        return type(value)(_as_data(v, f"{where}[{k}]", skip, lenient) for k, v in enumerate(value))
    if type(value) is collections.deque:
        return collections.deque((_as_data(v, f"{where}[{k}]", skip, lenient) for k, v in enumerate(value)),
                                 maxlen=value.maxlen)
    if type(value) is dict:
        return {k: _as_data(v, f"{where}[{k!r}]", skip, lenient) for k, v in value.items()}
    _encode(value, [], where)  # a leaf: data, or NotData naming it
    return value


def state_of(obj: Any, skip: Callable[[Any], bool] | None = None, lenient: bool = False,
             exclude: tuple[str, ...] = (), where: str | None = None) -> Saved:
    """``obj``'s attributes as data (see the module docstring), for :func:`dumps` and :func:`restore`.

    ``skip(value)`` True leaves an attribute out: what the object's constructor makes again from
    the run's configuration (a genome, a function), and so does a name in ``exclude``. Any other
    value that is not data raises :class:`NotData`, naming it, unless ``lenient``: then it is left
    out too (for a library's object, whose constructor remakes what is not data and whose resume
    is tested bit for bit)."""
    where = where or type(obj).__name__
    saved = Saved()
    for name, value in vars(obj).items():
        if name in exclude or (skip is not None and skip(value)):
            continue
        try:
            saved[name] = _as_data(value, f"{where}.{name}", skip, lenient)
        except NotData:
            if not lenient:
                raise
    return saved


def dumps(tree: Any) -> bytes:
    """``tree`` (data, with any :func:`state_of` inside) as the bytes of an ``.npz``."""
    arrays: list[np.ndarray] = []
    encoded = _encode(tree, arrays, "state")
    buffer = io.BytesIO()
    np.savez(buffer, **{_TREE: np.frombuffer(json.dumps(encoded).encode(), np.uint8)},
             **{f"a{k}": array for k, array in enumerate(arrays)})
    return buffer.getvalue()


def loads(data: bytes) -> Any:
    """The tree :func:`dumps` wrote (objects as :class:`Saved`, for :func:`restore`). A ValueError
    for bytes that are not such a file, that are damaged, or that hold a pickle."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            names = set(npz.files)
            if _TREE not in names:
                raise ValueError("it holds no state tree")
            tree = json.loads(npz[_TREE].tobytes().decode())
            arrays = {name: npz[name] for name in names - {_TREE}}
    except (zipfile.BadZipFile, EOFError) as error:
        raise ValueError(f"the file is damaged or not an .npz ({error})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError) as error:
        raise ValueError(f"the file is damaged or not a state ({type(error).__name__}: {error})") from None
    return _decode(tree, arrays)


def _decode(node: Any, arrays: dict[str, np.ndarray]) -> Any:
    if type(node) is list:
        return [_decode(v, arrays) for v in node]
    if type(node) is not dict:
        return node
    if len(node) == 1 or set(node) == {"$deque", "maxlen"}:
        (key, value), = list(node.items())[:1]
        if key == "$array":
            if f"a{value}" not in arrays:
                raise ValueError(f"the state names an array a{value} it does not hold")
            array = arrays[f"a{value}"]
            return array[()] if array.ndim == 0 else array
        if key == "$float":
            if value not in ("nan", "inf", "-inf"):
                raise ValueError(f"the state holds {value!r} where a non-finite float was expected")
            return float(value)
        if key == "$bytes":
            return base64.b64decode(value)
        if key == "$tuple":
            return tuple(_decode(v, arrays) for v in value)
        if key == "$deque":
            return collections.deque((_decode(v, arrays) for v in value), maxlen=node["maxlen"])
        if key == "$items":
            return {_hashable(_decode(k, arrays)): _decode(v, arrays) for k, v in value}
        if key == "$generator":
            return _generator(_decode(value, arrays))
        if key == "$random_state":
            state = np.random.RandomState()
            state.set_state(_bit_generator_state(_decode(value, arrays)))
            return state
        if key == "$object":
            return Saved({k: _decode(v, arrays) for k, v in value.items()})
    return {k: _decode(v, arrays) for k, v in node.items()}


def _hashable(key: Any) -> Any:
    return key.item() if isinstance(key, np.generic) else key


def _bit_generator_state(state: Any) -> dict:
    if not isinstance(state, dict) or state.get("bit_generator") not in BIT_GENERATORS:
        raise ValueError(f"a random generator's state must name one of numpy's {BIT_GENERATORS}")
    return state


def _generator(state: Any) -> np.random.Generator:
    state = _bit_generator_state(state)
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = state
    return np.random.Generator(bit_generator)


def restore(obj: Any, saved: Saved, where: str | None = None) -> None:
    """Write ``saved`` (a :func:`state_of` read back by :func:`loads`) into ``obj``, made anew by its
    constructor: random generators are set in place (so generators shared between attributes stay
    shared), saved objects go into the object already there, and data replaces data. An attribute
    that names one of the class's methods, or an object the constructor did not make, is refused."""
    where = where or type(obj).__name__
    if not isinstance(saved, Saved):
        raise ValueError(f"{where}: the checkpoint holds no saved state here")
    for name, value in saved.items():
        if not name.isidentifier() or name.startswith("__") or callable(getattr(type(obj), name, None)):
            raise ValueError(f"{where}: the checkpoint sets {name!r}, which is not a data attribute")
        current = getattr(obj, name, None)
        if isinstance(value, Saved):
            if current is None or not hasattr(current, "__dict__"):
                raise ValueError(f"{where}.{name}: the checkpoint holds an object the constructor did not make")
            restore(current, value, f"{where}.{name}")
        elif isinstance(value, np.random.Generator) and isinstance(current, np.random.Generator):
            current.bit_generator.state = value.bit_generator.state
        elif isinstance(value, np.random.RandomState) and isinstance(current, np.random.RandomState):
            current.set_state(value.get_state(legacy=False))
        else:
            setattr(obj, name, value)
