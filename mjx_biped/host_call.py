"""A NumPy function called from a jitted program as an XLA FFI target, so the program can be cached.

``jax.pure_callback`` bakes a pointer to its Python function into the compiled program, so JAX keeps
no such program in its persistent cache and every start compiles it again (impl=c's training step:
~20 s on 2 cores). An FFI target is named, not pointed to: the program holds the name, a process
registers a handler under it before running the program, and a cached program finds the handler by
name. The handler here is a ``ctypes`` function reading XLA's C call frame (``xla/ffi/api/c_api.h``:
the buffers' data, dtype and dims), so no extension has to be compiled.

The name must say everything the function does (what it steps, on which model): two processes with
the same config give the same name, and so the same program and cache entry (:func:`target`).

CPU only: on a GPU the program's buffers live on the device, where ``pure_callback`` copies them.
"""

from __future__ import annotations

import ctypes as C
from collections.abc import Callable, Sequence

import numpy as np

# c_api.h's enums: XLA_FFI_Extension_Metadata, XLA_FFI_ExecutionStage_EXECUTE, XLA_FFI_Error_Code_INTERNAL
_METADATA, _EXECUTE, _INTERNAL = 1, 3, 13
# the FFI version these structs follow: its first, whose call frame and buffers every later one keeps
_API_VERSION = (0, 1)
_DTYPES = {1: np.bool_, 2: np.int8, 4: np.int32, 5: np.int64, 6: np.uint8, 11: np.float32, 12: np.float64}


class _Extension(C.Structure):
    pass


_Extension._fields_ = [("struct_size", C.c_size_t), ("type", C.c_int), ("next", C.POINTER(_Extension))]


class _Version(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("major", C.c_int),
                ("minor", C.c_int)]  # fmt: skip


class _Metadata(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("api_version", _Version), ("traits", C.c_uint32),
                ("state_type_id", C.c_int64)]  # fmt: skip


class _MetadataExtension(C.Structure):
    _fields_ = [("base", _Extension), ("metadata", C.POINTER(_Metadata))]


class _Buffer(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("dtype", C.c_int),
                ("data", C.c_void_p), ("rank", C.c_int64), ("dims", C.POINTER(C.c_int64))]  # fmt: skip


class _List(C.Structure):  # XLA_FFI_Args and XLA_FFI_Rets
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("size", C.c_int64),
                ("types", C.POINTER(C.c_int)), ("items", C.POINTER(C.c_void_p))]  # fmt: skip


class _ErrorArgs(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("message", C.c_char_p),
                ("errc", C.c_int)]  # fmt: skip


_ERROR_CREATE = C.CFUNCTYPE(C.c_void_p, C.POINTER(_ErrorArgs))


class _Api(C.Structure):  # its first function only: the rest is not called here
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.c_void_p), ("api_version", _Version),
                ("internal_api", C.c_void_p), ("error_create", _ERROR_CREATE)]  # fmt: skip


class _CallFrame(C.Structure):
    _fields_ = [("struct_size", C.c_size_t), ("extension_start", C.POINTER(_Extension)), ("api", C.POINTER(_Api)),
                ("ctx", C.c_void_p), ("stage", C.c_int), ("args", _List), ("rets", _List)]  # fmt: skip


_HANDLER = C.CFUNCTYPE(C.c_void_p, C.POINTER(_CallFrame))
_registered: dict[str, _HANDLER] = {}  # name -> handler, kept alive as long as the process


def _array(address: int) -> np.ndarray:
    """A NumPy view of one XLA buffer (no copy)."""
    buf = C.cast(address, C.POINTER(_Buffer)).contents
    if buf.dtype not in _DTYPES:
        raise TypeError(f"an FFI buffer of XLA dtype {buf.dtype}, which this bridge does not read")
    dtype = np.dtype(_DTYPES[buf.dtype])
    shape = tuple(buf.dims[i] for i in range(buf.rank))
    size = int(np.prod(shape, dtype=np.int64))
    if size == 0:
        return np.empty(shape, dtype)
    raw = (C.c_char * (size * dtype.itemsize)).from_address(buf.data)
    return np.frombuffer(raw, dtype).reshape(shape)


def _answer_metadata(frame: _CallFrame) -> bool:
    """XLA asks a new handler which FFI version it speaks (a call whose first extension is the metadata)."""
    ext = frame.extension_start
    if not ext or ext.contents.type != _METADATA:
        return False
    meta = C.cast(ext, C.POINTER(_MetadataExtension)).contents.metadata.contents
    meta.api_version.major, meta.api_version.minor = _API_VERSION
    meta.traits = 0
    return True


def _handler(fn: Callable[[list, list], None]) -> _HANDLER:
    def handle(frame_ptr):
        frame = frame_ptr.contents
        if _answer_metadata(frame) or frame.stage != _EXECUTE:
            return None
        try:
            fn([_array(frame.args.items[i]) for i in range(frame.args.size)],
               [_array(frame.rets.items[i]) for i in range(frame.rets.size)])  # fmt: skip
            return None
        except Exception as e:  # noqa: BLE001 - XLA raises it in the caller, with its message
            args = _ErrorArgs(C.sizeof(_ErrorArgs), None, f"{type(e).__name__}: {e}".encode(), _INTERNAL)
            return frame.api.contents.error_create(C.byref(args))

    return _HANDLER(handle)


def target(name: str, fn: Callable[[list, list], None]) -> str:
    """Register ``fn(inputs, outputs)`` as the CPU FFI target ``name`` (once per process: a second call with the
    same name keeps the first ``fn``, the name being what the function does) and return the name. ``fn`` reads
    its inputs and writes every output in place, all NumPy views of XLA's buffers."""
    if name not in _registered:
        import jax

        handler = _handler(fn)
        jax.ffi.register_ffi_target(name, jax.ffi.pycapsule(handler), platform="cpu")
        _registered[name] = handler
    return name


def call(name: str, result_shapes: Sequence, *args, vmap_method: str = "broadcast_all"):
    """Call the target ``name`` on ``args`` (arrays), giving arrays of ``result_shapes``
    (``jax.ShapeDtypeStruct``); vmapped, the target sees the whole batch (``broadcast_all``)."""
    import jax

    return jax.ffi.ffi_call(name, tuple(result_shapes), vmap_method=vmap_method)(*args)
