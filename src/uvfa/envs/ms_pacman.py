"""Ms Pacman with pellet goals (section 5.2 of the paper, supplement C), on the ALE directly.

Facts used here were measured on ale-py 0.12.1 (``shared/paper/PACMAN.md``):

- RAM: Pacman x = ram[10], y = ram[16]; the sprite's top-left on screen is about
  (x - 12, y + 1), 8 x 10 pixels; lives from ``ALEInterface.lives()``.
- Pellets: maze 1 has 150 plain pellets (the goals) plus 4 power pills (not goals). Pellet
  row i (0..13) is drawn at screen y = 7 + 12 i, column j (0..17) at screen x =
  :data:`PELLET_COLUMN_X` [j], each a 4 x 2 blob in the walls' colour. The RAM bitmap
  ram[59..100] holds three bytes per pellet row (:func:`decode_pellets`).
- Ghosts: x = ram[6..9], y = ram[12..15]. Written to (0, 0) before every frame they stay off the
  maze and take no life (0 lives lost in 3,000 random steps, against 21 with ghosts active).
- Teleport: ``setRAM(10, x); setRAM(16, y)``; the screen shows Pacman there from the second
  frame on. The game accepts positions inside walls, so legal cells are found from the
  maze picture (:func:`legal_cells`).

Pellet order everywhere (bitmaps, :data:`PELLETS`, goal index g): row-major over the
pellet grid, row (screen y) first, then column (screen x).
"""

from __future__ import annotations

import functools

import ale_py
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from PIL import Image
from scipy import ndimage

from uvfa.envs import MS_PACMAN_ID

ENV_ID = MS_PACMAN_ID  # registered by importing uvfa.envs (register_all_envs)

#: Agent actions 0..3 and the ALE actions they press (supplement C: up, down, left, right only).
ACTIONS = (ale_py.Action.UP, ale_py.Action.RIGHT, ale_py.Action.LEFT, ale_py.Action.DOWN)
ACTION_NAMES = ("up", "right", "left", "down")

FRAME_SKIP = 4  # supplement C: action repeat 4
START_FRAME = 260  # supplement C: the first 260 start-up frames are skipped
OBS_SIZE = 84
STACK = 4
GAMMA_EXT = 0.95  # supplement C

SCREEN_H, SCREEN_W = 210, 160
RAM_X, RAM_Y = 10, 16
RAM_GHOST_X, RAM_GHOST_Y = 6, 12  # ram[6..9], ram[12..15]: the 4 ghosts' x and y
#: ``ghosts`` of :class:`MsPacmanEnv`: as in the game, or parked at RAM (0, 0), off the maze, before every frame
GHOSTS = ("active", "frozen")
RAM_PELLETS = 59  # ram[59 .. 100]: 3 bytes per pellet row

#: The walls' (and pellets') colour on the maze-1 screen, RGB.
WALL_RGB = (228, 111, 111)
#: Wall-coloured connected regions smaller than this are pellets (8 px) or power pills (28 px).
MIN_WALL_PIXELS = 64

PELLET_ROWS, PELLET_COLS = 14, 18
PELLET_COLUMN_X = np.array([8, 16, 24, 32, 40, 48, 56, 64, 72, 84, 92, 100, 108, 116, 124, 132, 140, 148])
PELLET_ROW_Y = 7 + 12 * np.arange(PELLET_ROWS)

#: Maze 1's 150 plain pellets on the 14 x 18 pellet grid ('P'), read off the frame-260 screen
#: (a 4 x 2 wall-coloured blob with no wall colour right above or below it). The four
#: power-pill slots (1, 0), (1, 17), (12, 0), (12, 17) are '.', as are slots walls cover.
MAZE1_PELLET_LAYOUT = (
    "PPPP.PPPPPPPP.PPPP",
    "...P.P......P.P...",
    "PPPPPPPPPPPPPPPPPP",
    ".P.P..P....P..P.P.",
    "PP.PPPPPPPPPPPP.PP",
    ".P....P....P....P.",
    ".PPPPPP....PPPPPP.",
    ".P....P....P....P.",
    "PP.PPPPPPPPPPPP.PP",
    ".P.P.P.P..P.P.P.P.",
    "PPPP.P.PPPP.P.PPPP",
    "P..P.PPP..PPP.P..P",
    "...P...P..P...P...",
    "PPPPPPPPPPPPPPPPPP",
)
POWER_PILL_SLOTS = ((1, 0), (1, 17), (12, 0), (12, 17))

# Where each pellet column's bit lives in the row's bytes (a, b, c) = ram[59 + 3 i + (0, 1, 2)].
_COL_BYTE = np.empty(PELLET_COLS, dtype=np.intp)
_COL_BIT = np.empty(PELLET_COLS, dtype=np.uint8)
for _byte, _pairs in (
    (0, ((6, 0), (4, 17))),
    (1, ((1, 4), (3, 3), (5, 2), (7, 1), (0, 12), (2, 11), (4, 10), (6, 9))),
    (2, ((0, 5), (2, 6), (4, 7), (6, 8), (1, 13), (3, 14), (5, 15), (7, 16))),
):
    for _bit, _col in _pairs:
        _COL_BYTE[_col], _COL_BIT[_col] = _byte, _bit

_LAYOUT = np.array([[ch == "P" for ch in row] for row in MAZE1_PELLET_LAYOUT])
assert not any(_LAYOUT[r, c] for r, c in POWER_PILL_SLOTS)
_PELLET_RC = np.argwhere(_LAYOUT)  # (150, 2) row, col; argwhere is row-major
N_PELLETS = len(_PELLET_RC)
assert N_PELLETS == 150

#: (150, 2) int: screen (x, y) of each pellet's 4 x 2 blob, its top-left pixel; row-major order.
PELLETS = np.stack([PELLET_COLUMN_X[_PELLET_RC[:, 1]], PELLET_ROW_Y[_PELLET_RC[:, 0]]], axis=1)
PELLETS.setflags(write=False)

#: The paper's 37 x 14 grid of Pacman positions (supplement C, value maps), in RAM units.
GRID_X = np.arange(14, 159, 4)
GRID_Y = 2 + 12 * np.arange(14)
#: Pacman's sprite box relative to RAM (x, y): screen columns x-12 .. x-4 (the sprite's left
#: edge is drawn at x-12 or x-11 depending on its animation) and rows y+1 .. y+10.
SPRITE_DX = (-12, -4)
SPRITE_DY = (1, 10)


def decode_pellets(ram: np.ndarray) -> np.ndarray:
    """(..., 128) uint8 RAM -> (..., 150) bool: which of the 150 pellets are still there.

    Pellet row i is bytes a, b, c = ram[59 + 3 i], ram[60 + 3 i], ram[61 + 3 i]; a bit 6 is
    column 0 and a bit 4 column 17; b bits 1, 3, 5, 7 columns 4, 3, 2, 1 and bits 0, 2, 4, 6
    columns 12, 11, 10, 9; c bits 0, 2, 4, 6 columns 5, 6, 7, 8 and bits 1, 3, 5, 7 columns
    13 .. 16 (PACMAN.md). Bits outside :data:`MAZE1_PELLET_LAYOUT` (corridors without a pellet,
    power-pill slots) are dropped; the rest are returned in row-major order.
    """
    ram = np.asarray(ram, dtype=np.uint8)
    if ram.shape[-1] != 128:
        raise ValueError(f"ram must have 128 bytes in its last axis, got shape {ram.shape}")
    rows = ram[..., RAM_PELLETS : RAM_PELLETS + 3 * PELLET_ROWS].reshape(*ram.shape[:-1], PELLET_ROWS, 3)
    grid = (rows[..., _COL_BYTE] >> _COL_BIT) & 1  # (..., 14, 18)
    return grid[..., _PELLET_RC[:, 0], _PELLET_RC[:, 1]].astype(bool)


def pellet_features() -> np.ndarray:
    """(150, 2) float64: each pellet goal's (x, y) normalised to [0, 1] (supplement C's goal input).

    Min-max over the 150 pellets: x' = (x - 8) / 140, y' = (y - 7) / 156, so the leftmost and
    topmost pellets sit at 0 and the rightmost and lowest at 1 (the paper says only "normalised
    to [0, 1]"; this choice spans the whole interval).
    """
    lo = PELLETS.min(axis=0)
    return (PELLETS - lo) / (PELLETS.max(axis=0) - lo)


def pellet_cell(pellets: np.ndarray) -> np.ndarray:
    """(G, 2) int (col, row) of each pellet on the 37 x 14 grid of :data:`GRID_X` / :data:`GRID_Y`: the grid position
    Pacman eats it from.

    A pellet blob at screen (px, py) lies under Pacman's sprite centre (RAM x - 8, y + 5.5):
    col = (px + 10 - 14) / 4, row = the pellet row (py = 7 + 12 row).
    """
    xy = PELLETS[np.asarray(pellets, dtype=np.int64)]
    return np.stack([(xy[:, 0] - 4) // 4, (xy[:, 1] - 7) // 12], axis=1)


def pseudo_rewards(
    bits_before: np.ndarray,
    bits_after: np.ndarray,
    gamma_ext: float = GAMMA_EXT,
    terminated: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pellet goals' pseudo-rewards and pseudo-discounts of transitions (supplement C).

    bits_before: (T, G) bool, pellets present in s_t; bits_after: (T, G) bool, in s_{t+1};
    terminated: (T,) bool, s_{t+1} is externally terminal (life lost or game over), or None.
    Returns r (T, G) float64 and gamma (T, G) float64, gamma = gamma_g(s_{t+1}):

    - r_g = 1 iff pellet g is present in s_t and absent in s_{t+1} (supplement C: "R = 1 if
      pellet i is present in s, absent in s', and gamma_ext(s) != 0"). gamma_ext(s_t) is never
      0 for a logged transition (no step is taken from a terminal state), so that clause holds
      always; eating a pellet on the step a life is lost still pays 1.
    - gamma_g = 0 when pellet g is absent in s_{t+1}, that is after the step that clears it and
      for a pellet gone already (supplement C: "gamma_g(s) = 0 once pellet i is gone").
    - gamma_g = 0 for every goal when s_{t+1} is externally terminal, gamma_ext(s_{t+1}) = 0
      (section 4: gamma_g(s) is gamma_ext(s) away from the goal).
    - else gamma_g = gamma_ext (supplement C: 0.95).

    The paper is silent on time limits: a truncated episode (``episode_length`` reached) is
    not terminal here, so gamma stays gamma_ext and learners bootstrap from s_{t+1}; pass
    ``terminated | truncated`` to cut there instead. A bit going from clear to set (not seen
    within an episode of maze 1) pays 0 and keeps gamma_ext.
    """
    before = np.asarray(bits_before, dtype=bool)
    after = np.asarray(bits_after, dtype=bool)
    if before.shape != after.shape or before.ndim != 2:
        raise ValueError(
            f"bits_before and bits_after must be equal (T, G) arrays, got {before.shape} and {after.shape}"
        )
    r = (before & ~after).astype(np.float64)
    alive = after
    if terminated is not None:
        term = np.asarray(terminated, dtype=bool)
        if term.shape != before.shape[:1]:
            raise ValueError(f"terminated must have shape ({before.shape[0]},), got {term.shape}")
        alive = alive & ~term[:, None]
    gamma = np.where(alive, float(gamma_ext), 0.0)
    return r, gamma


def _make_ale() -> ale_py.ALEInterface:
    ale = ale_py.ALEInterface()
    ale.setLoggerMode(ale_py.LoggerMode.Error)
    ale.setInt("random_seed", 0)  # unused without sticky actions; fixed so the start state is too
    ale.setFloat("repeat_action_probability", 0.0)
    ale.setInt("frame_skip", 1)
    ale.loadROM(ale_py.roms.get_rom_path("ms_pacman"))
    for _ in range(START_FRAME):
        ale.act(ale_py.Action.NOOP)
    return ale


@functools.lru_cache(maxsize=1)
def _legal_cells() -> np.ndarray:
    ale = _make_ale()
    colour = (ale.getScreenRGB() == np.array(WALL_RGB, dtype=np.uint8)).all(axis=-1)
    labels, n = ndimage.label(colour)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = sizes >= MIN_WALL_PIXELS
    keep[0] = False
    walls = keep[labels]
    cells = []
    for y in GRID_Y:
        for x in GRID_X:
            x0, x1 = x + SPRITE_DX[0], x + SPRITE_DX[1]
            y0, y1 = y + SPRITE_DY[0], y + SPRITE_DY[1]
            if x0 >= 0 and x1 < SCREEN_W and y1 < SCREEN_H and not walls[y0 : y1 + 1, x0 : x1 + 1].any():
                cells.append((x, y))
    out = np.array(cells, dtype=np.int64)
    out.setflags(write=False)
    return out


def legal_cells() -> np.ndarray:
    """(N, 2) int64: Pacman (x, y) positions, in RAM units, where a restart may put him (N = 262).

    Test: on the maze screen at frame 260, the sprite box (screen columns x-12 .. x-4, rows
    y+1 .. y+10) holds no wall pixel, over the paper's 37 x 14 grid x = 14, 18, ..., 158 and
    y = 2 + 12 row (supplement C: "walls are skipped"). Wall pixels are those of the walls'
    colour in connected regions of at least 64 pixels: pellets and power pills share the
    colour but are small blobs. Row-major order (y, then x). Computed once per process.
    """
    return _legal_cells()


@functools.lru_cache(maxsize=1)
def _cell_table() -> np.ndarray:
    cells = _legal_cells()
    coords = np.arange(256)
    dx2 = (coords[:, None] - cells[None, :, 0]) ** 2  # (256, N)
    dy2 = (coords[:, None] - cells[None, :, 1]) ** 2
    # one x at a time keeps the temporary at (256, N); ties go to the lower cell index
    table = np.stack([(dx2[x][None, :] + dy2).argmin(axis=1) for x in range(256)]).astype(np.int16)  # (x, y)
    table.setflags(write=False)
    return table


def cell_of(x, y) -> np.ndarray:
    """Index into :func:`legal_cells` of the nearest legal cell (Euclidean, RAM units) to (x, y); broadcasts."""
    return _cell_table()[np.asarray(x, dtype=np.intp), np.asarray(y, dtype=np.intp)].astype(np.int64)


def _check_cell(cell) -> tuple[int, int]:
    try:
        x, y = (int(v) for v in cell)
        ok = all(int(v) == v for v in cell)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (0 <= x < 256 and 0 <= y < 256):
        raise ValueError(f"options['cell'] must be an (x, y) pair of ints in [0, 256) (RAM units), got {cell!r}")
    return x, y


class MsPacmanEnv(gym.Env):
    """Ms Pacman (Atari 2600, ALE) as in section 5.2 and supplement C of the paper.

    Actions: ``Discrete(4)``: 0 up, 1 right, 2 left, 3 down (ALE UP, RIGHT, LEFT, DOWN). Each is
    repeated for 4 frames; no sticky actions (repeat_action_probability 0), so the emulator
    is deterministic and all randomness is in the restarts.

    Observation: ``Box(0, 255, (4, 84, 84), uint8)``, the last 4 preprocessed frames, oldest
    first. A frame: ALE grayscale screens (210 x 160) of the step's last 2 frames, their
    pixel-wise max (sprites flicker), resized to 84 x 84 by PIL's BOX filter (area average,
    integer arithmetic, deterministic). After a restart the stack holds 4 copies of the
    restart's frame.

    Reward: the game score gained over the step's 4 frames (pellet 10, power pill 50, ghosts,
    fruit).

    Goals (section 5.2): the 150 pellets, g = 0 .. 149 in :data:`PELLETS` order, each given to
    a goal network as its screen (x, y) in [0, 1] (:func:`pellet_features`). Goal g is
    achieved on the step its bit in ``info["pellets"]`` goes from set to clear (the step of
    its +10); :func:`pseudo_rewards` turns bitmaps into R_g and gamma_g. The env itself is
    not goal-conditioned: one rollout serves all 150 goals (Horde, Algorithm 1).

    Restarts (supplement C: "resets the game with Pacman at a random position"; the first 260
    frames skipped): ``reset`` restores the emulator state cloned once at frame 260 (all 150
    pellets there, 3 lives), writes Pacman's position into RAM (``options={"cell": (x, y)}``,
    RAM units, else a legal cell drawn uniformly by ``np_random`` from :func:`legal_cells`),
    then plays one NOOP step of 4 frames so the screen shows him there (its reward is
    dropped; a pellet under the new position may be eaten in it). Ghosts play as in the game.

    Ghosts (``ghosts``): ``active`` plays them as the game does (the paper's setting); ``frozen`` writes all four to
    RAM (0, 0), off the maze, before every frame, so no ghost takes a life or blocks a corridor: navigation without
    survival, to tell the two apart in an evaluation (not a setting of the paper).

    Termination: ``terminated`` when a life is lost or the game is over; ``truncated`` after
    ``episode_length`` steps. Stepping on after either continues the emulator as is.

    ``info``: ``x``, ``y`` (RAM units), ``cell`` (index of the nearest legal cell,
    :func:`cell_of`), ``pellets`` ((150,) bool from RAM, :func:`decode_pellets`; goal g is
    achieved when its bit goes from set to clear), ``lives``, ``step`` (steps since restart).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(self, episode_length: int = 1000, render_mode: str | None = None, ghosts: str = "active"):
        if not (
            isinstance(episode_length, (int, np.integer))
            and not isinstance(episode_length, bool)
            and episode_length >= 1
        ):
            raise ValueError(f"episode_length must be an int >= 1, got {episode_length!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if ghosts not in GHOSTS:
            raise ValueError(f"ghosts must be one of {', '.join(GHOSTS)}, got {ghosts!r}")
        self.ghosts = ghosts
        self.episode_length = int(episode_length)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0, 255, shape=(STACK, OBS_SIZE, OBS_SIZE), dtype=np.uint8)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.ale = _make_ale()
        self._start = self.ale.cloneState()
        self._cells = legal_cells()
        self._screens = np.zeros((2, SCREEN_H, SCREEN_W), dtype=np.uint8)
        self._ram = np.zeros(128, dtype=np.uint8)
        self._stack = np.zeros((STACK, OBS_SIZE, OBS_SIZE), dtype=np.uint8)
        self._lives = self.ale.lives()
        self._steps = 0

    @property
    def cells(self) -> np.ndarray:
        """(N, 2) int: :func:`legal_cells`."""
        return self._cells

    def _play(self, action) -> float:
        """Play one agent step (4 frames); preprocess its last 2 into the newest stack frame."""
        reward = 0
        for k in range(FRAME_SKIP):
            if self.ghosts == "frozen":
                for i in range(4):
                    self.ale.setRAM(RAM_GHOST_X + i, 0)
                    self.ale.setRAM(RAM_GHOST_Y + i, 0)
            reward += self.ale.act(action)
            if k >= FRAME_SKIP - 2:
                self.ale.getScreenGrayscale(self._screens[k - (FRAME_SKIP - 2)])
        screen = np.maximum(self._screens[0], self._screens[1])
        frame = np.asarray(Image.fromarray(screen).resize((OBS_SIZE, OBS_SIZE), Image.Resampling.BOX))
        self._stack[:-1] = self._stack[1:]
        self._stack[-1] = frame
        return float(reward)

    def _info(self) -> dict:
        self.ale.getRAM(self._ram)
        x, y = int(self._ram[RAM_X]), int(self._ram[RAM_Y])
        return {
            "x": x,
            "y": y,
            "cell": int(_cell_table()[x, y]),
            "pellets": decode_pellets(self._ram),
            "lives": int(self._lives),
            "step": self._steps,
        }

    def _teleport(self, x: int, y: int) -> None:
        self.ale.restoreState(self._start)
        self.ale.setRAM(RAM_X, x)
        self.ale.setRAM(RAM_Y, y)
        self._play(ale_py.Action.NOOP)
        self._stack[:-1] = self._stack[-1]
        self._lives = self.ale.lives()
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cell = (options or {}).get("cell")
        if cell is None:
            x, y = (int(v) for v in self._cells[self.np_random.integers(len(self._cells))])
        else:
            x, y = _check_cell(cell)
        self._teleport(x, y)
        return self._stack.copy(), self._info()

    def observe_at(self, cell) -> np.ndarray:
        """(4, 84, 84) uint8: the observation of a restart at ``cell`` = (x, y) (4 copies of its frame).

        The same as ``reset(options={"cell": cell})[0]`` (supplement C's value maps place
        Pacman by editing memory); the env is left in that state and ``np_random`` is untouched.
        """
        self._teleport(*_check_cell(cell))
        return self._stack.copy()

    def observe_cells(self, cells: np.ndarray | None = None) -> np.ndarray:
        """(N, 4, 84, 84) uint8: :meth:`observe_at` for each (x, y) row of ``cells`` (default: every legal cell)."""
        cells = self._cells if cells is None else np.asarray(cells)
        return (
            np.stack([self.observe_at(c) for c in cells])
            if len(cells)
            else np.zeros((0,) + self.observation_space.shape, np.uint8)
        )

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be in {{0, 1, 2, 3}}, got {action!r}")
        reward = self._play(ACTIONS[int(action)])
        self._steps += 1
        lives = self.ale.lives()
        terminated = bool(lives < self._lives or self.ale.game_over())
        self._lives = lives
        truncated = bool(not terminated and self._steps >= self.episode_length)
        return self._stack.copy(), reward, terminated, truncated, self._info()

    def render(self):
        """rgb_array: the ALE screen, (210, 160, 3) uint8."""
        if self.render_mode != "rgb_array":
            return None
        return self.ale.getScreenRGB()
