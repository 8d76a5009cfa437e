"""Check a params file whole: every top-level section known, every key of it known, every value valid.

  python stages/check_params.py --file params.yaml --sections root
  python ../stages/check_params.py --file params.yaml --sections pacman         (in pacman/)

(experiments/params.yaml has its own check, stages/check_experiment_params.py, so that no stage of the root
pipeline imports the experiments.) Why a stage: DVC reruns a stage only when a param it lists changes, so a section
no stage lists (a misspelt ``genrate:``) would pass ``dvc repro`` silently. This stage depends on the params file
itself (a file dep, not params), so any edit of the file reruns it, and it alone when no listed param changed: a
fault fails ``dvc repro`` with one ``error:`` line naming the section or key and the allowed ones. It writes
nothing.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import argparse
from typing import Mapping

from uvfa.pipeline.params import check_file

PROJECTS = ("root", "pacman")


def sections(project: str) -> Mapping[str, type]:
    """Section name -> config dataclass of ``project``'s params.yaml."""
    if project == "pacman":
        from uvfa.learn.pacman_config import SECTIONS
    else:
        from uvfa.core.config import SECTIONS
    return SECTIONS


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--file", required=True, help="the params file to check")
    p.add_argument("--sections", required=True, choices=PROJECTS, help="whose sections the file holds")
    args = p.parse_args()
    print(check_file(args.file, sections(args.sections)))


if __name__ == "__main__":
    _common.run(main)
