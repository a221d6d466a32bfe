"""The protocol every streaming estimator and controller follows.

- The constructor stores settings (each keyword an attribute of that name),
  validates them and ends with `reset()`, which builds the state.
- `step(...)` advances one sample; it never mutates its arguments, and on bad
  input it raises `ValueError` before touching the state.
- `get_state()` / `set_state()` copy the state out and back; pickling and
  `copy.deepcopy` continue a run bit-identically.
- `get_params()` / `clone()` rebuild a fresh object with the same settings.
"""

from __future__ import annotations

import copy
import inspect

import control as ct
import numpy as np

__all__ = ["StreamingBase", "StepSignals"]


class StreamingBase:
    """Mixin implementing the parts of the protocol that are the same everywhere.

    Subclasses list their state attributes in ``_state_attrs`` and may hold
    child objects with their own `get_state` in ``_state_children``.
    """

    _state_attrs: tuple = ()
    _state_children: tuple = ()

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

    def get_state(self) -> dict:
        """A deep copy of the state (not the settings)."""
        state = {}
        for name in self._state_attrs:
            value = getattr(self, name)
            state[name] = value.copy() if isinstance(value, np.ndarray) else copy.deepcopy(value)
        for name in self._state_children:
            state[name] = getattr(self, name).get_state()
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state produced by `get_state` of an object with equal settings.

        The whole state (children included) is validated first
        (`retrocost._validation.validate_state`: keys, shapes, finiteness,
        counters, covariances); a rejected state leaves the object unchanged.
        """
        from .._validation import validate_state
        validate_state(self, state)
        for name in self._state_attrs:
            value = state[name]
            current = getattr(self, name)
            if isinstance(current, np.ndarray):
                if np.shape(value) != current.shape:
                    raise ValueError(f"{type(self).__name__}.set_state: `{name}` has shape "
                                     f"{np.shape(value)}; expected {current.shape}.")
                current[...] = value
            else:
                setattr(self, name, copy.deepcopy(value))
        for name in self._state_children:
            getattr(self, name).set_state(state[name])

    def __getstate__(self):
        # python-control state-space systems do not pickle (they hold two local
        # lambdas): keep them without those functions and rebuild them on loading,
        # so a setting keeps its type and content (get_params() is unchanged by
        # pickle or deepcopy)
        state = self.__dict__.copy()
        for key, value in state.items():
            if isinstance(value, ct.StateSpace):
                state[key] = _freeze(value)
        return state

    def __setstate__(self, state):
        for key, value in state.items():
            if isinstance(value, _FrozenStateSpace):
                state[key] = value.thaw()
        self.__dict__.update(state)

    def __repr__(self) -> str:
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
    ``_zbuf``, ``_ybuf``, ``_uabuf`` and the last output ``u``. Shapes are
    checked here; finiteness by `all_finite` (or a compiled kernel), before any
    state changes, with `_not_finite` building the error.
    """

    def _read_signals(self, z, y, u_applied):
        from .._validation import fail, read_into
        owner = type(self).__name__
        z = read_into(owner, "z", z, self._zbuf)
        if y is None:
            if self.ly != self.lz:
                raise fail(owner, "y", f"given each step (ly={self.ly} != lz={self.lz})", None)
            y = z
        else:
            y = read_into(owner, "y", y, self._ybuf)
        ua = self.u if u_applied is None else read_into(owner, "u_applied", u_applied,
                                                        self._uabuf)
        return z, y, ua

    def _not_finite(self, z, y, ua) -> ValueError:
        from .._validation import fail
        bad = next(n for n, v in (("z", z), ("y", y), ("u_applied", ua))
                   if not np.all(np.isfinite(v)))
        return fail(type(self).__name__, bad, "finite (no NaN or inf)",
                    {"z": z, "y": y, "u_applied": ua}[bad].copy())


class _FrozenStateSpace:
    """A picklable stand-in for a `control.StateSpace` (or subclass): its attributes
    without the two functions StateSpace.__init__ builds, which `thaw` rebuilds."""

    def __init__(self, cls, attrs: dict):
        self.cls, self.attrs = cls, attrs

    def thaw(self):
        sys = self.cls.__new__(self.cls)
        sys.__dict__.update({k: _thaw(v) for k, v in self.attrs.items()})
        # the same functions StateSpace.__init__ defines: x' = A x + B u, y = C x + D u
        sys.updfcn = lambda t, x, u, params: sys.A @ np.atleast_1d(x) + sys.B @ np.atleast_1d(u)
        sys.outfcn = lambda t, x, u, params: sys.C @ np.atleast_1d(x) + sys.D @ np.atleast_1d(u)
        return sys


def _freeze(value):
    """`value` with every StateSpace inside (lists, tuples, dicts, attributes) frozen."""
    if isinstance(value, ct.StateSpace):
        attrs = {k: _freeze(v) for k, v in vars(value).items() if k not in ("updfcn", "outfcn")}
        return _FrozenStateSpace(type(value), attrs)
    if isinstance(value, (list, tuple)):
        return type(value)(_freeze(v) for v in value)
    if isinstance(value, dict):
        return {k: _freeze(v) for k, v in value.items()}
    return value


def _thaw(value):
    if isinstance(value, _FrozenStateSpace):
        return value.thaw()
    if isinstance(value, (list, tuple)):
        return type(value)(_thaw(v) for v in value)
    if isinstance(value, dict):
        return {k: _thaw(v) for k, v in value.items()}
    return value


def _same(a, b) -> bool:
    try:
        return bool(np.all(a == b)) and np.shape(a) == np.shape(b)
    except Exception:  # noqa: BLE001 - any comparison failure means "different"
        return False


def _short(value) -> str:
    if isinstance(value, ct.LTI):
        states = f", {value.nstates} states" if hasattr(value, "nstates") else ""
        return f"<{type(value).__name__} {value.ninputs} in, {value.noutputs} out{states}>"
    if isinstance(value, np.ndarray):
        return (np.array2string(value, precision=4, separator=", ")
                if value.size <= 8 else f"<array {value.shape}>")
    return repr(value)
