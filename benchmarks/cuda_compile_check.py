#!/usr/bin/env python3
"""Compile every CUDA kernel (DEM and SPH) to PTX on a machine without a GPU (a
developer check).

The CUDA simulator tests (``tests/dem_cuda``, ``tests/sph_cuda``) run the kernels as
Python, so they cannot
tell whether numba-cuda still compiles them for a device. This script does, without a
GPU or a driver:

1. it runs the simulator's test scenes for three steps and records the Numba types of
   every kernel's arguments at its first launch;
2. it compiles each kernel with ``numba.cuda.compile_ptx`` for compute capability 9.0
   (H100) and prints its PTX size and whether the PTX still holds any call.

It needs NVIDIA's NVVM and NVRTC libraries, which pip installs from the
``nvidia-nvvm`` and ``nvidia-cuda-nvrtc`` wheels (CUDA 13), for example::

    pip install --no-deps --target /tmp/nvvm nvidia-nvvm nvidia-cuda-nvrtc
    LD_LIBRARY_PATH=/tmp/nvvm/nvidia/cu13/lib CUDA_HOME=/tmp/nvvm/nvidia/cu13 \\
        PYTHONPATH=/tmp/nvvm python benchmarks/cuda_compile_check.py

numba-cuda asks the current device for its compute capability when it compiles a
device function (an ``@njit`` function called from a kernel); without a GPU the script
answers 9.0 for it. Exit status 1 if any kernel fails to compile.
"""

import argparse
import importlib
import importlib.util
import os
import pickle
import re
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL_MODULES = ("soilbin.dem.kernels_cuda", "soilbin.sph.kernels_cuda",
                  "soilbin.cuda_reduction")
# scene runners of the simulator tests, and the scenes they run
SCENES = {
    ROOT / "tests" / "dem_cuda" / "scenes.py": ("rolling_a", "rolling_cdt", "hscm", "clumps",
                                                "settling", "mesh_tool"),
    ROOT / "tests" / "sph_cuda" / "scenes.py": ("blade_2d", "blade_3d"),
}


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(f"scenes_{path.parent.name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def record_argument_types(out: Path) -> None:
    """Under the simulator: run the scenes and pickle {kernel: argument types} to ``out``."""
    import numba

    seen = {}

    class Recorder:
        def __init__(self, name, kernel):
            self.name, self.kernel = name, kernel

        def __getitem__(self, launch):
            launched = self.kernel[launch]

            def call(*args):
                if self.name not in seen:
                    seen[self.name] = tuple(
                        numba.typeof(getattr(a, "_ary", a)) for a in args)
                return launched(*args)
            return call

    for module_name in KERNEL_MODULES:
        kernels = importlib.import_module(module_name)
        for name in dir(kernels):
            kernel = getattr(kernels, name)
            # kernels only: device functions compile as part of the kernels calling them
            if type(kernel).__name__ == "FakeCUDAKernel" and not kernel._device:
                setattr(kernels, name, Recorder(f"{module_name}:{name}", kernel))
    for runner, scenes in SCENES.items():
        runner = _load(runner)
        for scene in scenes:
            runner.run_scene(scene, 3, "cuda")
    out.write_bytes(pickle.dumps(seen))


def compile_all(types_file: Path) -> int:
    """Compile each recorded kernel to PTX; return the number that failed."""
    import numba.cuda.dispatcher
    from numba import cuda

    # no GPU: the compute capability a device would report
    numba.cuda.dispatcher.get_current_device = (
        lambda: types.SimpleNamespace(compute_capability=(9, 0)))
    seen = pickle.loads(types_file.read_bytes())
    failed = 0
    for name, signature in sorted(seen.items()):
        start = time.perf_counter()
        module_name, kernel_name = name.split(":")
        kernel = getattr(importlib.import_module(module_name), kernel_name)
        try:
            ptx, _ = cuda.compile_ptx(kernel.py_func, signature, cc=(9, 0))
        except Exception as error:  # report every kernel, then fail
            failed += 1
            print(f"FAIL {name}: {type(error).__name__}: {str(error)[:500]}")
            continue
        calls = len(re.findall(r"^\s*call", ptx, re.M))
        print(f"ok   {name:48s} {len(ptx):7d} chars of PTX, {calls} calls, "
              f"{time.perf_counter() - start:.1f} s")
    print(f"{len(seen) - failed} of {len(seen)} kernels compiled")
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    # internal: the first half, run by the script itself under the CUDA simulator
    parser.add_argument("--record", type=Path, metavar="TYPES_FILE", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.record is not None:
        record_argument_types(args.record)
        return 0
    with tempfile.TemporaryDirectory() as folder:
        types_file = Path(folder) / "types.pkl"
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
        subprocess.run([sys.executable, __file__, "--record", str(types_file)], env=env,
                       check=True)
        return 1 if compile_all(types_file) else 0


if __name__ == "__main__":
    sys.exit(main())
