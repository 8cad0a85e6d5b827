"""Shared test helpers: tolerances by dtype, tree comparison, finite differences."""


import jax
import jax.numpy as jnp
import numpy as np

#: Tolerances set centrally (float64 analysis).
TOL = {
    "exact": 1e-12,  # closed-form identities
    "fd_rel": 1e-6,  # autodiff vs central finite differences (relative)
}


#: A state of the free-flying machine (no tyres) used by the energy and momentum tests.
FREE_FLIGHT_STATE = {
    "swingarm_angle": 0.1, "fork": 0.01, "twist": 0.002, "lean": 0.05, "steer": 0.1,
    "z": 1.0, "roll": 0.2, "pitch": -0.1, "u": 10.0, "v": 1.0, "w": 2.0, "yaw_rate": 0.5,
    "roll_rate": 1.0, "pitch_rate": -0.5, "lean_rate": 0.3, "swingarm_rate": 0.5,
    "rear_spin_rate": 30.0, "twist_rate": 0.1, "steer_rate": -1.0, "fork_rate": 0.1,
    "front_spin_rate": 35.0,
}  # fmt: skip


def tree_allclose(a, b, rtol=1e-12, atol=1e-12):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(
        np.allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=atol) for x, y in zip(la, lb)
    )


def central_difference(f, x, scale=None):
    """Central finite difference of scalar f at scalar x, eps = cbrt(machine eps) * scale."""
    x = float(x)
    scale = max(abs(x), 1.0) if scale is None else scale
    eps = np.finfo(np.float64).eps ** (1 / 3) * scale
    return (float(f(x + eps)) - float(f(x - eps))) / (2 * eps)


def rel_err(a, b):
    a, b = float(a), float(b)
    return abs(a - b) / max(abs(b), 1e-300)


def fd_grad_leaf(f, tree, get, set_, scale=None):
    """Central FD of scalar f(tree) w.r.t. the array ``get(tree)`` (elementwise)."""
    base = np.asarray(get(tree), dtype=np.float64)
    out = np.zeros_like(base)
    for idx in np.ndindex(base.shape):
        def g(v, idx=idx):
            arr = base.copy()
            arr[idx] = v
            return f(set_(tree, jnp.asarray(arr)))

        out[idx] = central_difference(g, base[idx], scale)
    return out


def strict_loads(text):
    """``json.loads`` that rejects NaN, Infinity and -Infinity (not JSON; strict parsers such
    as JavaScript's ``JSON.parse`` and jq refuse them)."""
    import json

    def bad(c):
        raise ValueError(f"non-standard JSON constant {c} in output")

    return json.loads(text, parse_constant=bad)


class BackendCompiles:
    """Context manager that records the backend compile times (s) of every program
    compiled inside it (JAX's monitoring events; persistent-cache loads are not compiles).
    ``big(t)``: how many took longer than ``t`` seconds (a real program, not an eager op)."""

    _active = []
    _registered = False

    def __enter__(self):
        if not BackendCompiles._registered:
            jax.monitoring.register_event_duration_secs_listener(BackendCompiles._on)
            BackendCompiles._registered = True
        self.times = []
        BackendCompiles._active.append(self)
        return self

    def __exit__(self, *exc):
        BackendCompiles._active.remove(self)
        return False

    @staticmethod
    def _on(event, duration, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            for c in BackendCompiles._active:
                c.times.append(duration)

    def big(self, seconds=1.0):
        return sum(t > seconds for t in self.times)
