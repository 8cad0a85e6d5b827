"""Batches split over every device, and every host, with JAX's own machinery (docs/scale.md).

A batched program (a speed x roll grid over its roll lines, a batch of parameter sets, the
kc x omega landscape) is written once as a per-member ``core``. On several devices the
batch (D * L, ...) is viewed as (D, L, ...), ``core`` is vmapped over the device axis inside
one ``jit`` and ``with_sharding_constraint`` puts that axis on a 1-D
:class:`jax.sharding.Mesh` of the devices (axis :data:`AXIS`, ``NamedSharding``): XLA's
SPMD partitioner runs each device's L members on that device, so the numbers per point
are those of one device (to rounding; eigenvalues may come back in another order).
(``jax.shard_map`` of ``core`` is the natural form but fails in the trim's lineax solve,
patrick-kidger/lineax#185; docs/scale.md.) The batch is padded to a multiple of the device
count by repeating its last member (the padding is computed and dropped), and results
come back in the caller's order.

Several hosts: call :func:`jax.distributed.initialize` in every process first (the same
script, the same arguments, on every host); ``jax.devices()`` then lists every host's
devices, the mesh spans them, every process builds the same inputs (the same seed), each
computes its devices' slice and the results are gathered to every process
(``multihost_utils.process_allgather``). See docs/scale.md.

One device (the default on a CPU machine): no mesh is built and the program runs as the
exported, cacheable single-device program (``motovg_jax._programs``) that every caller
used before; :func:`run_batched` is the one entry point in both cases.
"""

import contextlib
import contextvars
import os

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "batch"
_SERIAL = contextvars.ContextVar("motovg_serial_members", default=False)


def local_batch(n, batch):
    """The ``lax.map`` batch size a core uses over its ``n`` local members: ``min(batch,
    n)``, or 1 while a partitioned program with more CPU devices in this process than
    cores it may use is traced: the batched LAPACK kernels of several device threads
    can wait on the thread pool they share (docs/reference/jax_numerics.md; the case is
    described in docs/scale.md)."""
    return 1 if _SERIAL.get() else min(batch, n)


@contextlib.contextmanager
def _serial_members(on):
    token = _SERIAL.set(bool(on))
    try:
        yield
    finally:
        _SERIAL.reset(token)


def batch_devices(devices=None):
    """The devices a batch is split over: ``devices`` (a non-empty sequence of
    ``jax.Device``), else ``jax.devices()`` (every device of every host once
    ``jax.distributed`` is initialised)."""
    devs = list(jax.devices() if devices is None else devices)
    if not devs or not all(isinstance(d, jax.Device) for d in devs):
        raise ValueError(f"`devices` must be a non-empty sequence of jax.Device (e.g. "
                         f"jax.devices()[:2]), got {devices!r}")
    if len({d.id for d in devs}) != len(devs):
        raise ValueError(f"`devices` lists a device twice: {devs!r}")
    return devs


def mesh_for(devices):
    """The 1-D mesh (axis :data:`AXIS`) over ``devices``."""
    return Mesh(np.asarray(devices, dtype=object), (AXIS,))


def pad_batch(tree, n_devices):
    """Pad every array leaf's leading axis to a multiple of ``n_devices`` by repeating its
    last member. Returns ``(padded tree, original length)``."""
    leaves = jax.tree.leaves(eqx.filter(tree, eqx.is_array))
    n = leaves[0].shape[0]
    pad = (-n) % n_devices
    if pad == 0:
        return tree, n

    def one(a):
        if not eqx.is_array(a):
            return a
        a = np.asarray(a)
        return np.concatenate([a, np.repeat(a[-1:], pad, axis=0)])

    return jax.tree.map(one, tree), n


def _place(tree, sharding):
    """Array leaves as global arrays with ``sharding`` (every process passes the same
    host values; arrays already laid out so are passed on)."""

    def one(a):
        if not eqx.is_array(a):
            return a
        if isinstance(a, jax.Array) and (a.sharding == sharding
                                         or not a.is_fully_addressable):
            return a  # already global (e.g. a carried continuation state)
        h = np.asarray(a)
        return jax.make_array_from_callback(h.shape, sharding, lambda idx: h[idx])

    return jax.tree.map(one, tree)


def to_host(tree):
    """NumPy copies of every array leaf; arrays spread over several processes are gathered
    to every process first."""

    def one(a):
        if isinstance(a, jax.Array) and not a.is_fully_addressable:
            from jax.experimental import multihost_utils

            return np.asarray(multihost_utils.process_allgather(a, tiled=True))
        return np.asarray(a)

    return jax.tree.map(one, tree)


@eqx.filter_jit
def _sharded_call(core, mesh, batched, replicated):
    """``core`` vmapped over a leading device axis, partitioned by XLA's SPMD partitioner
    (GSPMD) along the mesh: the batch (D * local, ...) is viewed as (D, local, ...) with the
    device axis sharded, so each device runs ``core`` on its ``local`` members."""
    n_dev = mesh.devices.size
    spec = NamedSharding(mesh, PartitionSpec(AXIS))
    b_arr, b_static = eqx.partition(batched, eqx.is_array)
    r_arr, r_static = eqx.partition(replicated, eqx.is_array)

    def split(a):
        a = a.reshape((n_dev, a.shape[0] // n_dev) + a.shape[1:])
        return jax.lax.with_sharding_constraint(a, spec)

    def join(a):
        return jax.lax.with_sharding_constraint(a.reshape((-1,) + a.shape[2:]), spec)

    def local(b):
        return core(eqx.combine(b, b_static), eqx.combine(r_arr, r_static))

    out = jax.vmap(local)(jax.tree.map(split, b_arr))
    return jax.tree.map(join, out)


def _cores():
    """Cores this process may run on (its CPU affinity where the OS reports one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _local_count(devices):
    """How many of ``devices`` belong to this process (they share its cores)."""
    me = jax.process_index()
    return sum(d.process_index == me for d in devices)


def run_batched(core, program, batched, replicated, devices):
    """``core(batched, replicated)`` with the leading axis of every array leaf of
    ``batched`` (already padded to a multiple of ``len(devices)``, :func:`pad_batch`)
    split over ``devices``; every output leaf must carry that axis first.

    One device (the default device): ``program(batched, replicated)`` (the exported
    single-device program of ``core``). Several: :func:`_sharded_call`, the partitioned
    vmap of ``core`` over :func:`mesh_for` ``(devices)``, inputs placed as global arrays,
    outputs left on the devices (:func:`to_host`)."""
    if len(devices) == 1 and devices[0] == jax.devices()[0]:
        return program(batched, replicated)
    mesh = mesh_for(devices)
    spec = NamedSharding(mesh, PartitionSpec(AXIS))
    rep = NamedSharding(mesh, PartitionSpec())
    serial = devices[0].platform == "cpu" and _local_count(devices) > _cores()
    with _serial_members(serial):  # read while tracing; the mesh is part of the cache key
        if len({d.process_index for d in devices}) > 1:
            return _aligned_call(core, mesh, _place(batched, spec), _place(replicated, rep))
        return _sharded_call(core, mesh, _place(batched, spec), _place(replicated, rep))


#: compiled multi-process programs of this process, by :func:`_aligned_key`
_ALIGNED = {}
_BARRIERS = [0]
#: how long a process waits at the barrier for the others to finish compiling (ms)
BARRIER_TIMEOUT_MS = 3_600_000


def _aligned_key(core, mesh, b_arr, r_arr, b_static, r_static):
    leaves, treedef = jax.tree.flatten((b_arr, r_arr))
    try:
        statics = jax.tree.flatten((b_static, r_static))
        key = (core, mesh, treedef, tuple((x.shape, str(x.dtype)) for x in leaves),
               statics[1], tuple(statics[0]))
        hash(key)
    except TypeError:  # a static value that cannot be hashed: compiled every call
        return None
    return key


def _aligned_call(core, mesh, batched, replicated):
    """:func:`_sharded_call` over devices of several processes, compiled first and then
    run only when every process has compiled it (a barrier of the ``jax.distributed``
    coordination service). Without it a process whose executable came from the persistent
    cache starts the program's collectives while another process is still compiling (only
    process 0 writes the cache, so the others miss it), and the CPU collectives' context
    set-up gives up after 30 s ("Gloo context initialization failed: DEADLINE_EXCEEDED";
    docs/scale.md, "Two processes and the persistent cache")."""
    from jax._src import distributed

    b_arr, b_static = eqx.partition(batched, eqx.is_array)
    r_arr, r_static = eqx.partition(replicated, eqx.is_array)
    key = _aligned_key(core, mesh, b_arr, r_arr, b_static, r_static)
    compiled = _ALIGNED.get(key) if key is not None else None
    if compiled is None:
        def program(b, r):
            return _sharded_call(core, mesh, eqx.combine(b, b_static),
                                 eqx.combine(r, r_static))

        compiled = jax.jit(program).lower(b_arr, r_arr).compile()
        client = distributed.global_state.client
        if client is not None:
            _BARRIERS[0] += 1  # every process compiles the same programs in one order
            client.wait_at_barrier(f"motovg_compiled_{_BARRIERS[0]}", BARRIER_TIMEOUT_MS)
        if key is not None:
            _ALIGNED[key] = compiled
    return compiled(b_arr, r_arr)
