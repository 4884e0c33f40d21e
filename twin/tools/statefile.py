"""Object graphs as data: JSON for the structure, ``.npy`` members for the arrays (issue 32).

The replacement of pickle for mission checkpoints. :func:`encode` walks an object graph and
writes one JSON document (primitives as they are, everything else as a tagged mapping) plus a
set of numpy arrays; :func:`decode` rebuilds it. Nothing in the data names a function to call:
the only types rebuilt are

- plain values (None, bool, int, float, str, list, tuple, dict, set, frozenset, bytes, Path),
- numpy arrays and scalars of non-object dtypes (read with ``allow_pickle=False``),
- numpy random generators of the bit generators listed in ``_BIT_GENERATORS``,
- MuJoCo ``MjModel`` / ``MjData`` (their own binary state, from ``__getstate__``),
- scipy ``cKDTree`` (rebuilt from its points and leaf size),
- classes, enums and named tuples defined in the ``twin`` package itself, made with
  ``object.__new__`` and given their saved ``__dict__`` (or their own ``__setstate__``).

Shared objects and cycles are kept (a memo of ids, like pickle's). A document that names
anything else, or is malformed in any way, is refused with :class:`StateError`.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
from collections import deque
from pathlib import Path, PurePath
from typing import Any

import numpy as np

#: numpy bit generators a checkpoint may hold (those ``np.random.default_rng`` and friends use).
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
_MJ_TYPES = ("MjModel", "MjData")


class StateError(ValueError):
    """The document is not an object graph this module wrote, or names a forbidden type."""


def _class_path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _twin_class(path: Any) -> type:
    """The class named ``module:qualname``, only if it is defined in the twin package."""
    if not isinstance(path, str) or ":" not in path:
        raise StateError(f"a class name module:qualname, got {path!r:.80}")
    mod_name, qual = path.split(":", 1)
    if not (mod_name == "twin" or mod_name.startswith("twin.")):
        raise StateError(f"a class of the twin package, got {path!r:.80}")
    try:
        obj: Any = importlib.import_module(mod_name)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise StateError(f"a class of this version of twin, got {path!r:.80}") from None
    if not isinstance(obj, type) or _class_path(obj) != path:
        raise StateError(f"a class defined in twin, got {path!r:.80}")
    return obj


class Encoder:
    """One graph -> (document, arrays). Objects are kept alive while encoding so that ids of
    temporaries (a ``__getstate__`` copy) are never reused within one document."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        self._memo: dict[int, int] = {}
        self._keep: list[Any] = []

    def _array(self, a: np.ndarray) -> str:
        if a.dtype.hasobject:
            raise TypeError(f"an array of Python objects ({a.dtype}) cannot be stored")
        key = f"a{len(self.arrays)}"
        self.arrays[key] = a
        return key

    def encode(self, obj: Any) -> Any:
        t = type(obj)
        if obj is None or t in (bool, int, float, str):
            return obj
        if t is tuple:
            return {"t": "tuple", "v": [self.encode(e) for e in obj]}
        if isinstance(obj, PurePath):
            return {"t": "path", "v": str(obj)}
        if isinstance(obj, np.generic):
            return {"t": "npscalar", "k": self._array(np.asarray(obj))}
        if isinstance(obj, np.dtype):
            return {"t": "dtype", "v": obj.str}
        i = self._memo.get(id(obj))
        if i is not None:
            return {"t": "ref", "i": i}
        i = self._memo[id(obj)] = len(self._memo)
        self._keep.append(obj)
        return {"i": i, **self._encode_new(obj)}

    def _encode_new(self, obj: Any) -> dict[str, Any]:
        t = type(obj)
        if t is list:
            return {"t": "list", "v": [self.encode(e) for e in obj]}
        if t is dict:
            return {"t": "dict", "k": [self.encode(k) for k in obj],
                    "v": [self.encode(v) for v in obj.values()]}
        if t in (set, frozenset):
            return {"t": t.__name__, "v": [self.encode(e) for e in obj]}
        if t is deque:
            return {"t": "deque", "v": [self.encode(e) for e in obj], "m": obj.maxlen}
        if t is bytes:
            return {"t": "bytes", "k": self._array(np.frombuffer(obj, np.uint8))}
        if t is np.ndarray:
            return {"t": "ndarray", "k": self._array(obj)}
        if t is np.random.Generator:
            bg = obj.bit_generator
            return {"t": "rng", "bg": type(bg).__name__, "s": self.encode(bg.state)}
        if t.__module__.startswith("mujoco") and t.__name__ in _MJ_TYPES:
            blob = np.frombuffer(obj.__getstate__(), np.uint8)
            return {"t": "mujoco", "c": t.__name__, "k": self._array(blob)}
        if t.__name__ == "cKDTree" and t.__module__.startswith("scipy.spatial"):
            return {"t": "kdtree", "k": self._array(np.asarray(obj.data)),
                    "leaf": int(obj.leafsize)}
        path = _class_path(t)
        _twin_class(path)  # only twin's own classes (the same check as on reading)
        if isinstance(obj, enum.Enum):
            return {"t": "enum", "c": path, "v": self.encode(obj.value)}
        if isinstance(obj, tuple):  # a NamedTuple
            return {"t": "ntuple", "c": path, "v": [self.encode(e) for e in obj]}
        return {"t": "object", "c": path, "s": self.encode(obj.__getstate__())}


class Decoder:
    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.arrays = arrays
        self._memo: dict[int, Any] = {}

    def _array(self, node: dict[str, Any]) -> np.ndarray:
        a = self.arrays.get(node.get("k"))  # type: ignore[arg-type]
        if a is None:
            raise StateError(f"an array member {node.get('k')!r:.40} (missing)")
        return a

    def _items(self, node: dict[str, Any], key: str = "v") -> list[Any]:
        v = node.get(key)
        if not isinstance(v, list):
            raise StateError(f"a list under {key!r} of a {node.get('t')!r:.40} node")
        return [self.decode(e) for e in v]

    def decode(self, node: Any) -> Any:
        if node is None or type(node) in (bool, int, float, str):
            return node
        if not isinstance(node, dict) or not isinstance(node.get("t"), str):
            raise StateError(f"a tagged node, got {type(node).__name__}")
        t = node["t"]
        if t == "ref":
            try:
                return self._memo[node["i"]]
            except (KeyError, TypeError):
                raise StateError("a reference to an object defined before") from None
        if t == "tuple":
            return tuple(self._items(node))
        if t == "path":
            return Path(str(node.get("v")))
        if t == "npscalar":
            return self._array(node)[()]
        if t == "dtype":
            return np.dtype(str(node.get("v")))
        i = node.get("i")
        if type(i) is not int or i in self._memo:
            raise StateError(f"a new object id, got {i!r:.40}")
        return self._decode_new(t, i, node)

    def _decode_new(self, t: str, i: int, node: dict[str, Any]) -> Any:
        memo = self._memo
        if t == "list":
            out: list[Any] = []
            memo[i] = out
            out.extend(self._items(node))
            return out
        if t == "dict":
            d: dict[Any, Any] = {}
            memo[i] = d
            d.update(zip(self._items(node, "k"), self._items(node), strict=True))
            return d
        if t in ("set", "frozenset", "deque", "bytes", "ndarray", "rng", "mujoco", "kdtree",
                 "enum", "ntuple"):
            memo[i] = v = self._value(t, node)
            return v
        if t == "object":
            cls = _twin_class(node.get("c"))
            obj: Any = object.__new__(cls)
            memo[i] = obj
            _set_state(obj, self.decode(node.get("s")))
            return obj
        raise StateError(f"a known node type, got {t!r:.40}")

    def _value(self, t: str, node: dict[str, Any]) -> Any:
        if t == "set":
            return set(self._items(node))
        if t == "frozenset":
            return frozenset(self._items(node))
        if t == "deque":
            m = node.get("m")
            return deque(self._items(node), maxlen=m if type(m) is int and m >= 0 else None)
        if t == "bytes":
            return self._array(node).astype(np.uint8).tobytes()
        if t == "ndarray":
            return self._array(node)
        if t == "rng":
            name = node.get("bg")
            if name not in _BIT_GENERATORS:
                raise StateError(f"a numpy bit generator ({', '.join(_BIT_GENERATORS)}), "
                                 f"got {name!r:.40}")
            bg = getattr(np.random, str(name))()
            bg.state = self.decode(node.get("s"))
            return np.random.Generator(bg)
        if t == "mujoco":
            # the one mujoco import outside twin.sim (tests/test_structure.py allows it): the
            # objects rebuild themselves from their own state; twin.tools imports no twin.sim
            import mujoco

            name = node.get("c")
            if name not in _MJ_TYPES:
                raise StateError(f"one of {', '.join(_MJ_TYPES)}, got {name!r:.40}")
            cls = getattr(mujoco, str(name))
            obj = cls.__new__(cls)
            obj.__setstate__(self._array(node).astype(np.uint8).tobytes())
            return obj
        if t == "kdtree":  # rebuilt from its points: the same tree (scipy's defaults)
            from scipy.spatial import cKDTree

            leaf = node.get("leaf")
            if type(leaf) is not int or leaf < 1:
                raise StateError(f"a positive leaf size, got {leaf!r:.40}")
            data = self._array(node)
            if data.ndim != 2 or data.dtype != np.float64:
                raise StateError("kd-tree points as an (n, d) float64 array")
            return cKDTree(data, leafsize=leaf)
        cls = _twin_class(node.get("c"))
        if t == "enum":
            if not issubclass(cls, enum.Enum):
                raise StateError(f"an enum class, got {node.get('c')!r:.80}")
            return cls(self.decode(node.get("v")))
        if not (issubclass(cls, tuple) and hasattr(cls, "_fields")):
            raise StateError(f"a named tuple class, got {node.get('c')!r:.80}")
        return cls(*self._items(node))


def _set_state(obj: Any, state: Any) -> None:
    """What pickle does with a state (``__setstate__``, else the ``__dict__`` / slots), after
    checking a dataclass gets every one of its fields."""
    cls = type(obj)
    if dataclasses.is_dataclass(cls):
        given = set(state) if isinstance(state, dict) else set()
        missing = {f.name for f in dataclasses.fields(cls)} - given
        if missing:
            raise StateError(f"{cls.__qualname__} with its fields (missing "
                             f"{', '.join(sorted(missing))[:80]})")
    if hasattr(cls, "__setstate__"):
        obj.__setstate__(state)
        return
    slots: dict[str, Any] = {}
    if isinstance(state, tuple) and len(state) == 2:
        state, slots = state
    if state is not None:
        if not isinstance(state, dict) or not all(isinstance(k, str) for k in state):
            raise StateError(f"the attributes of a {cls.__qualname__} as a mapping")
        obj.__dict__.update(state)
    for k, v in (slots or {}).items():
        object.__setattr__(obj, str(k), v)
