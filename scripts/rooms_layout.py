"""Write a rooms-and-doors gridworld layout: R x R square rooms of N x N free cells, 1-cell walls between them and
around them, one door (a free cell) in each inner wall segment, off-centre by alternating rows / columns so that
the doors do not line up.

The layouts under layouts/ came from it:

    python scripts/rooms_layout.py --rooms 4 --size 8 > layouts/rooms_32x32.txt     # 1,024 + 24 doors = 1,048 cells
    python scripts/rooms_layout.py --rooms 5 --size 20 > layouts/rooms_100x100.txt  # 10,000 + 40 doors = 10,040 cells
"""

from __future__ import annotations

import argparse
import sys


def rooms_layout(rooms: int, size: int) -> str:
    """The layout text ('w' wall, ' ' free), one line per row, (rooms * (size + 1) + 1) cells a side."""
    if rooms < 1 or size < 4:
        raise ValueError(f"need rooms >= 1 and size >= 4, got rooms={rooms}, size={size}")
    side = rooms * (size + 1) + 1
    grid = [["w"] * side for _ in range(side)]
    for i in range(rooms):
        for j in range(rooms):
            r0, c0 = 1 + i * (size + 1), 1 + j * (size + 1)
            for r in range(r0, r0 + size):
                grid[r][c0 : c0 + size] = [" "] * size
            offset = size // 2 - 1
            if j < rooms - 1:
                grid[r0 + offset + (i % 2) * 2][c0 + size] = " "  # the door east
            if i < rooms - 1:
                grid[r0 + size][c0 + offset + (j % 2) * 2] = " "  # the door south
    return "\n".join("".join(row) for row in grid) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, required=True, help="rooms per side")
    ap.add_argument("--size", type=int, required=True, help="free cells per room side")
    args = ap.parse_args()
    sys.stdout.write(rooms_layout(args.rooms, args.size))
    return 0


if __name__ == "__main__":
    sys.exit(main())
