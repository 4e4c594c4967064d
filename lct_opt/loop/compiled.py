"""Compiling CasADi Functions to shared objects with gcc, cached on disk.

Owns code generation, the compiler call, the on-disk cache and the interpreted fallback.
Must not know what the functions compute.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from lct_opt.io import private, progress
from lct_opt.io.errors import UntrustedFileError

CASADI_VERSION: str = ca.__version__  # type: ignore[attr-defined, unused-ignore]
"""The CasADi version (part of every cache key). Its type stubs, where it has them, omit it."""

CFLAGS = ("-O2", "-fno-math-errno", "-shared", "-fPIC", "-std=c99")
"""gcc flags. ``-fno-math-errno`` lets sqrt be one instruction (correctly rounded either
way, so no result changes); no flag that reassociates or contracts floating-point arithmetic
is used, so the compiled code computes what the CasADi expressions say, operation by
operation."""


class CompilerMissingWarning(UserWarning):
    """No C compiler was found; the interpreted CasADi Function is used instead."""


def cache_dir() -> Path:
    """Where compiled objects live: ``$LCT_OPT_CACHE`` or ``~/.cache/lct_opt``."""
    root = os.environ.get("LCT_OPT_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "lct_opt"


def find_compiler() -> str | None:
    """Path of the C compiler (``$CC`` or gcc), or None."""
    cc = os.environ.get("CC", "gcc")
    return shutil.which(cc)


def compile_functions(
    key: str, build: Callable[[], list[ca.Function]], names: list[str]
) -> tuple[dict[str, NativeFunction | Interpreted], bool]:
    """Return compiled versions of the Functions ``build()`` makes, cached under ``key``.

    Parameters
    ----------
    key : str
        Identity of the code (structure, sizes, source hash); the cache file name.
    build : callable
        Makes the symbolic Functions; called only when the cache misses or no compiler.
    names : list of str
        Names of the Functions to load back.

    Returns
    -------
    functions : dict
        Name to Function (external or interpreted).
    compiled : bool
        False when the interpreted fallback is used.
    """
    digest = hashlib.sha256(f"{key}|casadi{CASADI_VERSION}|{CFLAGS}".encode()).hexdigest()[:24]
    folder = private.private_dir(cache_dir())
    so = folder / f"lct_{digest}.so"
    if not _trusted(so, quiet=True):
        cc = find_compiler()
        if cc is None:
            warnings.warn(
                "no C compiler found (set CC or install gcc): using the interpreted CasADi "
                "simulator, which is about 10x slower",
                CompilerMissingWarning,
                stacklevel=3,
            )
            return {f.name(): Interpreted(f) for f in build()}, False
        with private.entry_lock(so):
            if not _trusted(so, quiet=False):
                private.hash_record(so).unlink(missing_ok=True)
                private.clean_stale_builds(folder)
                t0 = time.perf_counter()
                progress.note(
                    f"compiling the simulator with {Path(cc).name} (once per loop structure; "
                    "cached for later runs)"
                )
                _compile(build(), so, cc)
                progress.note(f"compiled in {time.perf_counter() - t0:.1f} s")
                private.record_hash(so)
    return {n: NativeFunction(so, n) for n in names}, True


def _trusted(so: Path, quiet: bool) -> bool:
    """Whether the cached library ``so`` may be loaded: present, private, and with the
    SHA-256 recorded when it was built. A library without a record (made by an older
    version) is rebuilt. ``quiet`` answers False instead of raising on a refusal (the
    caller looks again under the entry's lock, where a concurrent build has finished).

    Raises
    ------
    UntrustedFileError
        Unless ``quiet``: a library or record not private to this user, or a mismatch.
    """
    if not so.exists() or not private.has_hash_record(so):
        return False
    try:
        private.verify(so)
    except UntrustedFileError:
        if quiet:
            return False
        raise
    return True


class NativeFunction:
    """Zero-copy caller of a CasADi-generated C function in a shared object.

    Inputs are dense arrays (any layout; copied to column-major only when needed) and
    outputs are fresh NumPy arrays with the Function's shapes. Avoids CasADi's DM
    conversions, which cost more than the simulation itself for long horizons.

    Parameters
    ----------
    so : Path
        The shared object.
    name : str
        The function's name in it.
    """

    def __init__(self, so: Path, name: str) -> None:
        self._ext = ca.external(name, str(so))  # for shapes, and a reference implementation
        lib = ctypes.CDLL(str(so))
        self._lib = lib
        self._fn = getattr(lib, name)
        self._fn.restype = ctypes.c_int
        work = getattr(lib, f"{name}_work")
        sz = [ctypes.c_longlong() for _ in range(4)]
        if work(*[ctypes.byref(v) for v in sz]) != 0:
            raise RuntimeError(f"{name}_work failed")
        n_arg, n_res, n_iw, n_w = (max(int(v.value), 1) for v in sz)
        self._iw = np.zeros(n_iw, dtype=np.int64)
        self._w = np.zeros(n_w, dtype=np.float64)
        self._arg = (ctypes.c_void_p * n_arg)()
        self._res = (ctypes.c_void_p * n_res)()
        self.n_in = self._ext.n_in()
        self.n_out = self._ext.n_out()
        self._in_shapes = [self._ext.size_in(i) for i in range(self.n_in)]
        self._out_shapes = [self._ext.size_out(i) for i in range(self.n_out)]
        for i in range(self.n_in):
            if self._ext.nnz_in(i) != self._in_shapes[i][0] * self._in_shapes[i][1]:
                raise RuntimeError(f"{name}: input {i} is sparse; NativeFunction needs dense")

    def name(self) -> str:
        return self._ext.name()

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        if len(args) != self.n_in:
            raise TypeError(f"{self.name()} takes {self.n_in} inputs, got {len(args)}")
        keep = []
        for i, (a, shape) in enumerate(zip(args, self._in_shapes, strict=True)):
            arr = np.asarray(a, dtype=np.float64)
            if arr.size != shape[0] * shape[1]:
                raise ValueError(
                    f"{self.name()} input {i}: expected shape {shape}, got {arr.shape}"
                )
            arr = np.asfortranarray(arr.reshape(shape, order="F") if arr.ndim < 2 else arr)
            keep.append(arr)
            self._arg[i] = arr.ctypes.data
        outs = [np.empty(shape, order="F") for shape in self._out_shapes]
        for i, o in enumerate(outs):
            self._res[i] = o.ctypes.data
        rc = self._fn(
            self._arg,
            self._res,
            self._iw.ctypes.data_as(ctypes.c_void_p),
            self._w.ctypes.data_as(ctypes.c_void_p),
            0,
        )
        if rc != 0:
            raise RuntimeError(f"{self.name()} returned {rc}")
        return outs


def _compile(funcs: list[ca.Function], so: Path, cc: str) -> None:
    so.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=private.build_dir_name()) as tmp:
        cwd = Path(tmp)
        gen = ca.CodeGenerator("lct_gen.c", {"with_header": False})
        for f in funcs:
            gen.add(f)
        gen.generate(str(cwd) + os.sep)
        tmp_so = cwd / "out.so"
        proc = subprocess.run(
            [cc, *CFLAGS, "lct_gen.c", "-o", str(tmp_so), "-lm"],
            cwd=cwd,
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the simulator failed:\n{proc.stderr[-2000:]}")
        os.chmod(tmp_so, 0o700)
        os.replace(tmp_so, so)  # atomic: concurrent processes never see half a file


# ------------------------------------------------------- hand-written C (batched kernels)

VECTOR_CFLAGS = ("-O2", "-ftree-vectorize", "-fvect-cost-model=dynamic", "-fno-trapping-math")
"""Extra flags of the batched kernels (:func:`compile_source`): loop vectorisation, with the
cost model that takes a loop over 4 lanes, and if-conversion of the step's selects (which
``-fno-trapping-math`` allows; it changes no result). Still no contraction and no
reassociation (``-ffp-contract=off`` is added explicitly), so every lane computes, operation
by operation, what its C source says."""


def vector_isa_flags() -> tuple[str, ...]:
    """``("-mavx2",)`` when this CPU has AVX2 (4 doubles per vector), else nothing (SSE2).

    AVX2 does not imply FMA: no multiply-add is fused either way.
    """
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return ()
    flags = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    return ("-mavx2",) if " avx2" in flags else ()


@dataclass(frozen=True)
class CompiledSource:
    """A shared object compiled from C source by :func:`compile_source`.

    Attributes
    ----------
    so : Path
        The shared object.
    source : Path
        The C source it was built from (kept beside it, for reading and for the report's
        line numbers).
    vector_report : str
        gcc's ``-fopt-info-vec-optimized`` report of the build ("" if none was written).
    """

    so: Path
    source: Path
    vector_report: str


def compile_source(key: str, source: Callable[[], str]) -> CompiledSource | None:
    """Compile C source to a cached shared object with the vectorising flags.

    Parameters
    ----------
    key : str
        Identity of the source (what generates it, and its sizes); the cache file name.
    source : callable
        Makes the C text; called only when the cache misses.

    Returns
    -------
    CompiledSource or None
        None when no C compiler is found (the caller falls back to its reference path).

    Notes
    -----
    A compiler that refuses the vectorising flags (one that is not gcc) builds with
    :data:`CFLAGS` and ``-ffp-contract=off`` alone: the scalar fallback, the same numbers.
    """
    flags = (*CFLAGS, *VECTOR_CFLAGS, "-ffp-contract=off", *vector_isa_flags())
    digest = hashlib.sha256(f"{key}|{flags}".encode()).hexdigest()[:24]
    folder = private.private_dir(cache_dir())
    so = folder / f"lct_src_{digest}.so"
    src, report = so.with_suffix(".c"), so.with_suffix(".vec.txt")
    if not _trusted(so, quiet=True):
        cc = find_compiler()
        if cc is None:
            return None
        with private.entry_lock(so):
            if not _trusted(so, quiet=False):
                private.hash_record(so).unlink(missing_ok=True)
                private.clean_stale_builds(folder)
                t0 = time.perf_counter()
                progress.note(
                    f"compiling a batched kernel with {Path(cc).name} (once; cached for later runs)"
                )
                text = source()
                try:
                    _compile_text(text, so, src, report, cc, flags, vector_report=True)
                except RuntimeError:
                    _compile_text(text, so, src, report, cc, (*CFLAGS, "-ffp-contract=off"))
                progress.note(f"compiled in {time.perf_counter() - t0:.1f} s")
                private.record_hash(so)
    text = report.read_text() if report.exists() else ""
    return CompiledSource(so, src, text)


def _compile_text(
    text: str,
    so: Path,
    src: Path,
    report: Path,
    cc: str,
    flags: tuple[str, ...],
    vector_report: bool = False,
) -> None:
    so.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=private.build_dir_name()) as tmp:
        cwd = Path(tmp)
        (cwd / "lct_src.c").write_text(text)
        tmp_so, tmp_rep = cwd / "out.so", cwd / "vec.txt"
        info = [f"-fopt-info-vec-optimized={tmp_rep}"] if vector_report else []
        proc = subprocess.run(
            [cc, *flags, *info, "lct_src.c", "-o", str(tmp_so), "-lm"],
            cwd=cwd,
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"compiling a batched kernel failed:\n{proc.stderr[-2000:]}")
        os.chmod(tmp_so, 0o700)
        for f in (tmp_rep, cwd / "lct_src.c"):
            if f.exists():
                os.chmod(f, 0o600)
        if tmp_rep.exists():
            os.replace(tmp_rep, report)
        os.replace(cwd / "lct_src.c", src)
        os.replace(tmp_so, so)  # last: a present .so always has its source and report beside it


class Interpreted:
    """Calls an interpreted CasADi Function with NumPy in and out, like NativeFunction."""

    def __init__(self, f: ca.Function) -> None:
        self._f = f

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        return [np.array(o) for o in self._f(*args)]
