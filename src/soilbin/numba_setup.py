"""Configure Numba the same way on every machine, before any kernel compiles.

* Threading layer: OpenMP (the system's libgomp) where it loads, else TBB from the PyPI
  ``tbb`` package, else Numba's default. On a shared VM, TBB's idle workers sleep
  between parallel regions, their virtual CPUs halt, and the hypervisor gives the cores
  away: two-thread runs of the settled 10k bed lost 17-37 % of their CPU time to steal
  (2026-12-21) and ran at 1.4e6-2.0e6 particle-steps/s, against 1-6 % and 2.5e6-2.8e6
  with OpenMP, whose workers spin a while before they sleep (as MPI ranks
  poll). GNU OpenMP is not fork-safe: a forked child must not run parallel kernels after
  the parent has (soilbin's worker pools spawn). pip puts ``libtbb.so.12`` in
  ``<prefix>/lib``, which the dynamic loader does not search, so it is loaded here by
  full path first. The workqueue layer was 25 % slower than TBB in the backend probe.
* Cache: ``NUMBA_CACHE_DIR`` defaults to a writable user folder so that
  ``cache=True`` kernels start warm on the next run; the kernels go into a sub-folder
  ``soilbin-<digest>`` named by a digest of their sources (:func:`kernel_source_digest`),
  and the folders of old sources are pruned (:func:`prune_stale_caches`).

* Error model: every kernel of :data:`KERNEL_PACKAGES` is compiled with
  ``error_model="numpy"``: a float division by zero gives inf or NaN, which the solvers'
  health checks report (a blow-up message naming the particle), instead of a
  ``ZeroDivisionError`` raised from inside a kernel; and no division carries a test of
  its divisor. Same bits otherwise; the force pass of the settled 10k settling bed ran
  1-2 % faster (2026-12-24).

Import this module (``import soilbin.numba_setup``) before importing ``numba``
anywhere in soilbin: every kernel module does so.
"""

import ctypes
import os
import sys
from pathlib import Path


def _load_tbb() -> bool:
    """Load libtbb from the interpreter prefix so Numba's TBB layer can find it."""
    for prefix in (sys.prefix, sys.base_prefix):
        for name in ("libtbb.so.12", "libtbb.12.dylib", "tbb12.dll"):
            candidate = Path(prefix) / "lib" / name
            if candidate.exists():
                try:
                    ctypes.CDLL(str(candidate), mode=ctypes.RTLD_GLOBAL)
                    return True
                except OSError:
                    return False
    return False


KERNEL_PACKAGES = ("dem", "sph")
"""Subpackages whose modules hold Numba kernels and the scalar functions they inline."""


def kernel_source_digest(root: Path | None = None) -> str:
    """A short SHA-256 of every source file of :data:`KERNEL_PACKAGES` and of this module.

    Numba checks a cached kernel only against its own file, not the files of the
    ``@njit`` functions it calls (a changed contact law in ``dem/contact`` would run
    stale from the cache of ``dem/kernels_cpu.py``). Keying the cache folder on all
    kernel sources recompiles after any change. ``root``: the package folder (default:
    this one's).
    """
    import hashlib

    root = Path(__file__).resolve().parent if root is None else Path(root)
    digest = hashlib.sha256((root / "numba_setup.py").read_bytes())
    for package in KERNEL_PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


CACHE_PREFIX = "soilbin-"
"""Kernel-cache folders are named ``soilbin-<digest>``; only such folders are pruned."""
STALE_CACHE_DAYS = 30
"""A kernel-cache folder of other sources is removed once unused this long [d] ..."""
KEPT_CACHES = 3
"""... unless it is one of this many most recently used ones [-]."""


def _is_cache_folder(path: Path) -> bool:
    digest = path.name[len(CACHE_PREFIX):]
    return (path.name.startswith(CACHE_PREFIX) and len(digest) == 16
            and all(c in "0123456789abcdef" for c in digest))


def prune_stale_caches(root: Path, *, now: float | None = None) -> list[Path]:
    """Remove the kernel-cache folders of old soilbin sources under ``root``.

    Every source change compiles into a new folder (~10 MB); without pruning they pile
    up. A ``soilbin-<digest>`` folder goes if it was last used (its modification time,
    which each import of its sources renews) more than :data:`STALE_CACHE_DAYS` days
    before ``now`` [s since the epoch] and is not among the :data:`KEPT_CACHES` most
    recently used. Nothing else under ``root`` is touched. Failures (a folder another
    process removed first, no permission) are ignored: a cache miss only costs a
    compilation. Returns the folders removed.
    """
    import shutil
    import time

    now = time.time() if now is None else now
    try:
        entries = list(root.iterdir())
    except OSError:
        return []
    folders = []
    for path in entries:
        try:
            if _is_cache_folder(path) and path.is_dir():
                folders.append((path.stat().st_mtime, path))
        except OSError:
            continue  # gone meanwhile
    folders.sort(reverse=True)
    removed = []
    for mtime, folder in folders[KEPT_CACHES:]:
        if now - mtime > STALE_CACHE_DAYS * 86400.0:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _use_cache_folder(root: Path, name: str) -> None:
    """Point Numba at ``root / name``; mark it used, or prune old ones if it is new."""
    folder = root / name
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    try:
        if folder.exists():
            os.utime(folder)  # "last used": what the pruning of other versions reads
        else:  # new sources: the time to drop the caches of old ones
            prune_stale_caches(root)
    except OSError:
        pass


# NUMBA_CACHE_DIR (default: a writable user folder) / one sub-folder per kernel source;
# a child process inherits the sub-folder already
_digest = kernel_source_digest()
_cache = Path(os.environ.get("NUMBA_CACHE_DIR") or Path.home() / ".cache" / "soilbin" / "numba")
if _cache.name != CACHE_PREFIX + _digest:
    _use_cache_folder(_cache, CACHE_PREFIX + _digest)

TBB_AVAILABLE = _load_tbb()

import numba  # noqa: E402


def _omp_available() -> bool:
    """Whether Numba's OpenMP threading layer loads (it links the system's libgomp)."""
    try:
        from numba.np.ufunc import omppool  # noqa: F401
    except ImportError:
        return False
    return True


OMP_AVAILABLE = _omp_available()

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = ("omp" if OMP_AVAILABLE
                                    else "tbb" if TBB_AVAILABLE else "default")


def check_thread_count(threads: int | None, *, name: str = "threads", hint: str = "") -> None:
    """Refuse a thread count outside 1..the cores Numba sees (None: all, accepted).

    ``name`` is the field or flag the user set (e.g. ``"--threads"``), ``hint`` an ending
    for the message (e.g. ``", or be left out for all of them"``).
    """
    most = numba.config.NUMBA_NUM_THREADS
    if threads is not None and not 1 <= threads <= most:
        from soilbin.errors import InputError

        sep = " " if name.startswith("-") else " = "
        raise InputError(f"{name}{sep}{threads}: must lie in 1..{most} (the number of cores "
                         f"Numba sees){hint}")


def set_thread_count(threads: int | None) -> int:
    """Set the number of Numba threads (None: all cores); return the number in use."""
    if threads is not None:
        check_thread_count(threads)
        numba.set_num_threads(threads)
    return numba.get_num_threads()
