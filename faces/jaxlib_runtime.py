"""The jaxlib and JAX internals that :mod:`faces.oneshot` stands on, in one module: running a stored
XLA:CPU executable through jaxlib's own CPU client without importing jax (:func:`run_executable`), and
capturing what JAX passes to XLA while it compiles (:class:`CompileCapture`). These are private APIs
of jaxlib/JAX (``jaxlib.xla_client``'s runtime classes, one function of its extension ``jaxlib._jax``,
``jax._src``); every caller falls back to the traced path when they fail."""

from __future__ import annotations

import os


def run_executable(entry: dict, values, freq: float, mark) -> list:
    """Run the stored executable on ``(values, freq)`` with jaxlib's CPU client; its outputs as numpy
    arrays (copies). ``mark(stage)`` is told when the executable is loaded."""
    import numpy as np

    from faces.programs import preload_lapack

    preload_lapack()
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "1")  # what ``import jax`` sets: no INFO lines from XLA
    import importlib

    from jaxlib import lapack, xla_client

    # the one name of jaxlib's extension that xla_client does not re-export (the buffer's DLPack capsule)
    buffer_to_dlpack = importlib.import_module("jaxlib._jax").buffer_to_dlpack_managed_tensor

    client = xla_client.make_cpu_client(asynchronous=True)
    for name, value, api in lapack.registrations()["cpu"]:  # LAPACK's custom calls, as jax registers them
        xla_client.register_custom_call_target(name, value, "cpu", api)
    lapack._lapack.initialize()
    devices = client.local_devices()
    dev = devices[0]
    options = xla_client.CompileOptions.ParseFromString(entry["options"])
    exe = client.deserialize_executable(entry["executable"], xla_client.DeviceList(tuple(devices)), options)
    mark("fit: executable (jaxlib client, deserialise)")

    class Aval:  # what jaxlib reads of an abstract value
        def __init__(self, shape, dtype):
            self.shape, self.dtype, self.weak_type = tuple(shape), np.dtype(dtype), False

    class Sharding(xla_client.SingleDeviceSharding):  # the methods jax adds to its sharding, for one CPU device
        memory_kind = None
        is_fully_replicated = True
        is_fully_addressable = True
        num_devices = 1

        def _to_xla_hlo_sharding(self, ndim):
            return xla_client.HloSharding.replicate()

        @property
        def _internal_device_list(self):
            return xla_client.DeviceList((dev,))

    sharding = Sharding(dev)

    def put(a):
        a = np.ascontiguousarray(a)
        return xla_client.batched_device_put(Aval(a.shape, a.dtype), sharding, [a], [dev], True, False, enable_x64=True)

    args = [put(np.asarray(values, dtype=np.float64)), put(np.float64(freq))]
    results = exe.execute_sharded(args)
    handlers = [xla_client.array_result_handler(Aval(s, d), sharding, True, _skip_checks=True) for s, d in entry["outputs"]]
    arrays = results.consume_with_handlers(handlers)

    class DLPack:
        def __init__(self, capsule):
            self.capsule = capsule

        def __dlpack__(self, **kwargs):
            return self.capsule

        def __dlpack_device__(self):
            return (1, 0)  # kDLCPU

    outs = [np.array(np.from_dlpack(DLPack(buffer_to_dlpack(a)))) for a in arrays]
    for o, (s, d) in zip(outs, entry["outputs"], strict=True):
        if o.shape != tuple(s) or o.dtype != np.dtype(d):
            raise ValueError("an output of the stored executable has another shape or dtype")
    return outs


class CompileCapture:
    """Captures, while JAX compiles, the ``CompileOptions`` it passes to XLA
    (``jax._src.compiler.compile_or_get_cached``), which the CPU client needs to deserialise the
    executable as JAX's own cache does, and, for an executable that JAX loaded from its persistent
    cache, the bytes of that cache entry. Why: an XLA:CPU executable that was itself deserialised
    serialises to bytes that fail to load in another process ("Function ..._fusion not found",
    jax-ml/jax#28908); the cache entry's bytes are those of the compiled executable."""

    def __enter__(self):
        from jax._src import compilation_cache, compiler

        self.options, self.cached = [], {}
        self._compiler, self._orig = compiler, compiler.compile_or_get_cached
        self._cc, self._orig_get = compilation_cache, compilation_cache.get_executable_and_time

        def spy(backend, computation, devices, compile_options, *a, **k):
            out = self._orig(backend, computation, devices, compile_options, *a, **k)
            self.options.append((out, compile_options.SerializeAsString()))  # eager operations compile too
            return out

        def spy_get(cache_key, compile_options, backend, *a, **k):
            exe, t = self._orig_get(cache_key, compile_options, backend, *a, **k)
            if exe is not None:
                try:
                    raw = compilation_cache.decompress_executable(compilation_cache._get_cache(backend).get(cache_key))
                    self.cached[id(exe)] = (exe, compilation_cache.extract_executable_and_time(raw)[0])
                except Exception:  # not kept: this executable is not stored
                    self.cached[id(exe)] = (exe, None)
            return exe, t

        compiler.compile_or_get_cached = spy
        compilation_cache.get_executable_and_time = spy_get
        return self

    def __exit__(self, *exc):
        self._compiler.compile_or_get_cached = self._orig
        self._cc.get_executable_and_time = self._orig_get
        return False

    def serialized(self, xla) -> bytes | None:
        """The bytes of the executable ``xla``: its cache entry's when JAX loaded it, else its own."""
        if id(xla) in self.cached:
            exe, data = self.cached[id(xla)]
            return data if exe is xla else None
        return xla.serialize()
