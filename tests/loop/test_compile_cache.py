"""The compile cache trusts nothing shared: private folder, owner and mode checks, a SHA-256
beside each library checked before it is loaded, and stale build folders cleaned.

The planted libraries are real shared objects whose constructor writes a marker file when
loaded, so "refused" means the marker never appears.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from lct_opt.io import private
from lct_opt.io.errors import UntrustedFileError
from lct_opt.loop import compiled

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

PLANT = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void) {
  FILE *f = fopen("%s", "w");
  if (f) { fputs("ran", f); fclose(f); }
}
"""


def _functions() -> list[ca.Function]:
    x = ca.SX.sym("x", 2)
    return [ca.Function("lct_cache_probe", [x], [2.0 * x])]


def _key(tag: str) -> str:
    return f"cache-test|{tag}|{os.getpid()}"


def _so_path(cache: Path, key: str) -> Path:
    import hashlib

    digest = hashlib.sha256(
        f"{key}|casadi{compiled.CASADI_VERSION}|{compiled.CFLAGS}".encode()
    ).hexdigest()[:24]
    return cache / f"lct_{digest}.so"


def _plant(target: Path, marker: Path, tmp: Path) -> None:
    src = tmp / "planted.c"
    src.write_text(PLANT % marker)
    subprocess.run(["gcc", "-shared", "-fPIC", str(src), "-o", str(target)], check=True)


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    c = tmp_path / "cache"
    monkeypatch.setenv("LCT_OPT_CACHE", str(c))
    return c


def test_cache_folder_and_files_are_private_with_a_recorded_hash(cache):
    fns, ok = compiled.compile_functions(_key("fresh"), _functions, ["lct_cache_probe"])
    assert ok
    assert np.array_equal(fns["lct_cache_probe"](np.array([1.0, 2.0]))[0].ravel(), [2.0, 4.0])
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    so = _so_path(cache, _key("fresh"))
    assert stat.S_IMODE(so.stat().st_mode) in (0o600, 0o700)
    rec = private.hash_record(so)
    assert stat.S_IMODE(rec.stat().st_mode) == 0o600
    assert rec.read_text().strip() == private.sha256_of(so)


def test_planted_library_with_a_wrong_hash_is_refused(cache, tmp_path):
    key = _key("wrong-hash")
    compiled.compile_functions(key, _functions, ["lct_cache_probe"])  # a genuine entry
    so = _so_path(cache, key)
    marker = tmp_path / "ran.txt"
    _plant(so, marker, tmp_path)  # replaced behind the recorded hash
    os.chmod(so, 0o700)
    with pytest.raises(UntrustedFileError, match="SHA-256.*not the one recorded"):
        compiled.compile_functions(key, _functions, ["lct_cache_probe"])
    assert not marker.exists()


def test_planted_library_in_a_group_writable_cache_is_refused(cache, tmp_path):
    key = _key("group-writable")
    cache.mkdir(mode=0o700)
    so = _so_path(cache, key)
    marker = tmp_path / "ran.txt"
    _plant(so, marker, tmp_path)
    private.record_hash(so)  # even with a matching record
    os.chmod(cache, 0o775)
    with pytest.raises(UntrustedFileError, match="writable by group or others") as err:
        compiled.compile_functions(key, _functions, ["lct_cache_probe"])
    assert str(cache) in str(err.value) and "Fix:" in str(err.value)
    assert not marker.exists()


def test_group_writable_library_is_refused(cache, tmp_path):
    key = _key("file-mode")
    compiled.compile_functions(key, _functions, ["lct_cache_probe"])
    so = _so_path(cache, key)
    os.chmod(so, 0o777)
    with pytest.raises(UntrustedFileError, match="writable by you alone"):
        compiled.compile_functions(key, _functions, ["lct_cache_probe"])


def test_library_without_a_record_is_rebuilt_not_loaded(cache, tmp_path):
    key = _key("no-record")
    cache.mkdir(mode=0o700)
    so = _so_path(cache, key)
    marker = tmp_path / "ran.txt"
    _plant(so, marker, tmp_path)  # no .sha256 beside it: as an older version left it
    fns, ok = compiled.compile_functions(key, _functions, ["lct_cache_probe"])
    assert ok and not marker.exists()
    assert np.array_equal(fns["lct_cache_probe"](np.array([3.0, 4.0]))[0].ravel(), [6.0, 8.0])
    private.verify(so)


def test_symlinked_or_foreign_cache_folder_is_refused(tmp_path, monkeypatch):
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    link = tmp_path / "link"
    link.symlink_to(real)
    monkeypatch.setenv("LCT_OPT_CACHE", str(link))
    with pytest.raises(UntrustedFileError, match="not a plain folder"):
        compiled.compile_functions(_key("link"), _functions, ["lct_cache_probe"])
    monkeypatch.setattr(private, "_uid", lambda: os.getuid() + 1)  # as if another user's
    with pytest.raises(UntrustedFileError, match="not yours"):
        private.private_dir(real)


def test_stale_build_folders_are_cleaned(tmp_path):
    folder = tmp_path / "cache"
    folder.mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = folder / f"{private.BUILD_PREFIX}{dead.pid}-abc"  # its process is gone
    stale.mkdir()
    (stale / "lct_gen.c").write_text("/* half a build */")
    live = folder / f"{private.build_dir_name()}xyz"  # this process: still building
    live.mkdir()
    legacy = folder / "tmpq1w2e3"  # an older version's build folder, two hours old
    legacy.mkdir()
    (legacy / "lct_gen.c").write_text("")
    old = time.time() - 2 * private.STALE_AFTER_S
    os.utime(legacy, (old, old))
    removed = private.clean_stale_builds(folder)
    assert set(removed) == {stale, legacy}
    assert live.exists() and not stale.exists() and not legacy.exists()


def _src_key(tag: str) -> str:
    return f"cache-test-src|{tag}|{os.getpid()}"


PROBE_C = "double lct_probe(double x) { return 3.0 * x; }\n"


def _src_path(cache: Path, key: str) -> Path:
    import hashlib

    flags = (
        *compiled.CFLAGS,
        *compiled.VECTOR_CFLAGS,
        "-ffp-contract=off",
        *compiled.vector_isa_flags(),
    )
    digest = hashlib.sha256(f"{key}|{flags}".encode()).hexdigest()[:24]
    return cache / f"lct_src_{digest}.so"


def test_batched_kernel_library_is_private_hashed_and_a_planted_one_refused(cache, tmp_path):
    # The hand-written batched kernels go through the same trust checks as the simulator.
    key = _src_key("kernel")
    built = compiled.compile_source(key, lambda: PROBE_C)
    assert built is not None and built.so == _src_path(cache, key)
    assert stat.S_IMODE(built.so.stat().st_mode) in (0o600, 0o700)
    assert private.hash_record(built.so).read_text().strip() == private.sha256_of(built.so)
    marker = tmp_path / "ran.txt"
    _plant(built.so, marker, tmp_path)
    os.chmod(built.so, 0o700)
    with pytest.raises(UntrustedFileError, match="SHA-256.*not the one recorded"):
        compiled.compile_source(key, lambda: PROBE_C)
    assert not marker.exists()
