"""The protocol every streaming estimator and controller follows.

- The constructor stores settings (each keyword an attribute of that name),
  validates them and ends with `reset()`, which builds the state.
- `step(...)` advances one sample; it never mutates its arguments, and on bad
  input it raises `ValueError` / `TypeError` before touching the state.
- `get_state()` / `set_state()` copy the state out and back (validated and
  atomic: a rejected state changes nothing); pickling and `copy.deepcopy`
  continue a run bit-identically.
- `state_vector()` / `set_state_vector()` / `state_size`: the same state as one
  1-D float64 vector (the packed state; for composite objects their parts in a
  fixed order), the form a python-control I/O system needs.
- `get_params()` / `clone()` rebuild a fresh object with the same settings.
"""

from __future__ import annotations

import copy
import inspect
import numbers

import control as ct
import numpy as np

from .._validation import fail
from ..errors import DIVERGENCE_BOUND
from ._kernels import all_bounded

__all__ = ["StreamingBase", "StepSignals", "StateAttributes", "read_signal", "type_error",
           "refuse_non_real"]

_REAL_KINDS = "fiu"       # numpy dtype kinds accepted as real numbers


def type_error(owner: str, name: str, rule: str, got) -> TypeError:
    """The TypeError of the library's one message form (see `_validation.fail`)."""
    return TypeError(*fail(owner, name, rule, got).args)


def refuse_non_real(owner: str, name: str, value) -> None:
    """Raise TypeError if `value` is a str, bytes, bool or complex (or an array of them).

    NumPy converts ``"1.5"`` and ``True`` to floats and drops imaginary parts
    with a warning; settings and signals of the library must be real numbers.
    """
    if isinstance(value, (str, bytes, bool, np.bool_, complex, np.complexfloating)):
        raise type_error(owner, name, "a real number or array (not str, bool or complex)", value)
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
    elif isinstance(value, (list, tuple)):
        try:
            kind = np.asarray(value).dtype.kind
        except (TypeError, ValueError):     # ragged: left to the caller's shape check
            return
    else:
        return
    if kind not in _REAL_KINDS:
        raise type_error(owner, name, "a real number or array (not str, bool or complex)",
                         value)


def read_signal(owner: str, name: str, value, out: np.ndarray) -> np.ndarray:
    """Copy a real signal into the 1-D buffer `out` after checking type and shape.

    Accepts a float array of the buffer's shape (the common case, no
    conversion), a real scalar when ``len(out) == 1``, or anything NumPy
    converts to a real array of ``len(out)`` entries ((n,), (n, 1), (1, n)).
    Strings, bools and complex values raise TypeError naming the argument; a
    wrong size raises ValueError. Finiteness is not checked here.
    """
    n = out.shape[0]
    if type(value) is np.ndarray:
        if value.dtype.kind not in _REAL_KINDS:
            raise type_error(owner, name, f"a real array of shape ({n},)", value)
        if value.shape == out.shape:
            out[:] = value
            return out
        arr = value
    elif isinstance(value, (bool, np.bool_)):
        raise type_error(owner, name, f"a real array of shape ({n},) (not a bool)", value)
    elif isinstance(value, (int, float, np.integer, np.floating)):
        if n != 1:
            raise fail(owner, name, f"a real array of shape ({n},)", "a scalar")
        try:
            out[0] = value
        except OverflowError:
            raise fail(owner, name, f"finite with |{name}| <= {DIVERGENCE_BOUND:g}",
                       value) from None
        return out
    else:
        refuse_non_real(owner, name, value)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise type_error(owner, name, f"a real array of shape ({n},)", value) from None
    if arr.size != n or (arr.ndim > 1 and max(arr.shape) != n):
        raise fail(owner, name, f"a real array of shape ({n},)", f"shape {arr.shape}")
    out[:] = arr.reshape(n)
    return out


# -- state as named attributes ---------------------------------------------------------
class StateAttributes:
    """Save, validate and restore a state made of named attributes (and children).

    Used by `StreamingBase` (attributes ``_state_attrs``, children
    ``_state_children``) and by the regressors (``_state_names``). Restoring
    works in two passes: `_decode_state` / `_decode_vector` validate the whole
    given state, recursively, and return a plan of assignments; nothing is
    changed until every part passed, then `_commit` applies the plan.
    """

    _state_children: tuple = ()
    #: scalar state attributes that may hold NaN ("not available yet")
    _state_nan_ok: tuple = ()

    def _state_attr_names(self) -> tuple:
        return ()

    @property
    def _state_owner(self) -> str:
        return type(self).__name__

    # -- dict form ----------------------------------------------------------------
    def get_state(self) -> dict:
        """A deep copy of the state (not the settings)."""
        state = {}
        for name in self._state_attr_names():
            value = getattr(self, name)
            state[name] = value.copy() if isinstance(value, np.ndarray) else copy.deepcopy(value)
        for name in self._state_children:
            state[name] = getattr(self, name).get_state()
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state produced by `get_state` of an object with equal settings.

        Every entry is checked first (keys complete, shapes, real and finite
        values, counters nonnegative integers); on a ValueError nothing changes.
        """
        _commit(self._decode_state(state, f"{self._state_owner}.set_state"))

    def _decode_state(self, state, where: str) -> list:
        if not isinstance(state, dict):
            raise fail(where, "state", "a dict from get_state()", type(state).__name__)
        names = self._state_attr_names() + tuple(self._state_children)
        missing = [n for n in names if n not in state]
        if missing:
            raise fail(where, "state", "a dict with the keys " + ", ".join(names),
                       f"missing {', '.join(missing)}")
        plan = [(self, name, _decode_value(where, name, state[name], getattr(self, name),
                                           nan_ok=name in self._state_nan_ok))
                for name in self._state_attr_names()]
        for name in self._state_children:
            plan += _decode_child_state(getattr(self, name), state[name], f"{where}: {name}")
        return plan

    def _assign_state(self, name: str, value) -> None:
        setattr(self, name, value)

    # -- vector form ----------------------------------------------------------------
    def state_vector(self) -> np.ndarray:
        """The whole state as a 1-D float64 vector (a copy), parts in a fixed order.

        The attributes of ``_state_attrs`` in order (arrays flattened, counters
        as floats), then each child's `state_vector`.
        """
        parts = [self._pack_attr(name) for name in self._state_attr_names()]
        parts += [getattr(self, name).state_vector() for name in self._state_children]
        return np.concatenate(parts) if parts else np.zeros(0)

    @property
    def state_size(self) -> int:
        """Length of `state_vector`."""
        return int(self.state_vector().shape[0])

    def set_state_vector(self, v) -> None:
        """Restore a state from `state_vector` of an object with equal settings.

        Validated (a real 1-D array of length `state_size`, finite, counters
        nonnegative integers) and atomic: on an error nothing changes. After
        ``b.set_state_vector(a.state_vector())`` on a fresh `b` with the same
        settings, `a` and `b` continue bit-identically.
        """
        where = f"{self._state_owner}.set_state_vector"
        v = read_state_vector(where, v, self.state_size)
        _commit(self._decode_vector(v, where))

    def _vector_sizes(self) -> list:
        sizes = [self._pack_attr(name).shape[0] for name in self._state_attr_names()]
        sizes += [getattr(self, name).state_size for name in self._state_children]
        return sizes

    def _decode_vector(self, v: np.ndarray, where: str) -> list:
        names = self._state_attr_names()
        plan, pos = [], 0
        for i, size in enumerate(self._vector_sizes()):
            seg = v[pos:pos + size]
            pos += size
            if i < len(names):
                plan.append((self, names[i], self._unpack_attr(names[i], seg, where)))
            else:
                child = getattr(self, self._state_children[i - len(names)])
                plan += child._decode_vector(seg, f"{where}: {self._state_children[i - len(names)]}")
        return plan

    def _pack_attr(self, name: str) -> np.ndarray:
        """One attribute as a 1-D float array (override for other kinds of state)."""
        value = getattr(self, name)
        if isinstance(value, np.ndarray):
            return np.asarray(value, dtype=float).reshape(-1)
        if value is None:
            return np.zeros(0)
        if isinstance(value, (numbers.Real, np.bool_)):
            return np.array([float(value)])
        raise TypeError(f"{self._state_owner}: state attribute `{name}` ({type(value).__name__}) "
                        "has no vector form; override _pack_attr/_unpack_attr")

    def _unpack_attr(self, name: str, seg: np.ndarray, where: str):
        """Inverse of `_pack_attr`: the value for `name` from its segment (validated)."""
        current = getattr(self, name)
        if isinstance(current, np.ndarray):
            value = seg.reshape(current.shape)
            if not np.all(np.isfinite(value)):
                raise fail(where, "v", f"finite in the part of `{name}`", value)
            if current.dtype.kind in "iub":
                _check_integral(where, name, value, boolean=current.dtype.kind == "b")
            return np.array(value, dtype=current.dtype)
        if current is None:
            return None
        x = float(seg[0])
        if isinstance(current, (bool, np.bool_)):
            _check_integral(where, name, seg, boolean=True)
            return bool(x)
        if isinstance(current, numbers.Integral):
            _check_integral(where, name, seg)
            if x < 0:
                raise fail(where, name, "a nonnegative integer", x)
            return int(x)
        if np.isnan(x) and name not in self._state_nan_ok:
            raise fail(where, "v", f"finite in the part of `{name}`", x)
        return x


class StreamingBase(StateAttributes):
    """Mixin implementing the parts of the protocol that are the same everywhere.

    Subclasses list their state attributes in ``_state_attrs`` and may hold
    child objects with their own `get_state` in ``_state_children``.
    """

    _state_attrs: tuple = ()
    _state_children: tuple = ()

    def _state_attr_names(self) -> tuple:
        return tuple(self._state_attrs)

    @classmethod
    def _param_names(cls):
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values()
                if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def get_params(self) -> dict:
        """The constructor settings, by name."""
        return {name: getattr(self, name) for name in self._param_names()}

    def clone(self):
        """A fresh object with the same settings (state reset)."""
        return type(self)(**copy.deepcopy(self.get_params()))

    def __getstate__(self):
        # python-control systems do not pickle (they hold local lambdas); keep
        # their arrays instead, which every retrocost constructor accepts.
        state = self.__dict__.copy()
        for key, value in state.items():
            if isinstance(value, ct.LTI) and not ct.isctime(value, strict=True):
                from .lti import as_discrete_ss
                state[key] = as_discrete_ss(value)
        return state

    def __repr__(self) -> str:
        """One line: the class and the settings that differ from their defaults."""
        sig = inspect.signature(type(self).__init__)
        parts = []
        for name, p in sig.parameters.items():
            if name == "self" or not hasattr(self, name):
                continue
            value = getattr(self, name)
            if p.default is not inspect.Parameter.empty and _same(value, p.default):
                continue
            parts.append(f"{name}={_short(value)}")
        return f"{type(self).__name__}({', '.join(parts)})"


class StepSignals:
    """Reading the (z, y, u_applied) of one ``step`` into preallocated buffers.

    For engine-like classes with sizes ``lz``, ``ly``, ``lu``, buffers
    ``_zbuf``, ``_ybuf``, ``_uabuf`` and the last output ``u``. Types and
    shapes are checked (`read_signal`), then finiteness and the divergence
    bound, all before any state changes.
    """

    def _read_signals(self, z, y, u_applied, *, check=True):
        """(z, y, ua) as buffers (y = z, ua = u when not given); ``check=False`` leaves
        finiteness and the bound to the caller (a compiled kernel checks them)."""
        owner = type(self).__name__
        z = read_signal(owner, "z", z, self._zbuf)
        if y is None:
            if self.ly != self.lz:
                raise fail(owner, "y", f"given each step (ly={self.ly} != lz={self.lz})", None)
            y = z
        else:
            y = read_signal(owner, "y", y, self._ybuf)
        ua = self.u if u_applied is None else read_signal(owner, "u_applied", u_applied,
                                                          self._uabuf)
        if check and not (all_bounded(z) and all_bounded(y) and all_bounded(ua)):
            raise self._not_finite(z, y, ua)
        return z, y, ua

    def _not_finite(self, z, y, ua) -> ValueError:
        bad = next(n for n, v in (("z", z), ("y", y), ("u_applied", ua))
                   if not np.all(np.abs(v) <= DIVERGENCE_BOUND))
        return fail(type(self).__name__, bad,
                    f"finite with |{bad}| <= {DIVERGENCE_BOUND:g}",
                    {"z": z, "y": y, "u_applied": ua}[bad].copy())


# -- helpers ------------------------------------------------------------------------------
def read_state_vector(where: str, v, n: int) -> np.ndarray:
    """`v` as a float64 vector of length n without inf (a TypeError for non-real input).

    NaN is left to the decoders: the state must be finite, except scalar
    attributes a class lists in ``_state_nan_ok`` (NaN for "not available
    yet", e.g. an index before its first window is full).
    """
    if type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (n,):
        arr = v
    else:
        refuse_non_real(where, "v", v)
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise type_error(where, "v", f"a real array of shape ({n},)", v) from None
        if arr.shape != (n,):
            raise fail(where, "v", f"a 1-D array of length state_size = {n}", f"shape {arr.shape}")
    if np.any(np.isinf(arr)):
        raise fail(where, "v", "finite (no inf)", arr)
    return arr


def _check_integral(where, name, value, *, boolean=False):
    arr = np.asarray(value, dtype=float)
    if boolean:
        ok = np.all((arr == 0) | (arr == 1))
    else:
        ok = np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))
    if not ok:
        raise fail(where, name, "0 or 1" if boolean else "integers", value)


def _decode_value(where, name, value, current, *, nan_ok=False):
    """The validated copy of `value` that replaces `current` (no assignment here)."""
    if isinstance(current, np.ndarray):
        refuse_non_real(where, name, value)
        try:
            arr = np.array(value, dtype=current.dtype if current.dtype.kind in "iub" else float)
        except (TypeError, ValueError):
            raise fail(where, name, f"an array of shape {current.shape}", value) from None
        if arr.shape != current.shape:
            raise fail(where, name, f"an array of shape {current.shape}", f"shape {arr.shape}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise fail(where, name, "finite (no NaN or inf)", arr)
        return arr.astype(current.dtype, copy=False)
    if isinstance(current, (bool, np.bool_)):
        if not isinstance(value, (bool, np.bool_)):
            raise fail(where, name, "True or False", value)
        return bool(value)
    if isinstance(current, numbers.Integral):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
                or not float(value).is_integer() or value < 0:
            raise fail(where, name, "a nonnegative integer", value)
        return int(value)
    if isinstance(current, numbers.Real):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
                or np.isinf(value) or (np.isnan(value) and not nan_ok):
            raise fail(where, name, "a finite real number", value)
        return float(value)
    if current is not None and value is not None and type(value) is not type(current):
        raise fail(where, name, f"a {type(current).__name__}", type(value).__name__)
    return copy.deepcopy(value)


def _decode_child_state(child, state, where) -> list:
    """Plan for a child: validated by its own decoder, or its custom set_state at commit."""
    if isinstance(child, StateAttributes) and type(child).set_state is StateAttributes.set_state:
        return child._decode_state(state, where)
    return [(child, None, state)]


def _commit(plan) -> None:
    """Apply a validated plan of (object, attribute name, value) assignments."""
    for obj, name, value in plan:
        if name is None:
            obj.set_state(value)            # a child with its own set_state
        else:
            obj._assign_state(name, value)


def _same(a, b) -> bool:
    try:
        return bool(np.all(a == b)) and np.shape(a) == np.shape(b)
    except Exception:  # noqa: BLE001 - any comparison failure means "different"
        return False


_REPR_MAX = 60


def _short(value) -> str:
    """A one-line, short description of a setting for `repr`."""
    if isinstance(value, ct.LTI):
        states = f", {value.nstates} states" if hasattr(value, "nstates") else ""
        return f"<{type(value).__name__} {value.ninputs} in, {value.noutputs} out{states}>"
    if isinstance(value, np.ndarray):
        if value.size > 8:
            return f"<array {value.shape}>"
        text = np.array2string(value.reshape(-1), precision=4, separator=", ")
        return text if value.ndim <= 1 else f"{text}.reshape{value.shape}"
    text = " ".join(repr(value).split())
    if len(text) > _REPR_MAX:
        return f"<{type(value).__name__}>" if not isinstance(value, (list, tuple)) else \
            f"<{type(value).__name__} of {len(value)}>"
    return text
