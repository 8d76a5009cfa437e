"""Check experiments/params.yaml whole: every section a sweep or single run of uvfa.experiments.registry, every key
of it known, every value valid (what stages/check_params.py does for the root and Ms Pacman params).

  python ../stages/check_experiment_params.py --file params.yaml      (in experiments/)

Its stage depends on the params file itself, as a file, and lists no params: every edit of the file reruns it.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import argparse

from uvfa.experiments.registry import SECTIONS
from uvfa.pipeline.params import check_file


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--file", required=True, help="the params file to check")
    args = p.parse_args()
    print(check_file(args.file, SECTIONS))


if __name__ == "__main__":
    _common.run(main)
