"""What every stage script runs first and last: the kernel pins, before numpy, scipy or torch load; the run wrapper.

Every stage script imports this module first (tests/test_dvc_contract.py checks it), so that

* the CPU kernel pins (:data:`KERNEL_PINS`) and numba's cache settings are in the environment before numpy, scipy,
  torch or numba load: the artefacts then do not depend on which CPU of this kind runs the stage;
* under ``dvc repro`` (``DVC_STAGE`` set) an audit hook records every file the process opens, from before the
  first import on;
* :func:`run` turns a stage's error into one ``error:`` line and exit status 2, and under ``dvc repro`` checks,
  after the stage succeeded, that the params it read are exactly the ones its ``dvc.yaml`` entry lists and that
  every repository file it opened (modules it imported, inputs, outputs) is a declared dep or out
  (:func:`uvfa.pipeline.contract.check_contract`); a mismatch fails the stage, so DVC records no lock entry for it.

Params are read only through :mod:`uvfa.pipeline.params`, the env stage's tables through :mod:`uvfa.data.tables`;
the library gets typed configs.
"""

from __future__ import annotations

import os
import sys

#: Environment pins of the CPU kernel paths, set before numpy, scipy or torch load. Without them torch
#: (its own vectorised kernels, MKL's BLAS/LAPACK, oneDNN) and OpenBLAS (numpy, scipy) pick AVX-512
#: code where the CPU has it and AVX2 code where not, and results differ in the last bits, which
#: training amplifies. AVX2 is on every x86-64 CPU of the machines this project runs on.
KERNEL_PINS: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's vectorised ATen kernels
    # MKL's conditional numerical reproducibility (CNR): its COMPATIBLE branch gives the same bits on Intel and
    # AMD CPUs alike. "AVX2" holds only on Intel: on AMD, MKL ignores it and runs CNR:AUTO (MKL_VERBOSE=1 shows the
    # branch), so torch's SGEMMs round otherwise there and bootstrapping drifts (0.448 vs 0.551 after 10^4 updates)
    "MKL_CBWR": "COMPATIBLE",
    "ONEDNN_MAX_CPU_ISA": "AVX2",  # oneDNN (torch.backends.mkldnn)
    "DNNL_MAX_CPU_ISA": "AVX2",  # the same, by its older name
    "OPENBLAS_CORETYPE": "Haswell",  # the AVX2 kernels of the OpenBLAS that numpy and scipy ship
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy's AVX-512 ufunc loops
    # one thread everywhere: reductions split over threads sum in another order (MKL CNR needs it too)
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
os.environ.update(KERNEL_PINS)
# numba's on-disk cache of compiled kernels (uvfa.learn.horde, cache=True) outside the repository: a stage writes
# only its outs (check_contract), and a compiled kernel is a cache of this machine, not an artefact
os.environ.setdefault(
    "NUMBA_CACHE_DIR", os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "uvfa", "numba")
)
# ... filed by module name, not by checkout path, so a clone or temp copy of the project reuses them
# (uvfa.core.jit_cache; numba's own locators after it for other code)
os.environ.setdefault(
    "NUMBA_CACHE_LOCATOR_CLASSES",
    "uvfa.core.jit_cache.PackageCacheLocator,UserProvidedCacheLocator,InTreeCacheLocator,UserWideCacheLocator",
)

_AUDITED: list[tuple[str, bool]] = []  # (path, written) of every file opened, when under dvc repro


def _audit(event: str, args: tuple) -> None:
    if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        mode = args[1] if len(args) > 1 else "r"
        flags = args[2] if len(args) > 2 else 0
        written = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
            isinstance(flags, int) and bool(flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT))
        )
        _AUDITED.append((os.fsdecode(args[0]), written))


if os.environ.get("DVC_STAGE"):
    sys.addaudithook(_audit)

import argparse  # noqa: E402  (after the pins, on purpose)
import json  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable  # noqa: E402

from uvfa.core.errors import ConfigError, UvfaError  # noqa: E402
from uvfa.pipeline.contract import check_contract  # noqa: E402
from uvfa.pipeline.params import ParamsProbed, params_read  # noqa: E402


def parser(description: str, params: str = "params.yaml") -> argparse.ArgumentParser:
    """A stage's argument parser with ``--params`` (default ``params``); paths come from dvc.yaml's cmd."""
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--params", default=params, help=f"params file (default: {params})")
    return p


def run(main: Callable[[], None]) -> None:
    """Run a stage's main; a UvfaError becomes one line on stderr and exit status 2.

    BLAS runs on one thread: LAPACK's results (the SVD, linear solves) differ in the last bits with
    the thread count, and the artefacts must not depend on the machine. Under ``dvc repro`` the stage
    then checks its own contract (:func:`uvfa.pipeline.contract.check_contract`).
    """
    from threadpoolctl import threadpool_limits

    try:
        with threadpool_limits(limits=1):
            try:
                main()
            except ParamsProbed:
                Path(os.environ["UVFA_PARAMS_PROBE"]).write_text(json.dumps(params_read()))
                return
        if os.environ.get("UVFA_PARAMS_PROBE"):
            raise ConfigError("the stage never called params_done() (uvfa.pipeline.params) after reading its params")
        if os.environ.get("DVC_STAGE"):
            check_contract(os.environ["DVC_STAGE"], _AUDITED)
    except UvfaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except MemoryError:
        print("error: out of memory; lower the step or update counts in params.yaml", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
