"""A digest of the code that computes a unit, stable across processes and Python runs.

A unit's stored result is only as current as the code that made it. :func:`code_digest` hashes
what a unit function *is*: its bytecode, constants and names, recursively through nested
functions and code objects, the functions and classes of its own module that it reaches through
its globals, its defaults and closure cells, and an optional ``version``. The study engine
(:func:`infocontrol.study.run_study`) stores it beside every unit and reuses a unit only when
the digest is today's.

Nothing in the digest depends on the process: no ``id()``, no memory address, no ``hash()`` (sets
are sorted by their rendered items), no file name or line number (moving a function or adding a
blank line above it leaves its digest alone).
"""

from __future__ import annotations

import dataclasses
import dis
import functools
import hashlib
import json
import types

import numpy as np

__all__ = ["code_digest"]

_FORMAT = "infocontrol.code_digest/1"  # bump if the rendering below changes
_CONST_OPS = frozenset(dis.hasconst)


def code_digest(fn, *, version=None) -> str:
    """A SHA-256 digest (32 hex digits) of the code of the unit function ``fn``.

    Parameters
    ----------
    fn : callable
        A unit function: a plain function or lambda (also one cloudpickled by value), a
        ``functools.partial``, a bound method, or an instance of a class with ``__call__``.
    version : str or int, optional
        Your own label of the code, hashed with it: change it to mark a change that the digest
        cannot see (below).

    Returns
    -------
    str
        32 hex digits.

    Raises
    ------
    TypeError
        ``fn`` is not callable, or ``version`` is neither None, a str nor an int.

    Notes
    -----
    What the digest sees:

    - a function's bytecode, constants, names, argument counts and flags, and, recursively,
      every code object in its constants (nested functions, lambdas, comprehensions); its
      default arguments and closure cells (by value);
    - through the names its code reads, the globals of its module: functions and classes
      *defined in the same module* as ``fn`` in full (so a helper ``fn`` calls is covered),
      values (numbers, strings, tuples, lists, dicts, sets, numpy arrays, dataclass instances)
      by value, and functions and classes of *other* modules by their package and qualified
      name only;
    - ``functools.partial``: the function, its arguments and keywords; a bound method: the
      function and its instance; a callable instance: its class (methods in full when it is
      defined in ``fn``'s module) and its ``__dict__``. A cloudpickled function has the same
      digest as the original.

    What it cannot see: the code of other modules (a library function the unit calls, such as
    ``infocontrol.random_walk``, changed), a file or environment variable the unit reads, and
    objects other than the values above (seen by type only). A docstring is not part of the
    code. The same source gives the same digest in every process and Python run of one
    interpreter version; another minor version of Python compiles other bytecode, so units
    stored under it are recomputed (or re-stamped after ``paper/verify_units.py`` finds them
    identical). Library changes are what ``paper/verify_units.py`` covers: it recomputes
    stored units with today's code, whole, and compares them value by value.

    Examples
    --------
    >>> from infocontrol.study import code_digest
    >>> def unit(u):
    ...     return u["x"] * 0.1
    >>> def changed(u):
    ...     return u["x"] * 0.5
    >>> len(code_digest(unit)), code_digest(unit) == code_digest(changed)
    (32, False)
    >>> code_digest(unit) == code_digest(unit, version=2)
    False
    """
    if not callable(fn):
        raise TypeError(f"The 'fn' parameter of code_digest must be callable. Got {fn!r} instead.")
    if version is not None and (isinstance(version, bool) or not isinstance(version, (str, int))):
        raise TypeError(
            "The 'version' parameter of code_digest must be None, a str or an int. "
            f"Got {version!r} of type {type(version).__name__} instead."
        )
    rendered = _Renderer(_home_module(fn)).callable(fn)
    text = json.dumps([_FORMAT, rendered, version], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _home_module(fn) -> str:
    """The module whose functions and classes are followed in full: ``fn``'s own."""
    while isinstance(fn, functools.partial):
        fn = fn.func
    if isinstance(fn, types.MethodType):
        fn = fn.__func__
    if not isinstance(fn, (types.FunctionType, type)):
        fn = type(fn)
    return getattr(fn, "__module__", None) or ""


def _ref(obj) -> list:
    """A function or class of another module: its package and qualified name (robust to moving
    it between the modules of its package; a different function bound to a name still shows)."""
    module = getattr(obj, "__module__", None) or ""
    name = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None) or "?"
    return ["ref", module.partition(".")[0], str(name)]


class _Renderer:
    """Renders code and values as JSON-able lists, deterministically.

    ``id()`` is used only to stop at cycles and repeats: a function, class or container met
    again is rendered as a back-reference by name, and since the walk's order is fixed by the
    code, so is where the back-references fall."""

    def __init__(self, home: str):
        self.home = home
        self.seen: set[int] = set()

    # -- callables ---------------------------------------------------------------------------
    def callable(self, fn) -> list:
        if isinstance(fn, functools.partial):
            return ["partial", self.callable(fn.func), self.value(fn.args),
                    self.value(fn.keywords)]  # fmt: skip
        if isinstance(fn, types.MethodType):
            return ["method", self.callable(fn.__func__), self.state(fn.__self__)]
        if isinstance(fn, types.FunctionType):
            return self.function(fn)
        if isinstance(fn, type):
            return self.klass(fn)
        if isinstance(getattr(fn, "py_func", None), types.FunctionType):
            return ["jit", self.function(fn.py_func)]  # a numba dispatcher: its Python source
        if isinstance(fn, (types.BuiltinFunctionType, np.ufunc)):
            return _ref(fn)
        return ["instance", self.klass(type(fn)), self.state(fn)]

    def function(self, f: types.FunctionType) -> list:
        if id(f) in self.seen:
            return ["again", f.__qualname__]
        self.seen.add(id(f))
        closure = [self._cell(c) for c in (f.__closure__ or ())]
        return ["function", self.code(f.__code__, f.__globals__), self.value(f.__defaults__),
                self.value(f.__kwdefaults__), closure]  # fmt: skip

    def _cell(self, cell) -> list:
        try:
            return self.value(cell.cell_contents)
        except ValueError:  # an empty cell (a name assigned after the inner function)
            return ["empty"]

    def klass(self, cls: type) -> list:
        if cls.__module__ != self.home:
            return _ref(cls)
        if id(cls) in self.seen:
            return ["again", cls.__qualname__]
        self.seen.add(id(cls))
        members = []
        for name in sorted(vars(cls)):
            if name in ("__dict__", "__weakref__", "__module__", "__doc__", "__qualname__"):
                continue
            members.append([name, self.member(vars(cls)[name])])
        bases = [self.klass(b) for b in cls.__bases__ if b is not object]
        return ["class", cls.__qualname__, bases, members]

    def member(self, m) -> list:
        if isinstance(m, (staticmethod, classmethod)):
            return [type(m).__name__, self.value(m.__func__)]
        if isinstance(m, property):
            return ["property", *(self.value(f) for f in (m.fget, m.fset, m.fdel))]
        return self.value(m)

    def state(self, obj) -> list:
        """An instance's attributes (``__dict__``), by value."""
        attrs = getattr(obj, "__dict__", None)
        if isinstance(attrs, dict):
            return ["state", self.value(dict(attrs))]
        return ["state", ["object", *_ref(type(obj))[1:]]]

    # -- code --------------------------------------------------------------------------------
    def code(self, co: types.CodeType, env: dict | None) -> list:
        loaded = {i.arg for i in dis.get_instructions(co) if i.opcode in _CONST_OPS}
        consts = []
        for i, c in enumerate(co.co_consts):
            if i == 0 and isinstance(c, str) and 0 not in loaded:
                continue  # a docstring: never loaded, part of no result
            consts.append(self.code(c, env) if isinstance(c, types.CodeType) else self.value(c))
        reads = []
        for name in dict.fromkeys(co.co_names):  # globals (and attributes) the code names
            if env is not None and name in env:
                reads.append([name, self.value(env[name])])
        return [
            "code", co.co_code.hex(), co.co_argcount, co.co_posonlyargcount,
            co.co_kwonlyargcount, co.co_flags, consts, list(co.co_names), list(co.co_varnames),
            list(co.co_freevars), list(co.co_cellvars),
            getattr(co, "co_exceptiontable", b"").hex(), reads,
        ]  # fmt: skip

    # -- values ------------------------------------------------------------------------------
    def value(self, v) -> list:
        if v is None or isinstance(v, (bool, str)):
            return [type(v).__name__, v]
        if isinstance(v, int) and not isinstance(v, np.integer):
            return ["int", int.__repr__(v)]  # an IntEnum's str() is its name in some versions
        if isinstance(v, (float, complex)) and not isinstance(v, np.generic):
            return [type(v).__name__, repr(v)]
        if isinstance(v, bytes):
            return ["bytes", v.hex()]
        if v is Ellipsis:
            return ["ellipsis"]
        if isinstance(v, types.CodeType):
            return self.code(v, None)
        if isinstance(v, types.ModuleType):
            return ["module", v.__name__]
        if isinstance(v, types.FunctionType):
            return self.function(v) if v.__module__ == self.home else _ref(v)
        if isinstance(v, (functools.partial, types.MethodType)):
            return self.callable(v)
        if isinstance(getattr(v, "py_func", None), types.FunctionType):
            return self.value(v.py_func)  # a numba dispatcher of this module, or a reference
        if isinstance(v, type):
            return self.klass(v)
        if isinstance(v, np.ndarray):
            return self.array(v)
        if isinstance(v, np.generic):
            return ["numpy", v.dtype.str, self.value(v.item())]
        if isinstance(v, (tuple, list, dict, set, frozenset)) or dataclasses.is_dataclass(v):
            return self.container(v)
        if callable(v) and not hasattr(v, "__dict__"):
            return _ref(v)  # builtins, ufuncs
        return ["object", *_ref(type(v))[1:]]  # seen by type only

    def container(self, v) -> list:
        if id(v) in self.seen:
            return ["again", type(v).__name__]
        self.seen.add(id(v))
        try:
            if isinstance(v, (tuple, list)):
                return [type(v).__name__, [self.value(x) for x in v]]
            if isinstance(v, (set, frozenset)):
                items = sorted(json.dumps(self.value(x), separators=(",", ":")) for x in v)
                return [type(v).__name__, items]
            if isinstance(v, dict):
                rows = [[json.dumps(self.value(k), separators=(",", ":")), self.value(x)]
                        for k, x in v.items()]  # fmt: skip
                return ["dict", sorted(rows, key=lambda row: row[0])]
            fields = [[f.name, self.value(getattr(v, f.name, None))]
                      for f in dataclasses.fields(v)]  # fmt: skip
            return ["dataclass", self.klass(type(v)), fields]
        finally:
            self.seen.discard(id(v))  # a value met twice (not in a cycle) renders in full

    def array(self, a: np.ndarray) -> list:
        if a.dtype.hasobject:
            return ["ndarray", "object", list(a.shape), [self.value(x) for x in a.ravel()]]
        data = np.ascontiguousarray(a).tobytes()
        return ["ndarray", a.dtype.str, list(a.shape), hashlib.sha256(data).hexdigest()]
