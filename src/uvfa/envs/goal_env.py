"""A goal-env view of every world: :class:`GoalEnvView`, gymnasium-robotics' ``GoalEnv`` convention over any
:class:`~uvfa.envs.world.World` (four-rooms, a gridworld file, LavaWorld, a ``gym`` world such as Minigrid's).

Observations are dicts ``observation`` / ``achieved_goal`` / ``desired_goal`` of feature vectors
(:meth:`World.features` and :meth:`World.goal_features`), and the reward and termination are recomputable from
an (achieved, desired) pair by the vectorised ``compute_reward`` / ``compute_terminated`` /
``compute_truncated``, so hindsight relabelling libraries (Stable-Baselines3's ``HerReplayBuffer``) run on our
worlds unchanged. Each goal has its own feature row (checked at construction), so equal features are equal goals.

:func:`goal_env` builds one from an ``env`` config (uvfa.core.config.EnvConfig); importing this module registers
the Gymnasium id ``uvfa/GoalView-v0`` (:data:`GOAL_VIEW_ID`), whose kwargs are the EnvConfig fields (``env_id``
for ``id``, which ``gym.make`` takes for itself) and the view's::

    gym.make("uvfa/GoalView-v0", name="four_rooms")
    gym.make("uvfa/GoalView-v0", name="gym", env_id="MiniGrid-FourRooms-v0", actions=[0, 1, 2], gamma=0.95,
             goal="coords")
"""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uvfa.envs.lavaworld import DOOR, LAVA, WALL
from uvfa.envs.tabular import goal_step
from uvfa.envs.world import FEATURE_KINDS, World, load_world

__all__ = ["GOAL_VIEW_ID", "GoalEnvView", "goal_env", "make_goal_view", "register_goal_view"]

#: The registered Gymnasium id of :func:`make_goal_view`.
GOAL_VIEW_ID = "uvfa/GoalView-v0"
#: Its episode length: ``gym.make`` wraps it in ``TimeLimit(100)``; ``gym.make(..., max_episode_steps=N)`` sets N.
GOAL_VIEW_EPISODE_STEPS = 100
#: reset's options
RESET_OPTIONS = ("goal", "state")
#: Minigrid's headings (0 right, 1 down, 2 left, 3 up) drawn by render
HEADINGS = ">v<^"


def _is_index(value: Any) -> bool:
    """An integer that is not a bool (Python counts ``True`` as 1)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


class GoalEnvView(gym.Env):
    """A world as a gymnasium-robotics ``GoalEnv``: goal-conditioned, with recomputable rewards for hindsight
    relabelling (HER). Any :class:`~uvfa.envs.world.World`: four-rooms, a gridworld file, a LavaWorld, a ``gym``
    world (Minigrid).

    ``GoalEnvView(world, observation="onehot", goal="onehot", max_episode_steps=100, render_mode=None,
    goals=None)``: ``observation`` and ``goal`` are feature kinds (``onehot``, ``coords``, ``observation``) of
    :meth:`World.features` and :meth:`World.goal_features`; ``goals`` the goal indices reset may command (default
    every goal): training goals, so that held-out goals are never an episode's desired goal (hindsight relabelling
    may still relabel with them, since it relabels with achieved goals).

    Goals: a goal g is a set of states, those with achieved(s) = g (``world.mdp.achieved``; a state itself where
    goals are states: four-rooms, LavaWorld; a cell whatever the heading or key in Minigrid). Goal indices are
    ``range(world.n_goals)``.

    Action Space: ``Discrete(A)``, the world's actions (``world.n_actions``; four-rooms and LavaWorld: 0 up,
    1 right, 2 down, 3 left; a gym world: the kept actions ``env.actions``, in order). Deterministic:
    s' = ``world.mdp.next_state[s, a]``.

    Observation Space: ``Dict(observation=Box(F), achieved_goal=Box(F_g), desired_goal=Box(F_g))``, float32:

    - ``observation``: ``world.features(observation, [s])``, the current state's features;
    - ``achieved_goal``: ``world.goal_features(goal, [achieved(s)])``, the goal the current state achieves;
    - ``desired_goal``: ``world.goal_features(goal, [g])``, the episode's goal.

    Each Box's bounds are the min and max of its feature table over all states (goals): onehot in [0, 1].
    ``observation`` needs ``world.observations`` when it is ``"observation"`` (a gym world's own flattened
    observation); ``goal="observation"`` needs goals that are states. A goal kind under which two goals have the
    same features is refused (ValueError naming it): goals are compared by their features.

    Reward: the pseudo-reward of sections 2 and 4 of the paper, R_g(s, a, s') = 1 iff achieved(s') = g and
    gamma_ext(s) != 0, else 0. An episode never steps from an externally terminal state (gamma_ext = 0: it has
    terminated), so the reward is a function of (achieved_goal, desired_goal) alone: :meth:`compute_reward`,
    1.0 where the two are equal.

    Termination: where the pseudo-discount gamma_g(s') is 0 (sections 2 and 4): on entering a state achieving g,
    or an externally terminal state (gamma_ext(s') = 0: LavaWorld's lava, Minigrid's goal square or lava).
    :meth:`compute_terminated` is achieved == desired, or'ed with ``info["terminal"]`` where given. Stepping a
    terminated episode raises RuntimeError (reset it).

    Truncation: when the episode's step count reaches ``max_episode_steps`` (None: never). ``gym.make`` of
    ``uvfa/GoalView-v0`` wraps the view in ``TimeLimit(100)`` instead (``max_episode_steps=`` of ``gym.make``
    sets it). :meth:`compute_truncated` is all False: truncation is a matter of time, not of goals.

    Info (reset and step): ``state`` (the state index), ``goal`` (the desired goal's index), ``achieved`` (the
    goal index achieved(s)), ``is_success`` (achieved == desired), ``terminal`` (gamma_ext(s) == 0, external
    termination).

    Starting State / reset options: ``reset(seed=None, options=None)``; ``options`` may fix ``goal`` (a goal
    index) and ``state`` (a state index, non-terminal and not achieving the goal). Otherwise the goal is drawn
    uniformly among the goals (that have a start; with ``state`` fixed: among those it does not achieve) and the
    start uniformly among the non-terminal states that do not achieve it, with ``self.np_random``. A bad option
    (bool, out of range, wrong type, unknown key) is a ValueError.

    Rendering: ``render_mode="ansi"``: a text map of the world's rooms (``w`` wall, ``L`` lava, ``D`` door,
    ``G`` the desired goal's cell, ``A`` the agent, or its heading ``> v < ^`` in a world with headings).
    """

    metadata = {"render_modes": ["ansi"]}

    def __init__(
        self,
        world: World,
        observation: str = "onehot",
        goal: str = "onehot",
        max_episode_steps: int | None = 100,
        render_mode: str | None = None,
        goals=None,
    ):
        if not isinstance(world, World):
            raise TypeError(f"GoalEnvView: world must be a uvfa.envs.world.World, got {type(world).__name__}")
        for what, kind in (("observation", observation), ("goal", goal)):
            if not isinstance(kind, str) or kind not in FEATURE_KINDS:
                raise ValueError(f"GoalEnvView: {what} must be one of {', '.join(FEATURE_KINDS)}, got {kind!r}")
        if observation == "observation" and world.observations is None:
            raise ValueError(
                "GoalEnvView: observation='observation' needs the world's observations, and this world has none "
                "(world.observations is None); use onehot or coords"
            )
        if goal == "observation" and not world.goals_are_states:
            raise ValueError(
                "GoalEnvView: goal='observation' needs goals that are states; this world's goals are sets of "
                "states (use onehot or coords)"
            )
        if goal == "observation" and world.observations is None:
            raise ValueError("GoalEnvView: goal='observation' needs the world's observations, and this world has none")
        if max_episode_steps is not None and not (_is_index(max_episode_steps) and max_episode_steps >= 1):
            raise ValueError(
                f"GoalEnvView: max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"GoalEnvView: render_mode must be None or 'ansi', got {render_mode!r}")

        self.world = world
        self.mdp = world.mdp
        self.observation_kind = observation
        self.goal_kind = goal
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.n_states = world.n_states
        self.n_goals = world.n_goals

        self._features = np.ascontiguousarray(world.features(observation), dtype=np.float32)  # (S, F)
        self._goal_features = np.ascontiguousarray(world.goal_features(goal), dtype=np.float32)  # (G, F_g)
        _check_distinct(self._goal_features, goal)
        self._achieved = np.asarray(self.mdp.goal_of(np.arange(self.n_states)), dtype=np.int64)  # (S,)
        self._terminal = np.asarray(self.mdp.gamma_ext) == 0  # (S,)
        nonterminal = ~self._terminal
        # goals with a start: some non-terminal state does not achieve them
        per_goal = np.bincount(self._achieved[nonterminal], minlength=self.n_goals)
        self._commanded = self._check_goals(goals)  # (K,) the goals reset draws from
        self._startable = np.intersect1d(np.flatnonzero(int(nonterminal.sum()) - per_goal > 0), self._commanded)
        if len(self._startable) == 0:
            raise ValueError(
                "GoalEnvView: no goal has a start (every non-terminal state achieves the one goal, or there is none)"
                if goals is None
                else "GoalEnvView: none of the goals given has a start (every non-terminal state achieves it)"
            )

        self.action_space = spaces.Discrete(world.n_actions)
        goal_box = _box(self._goal_features)
        self.observation_space = spaces.Dict(
            {"observation": _box(self._features), "achieved_goal": goal_box, "desired_goal": goal_box}
        )
        self._state = int(np.flatnonzero(nonterminal)[0])
        self._goal = int(self._startable[0])
        self._steps = 0
        self._done = True  # no episode until reset

    # ---- gymnasium API ------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        goal, state = self._check_options(options)
        if goal is None:
            goal = self._draw_goal(state)
        if state is None:
            starts = self._starts(goal)
            if len(starts) == 0:
                raise ValueError(f"options['goal']: goal {goal} has no start (every non-terminal state achieves it)")
            state = int(starts[self.np_random.integers(len(starts))])
        self._goal, self._state, self._steps, self._done = goal, state, 0, False
        return self._obs(), self._info()

    def step(self, action):
        if self._done:
            raise RuntimeError("GoalEnvView.step: the episode has terminated (or was never reset); call reset() first")
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action[()]
        if not (_is_index(action) and 0 <= action < self.action_space.n):
            raise ValueError(f"action must be an action index in [0, {self.action_space.n}), got {action!r}")
        self._state, reward, terminated = goal_step(self.mdp, self._state, self._goal, int(action))
        self._steps += 1
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        self._done = terminated
        return self._obs(), reward, terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "ansi":
            return None
        world = self.world
        chars = np.full(world.terrain.shape, " ", dtype="<U1")
        chars[world.terrain == WALL] = "w"
        chars[world.terrain == LAVA] = "L"
        chars[world.terrain == DOOR] = "D"
        gr, gh, gw = world.goal_cell(np.array([self._goal]))[0]
        chars[gr, gh, gw] = "G"
        r, h, w = world.cells[self._state]
        chars[r, h, w] = "A" if world.dirs is None else HEADINGS[int(world.dirs[self._state]) % 4]
        return "\n\n".join("\n".join("".join(row) for row in room) for room in chars) + "\n"

    def pair_observations(self, goals=None) -> dict[str, np.ndarray]:
        """The observation of every (goal, state) pair, goal-major (row k * S + s for goals[k]): what :meth:`reset`
        with ``options={"goal": goals[k], "state": s}`` would return, as (G * S, F) float32 arrays of each key, for
        scoring a goal-conditioned Q against Q* on every pair (supplement A). ``goals`` (G,): default every goal.
        Built from :meth:`state_observations` (tiled) and :meth:`goal_features` (repeated)."""
        goals = np.arange(self.n_goals) if goals is None else np.asarray(goals, dtype=np.int64)
        per_state = self.state_observations()
        return {
            **{key: np.tile(x, (len(goals), 1)) for key, x in per_state.items()},
            "desired_goal": np.repeat(self._goal_features[goals], self.n_states, axis=0),
        }

    def state_observations(self) -> dict[str, np.ndarray]:
        """The keys of the observation that depend on the state alone, for every state: ``observation`` (S, F) and
        ``achieved_goal`` (S, F_g), float32 (copies). ``desired_goal`` depends on the goal alone
        (:meth:`goal_features`), so a pair's observation is one row of each."""
        return {"observation": self._features.copy(), "achieved_goal": self._goal_features[self._achieved]}

    # ---- GoalEnv API (vectorised over a batch of (achieved, desired) pairs) -------------------------------

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """R_g for each (achieved_goal, desired_goal) pair: 1.0 where they are equal, else 0.0.

        Shapes (F_g,) (returns a float) or (..., F_g) (returns a float32 array of shape (...)). ``info`` (a dict,
        an array or list of dicts, or None) is not needed: an episode never steps from an externally terminal
        state, where R_g would be 0 (the gamma_ext(s) != 0 clause).
        """
        hit = self._hit(achieved_goal, desired_goal)
        return float(hit) if hit.ndim == 0 else hit.astype(np.float32)

    def compute_terminated(self, achieved_goal, desired_goal, info=None):
        """gamma_g(s') == 0 for each pair: achieved == desired, or'ed with ``info["terminal"]`` (external
        termination) where ``info`` gives it (a dict, a dict of arrays, an array or list of dicts, or None).
        Returns a bool (one pair) or a bool array of the batch shape."""
        hit = self._hit(achieved_goal, desired_goal)
        done = hit | self._info_flag(info, "terminal", hit.shape)
        return bool(done) if done.ndim == 0 else done

    def compute_truncated(self, achieved_goal, desired_goal, info=None):
        """All False (a bool, or a bool array of the batch shape): truncation is by time, whatever the goal."""
        hit = self._hit(achieved_goal, desired_goal)
        return False if hit.ndim == 0 else np.zeros(hit.shape, dtype=bool)

    # ---- helpers -----------------------------------------------------------------------------------------

    def goal_features(self, goals) -> np.ndarray:
        """(K, F_g) float32: the desired/achieved-goal features of goal indices ``goals`` (K,)."""
        return self._goal_features[np.asarray(goals, dtype=np.int64)].copy()

    def goal_of(self, states) -> np.ndarray:
        """(K,) int64: achieved(s), the goal index each of ``states`` achieves."""
        return self._achieved[np.asarray(states, dtype=np.int64)].copy()

    def _starts(self, goal: int) -> np.ndarray:
        return np.flatnonzero(~self._terminal & (self._achieved != goal))

    def _check_goals(self, goals) -> np.ndarray:
        """The commanded goals: (K,) sorted distinct goal indices, every goal when None."""
        if goals is None:
            return np.arange(self.n_goals)
        arr = np.asarray(goals)
        bad = arr.ndim != 1 or arr.size == 0 or not all(_is_index(g) and 0 <= g < self.n_goals for g in arr.tolist())
        if bad or np.issubdtype(arr.dtype, np.bool_):
            raise ValueError(f"GoalEnvView: goals must be a non-empty list of goal indices in [0, {self.n_goals})")
        if len(np.unique(arr)) != len(arr):
            raise ValueError("GoalEnvView: goals lists a goal twice")
        return np.sort(arr.astype(np.int64))

    def _draw_goal(self, state: int | None) -> int:
        if state is None:
            return int(self._startable[self.np_random.integers(len(self._startable))])
        goals = self._commanded[self._commanded != self._achieved[state]]
        if len(goals) == 0:
            raise ValueError(f"options['state']: state {state} achieves the only goal; there is no goal to draw")
        return int(goals[self.np_random.integers(len(goals))])

    def _check_options(self, options) -> tuple[int | None, int | None]:
        if options is None:
            return None, None
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict (keys {', '.join(RESET_OPTIONS)}), got {type(options).__name__}")
        unknown = sorted((str(k) for k in options if k not in RESET_OPTIONS))
        if unknown:
            raise ValueError(f"options[{unknown[0]!r}]: unknown option; allowed are {', '.join(RESET_OPTIONS)}")
        goal, state = options.get("goal"), options.get("state")
        if goal is not None:
            if not (_is_index(goal) and 0 <= goal < self.n_goals):
                raise ValueError(f"options['goal'] must be a goal index in [0, {self.n_goals}), got {goal!r}")
            goal = int(goal)
        if state is not None:
            if not (_is_index(state) and 0 <= state < self.n_states):
                raise ValueError(f"options['state'] must be a state index in [0, {self.n_states}), got {state!r}")
            state = int(state)
            if self._terminal[state]:
                raise ValueError(f"options['state']: state {state} is externally terminal (gamma_ext = 0)")
            if goal is not None and self._achieved[state] == goal:
                raise ValueError(f"options['state']: state {state} already achieves goal {goal}")
        return goal, state

    def _obs(self) -> dict:
        return {
            "observation": self._features[self._state].copy(),
            "achieved_goal": self._goal_features[self._achieved[self._state]].copy(),
            "desired_goal": self._goal_features[self._goal].copy(),
        }

    def _info(self) -> dict:
        achieved = int(self._achieved[self._state])
        return {
            "state": int(self._state),
            "goal": int(self._goal),
            "achieved": achieved,
            "is_success": achieved == self._goal,
            "terminal": bool(self._terminal[self._state]),
        }

    def _hit(self, achieved_goal, desired_goal) -> np.ndarray:
        a, d = np.asarray(achieved_goal), np.asarray(desired_goal)
        width = self._goal_features.shape[1]
        for what, x in (("achieved_goal", a), ("desired_goal", d)):
            if x.ndim == 0 or x.shape[-1] != width:
                raise ValueError(f"{what}: must have shape (F,) or (..., F) with F = {width}, got {x.shape}")
        try:
            return np.all(a == d, axis=-1)
        except ValueError:  # shapes that do not broadcast (numpy >= 2 raises, older ones warn)
            raise ValueError(f"achieved_goal {a.shape} and desired_goal {d.shape} do not broadcast") from None

    @staticmethod
    def _info_flag(info, key: str, shape: tuple[int, ...]) -> np.ndarray:
        """``info[key]`` as a bool array of ``shape`` (False where not given)."""
        if info is None:
            return np.zeros(shape, dtype=bool)
        if isinstance(info, Mapping):
            flag = np.asarray(info.get(key, False))
        else:
            infos = np.asarray(info, dtype=object)
            flat = [bool(i.get(key, False)) if isinstance(i, Mapping) else _bad_info(i) for i in infos.reshape(-1)]
            flag = np.array(flat, dtype=bool).reshape(infos.shape)
        try:
            return np.broadcast_to(flag.astype(bool), shape).copy()
        except ValueError:
            raise ValueError(f"info: its {key!r} flags have shape {flag.shape}, the goals' batch {shape}") from None


def _bad_info(value) -> bool:
    raise ValueError(f"info: must be a dict, a list or array of dicts, or None; got an element {value!r}")


def _box(table: np.ndarray) -> spaces.Box:
    """A float32 Box of a feature table's width, bounded by its min and max (over every row and column)."""
    low, high = (float(table.min()), float(table.max())) if table.size else (0.0, 1.0)
    return spaces.Box(np.float32(low), np.float32(high), shape=(table.shape[1],), dtype=np.float32)


def _check_distinct(table: np.ndarray, kind: str) -> None:
    """Refuse a goal feature kind under which two goals have the same features (naming the kind and a pair)."""
    _, first, inverse = np.unique(table, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(table):
        return
    inverse = inverse.reshape(-1)
    g = int(np.flatnonzero(first[inverse] != np.arange(len(table)))[0])
    raise ValueError(
        f"GoalEnvView: goal feature kind {kind!r} gives goals {int(first[inverse[g]])} and {g} the same features; "
        "goals are compared by their features, so they must be distinct (use another goal kind)"
    )


def goal_env(cfg, **kwargs) -> GoalEnvView:
    """``GoalEnvView(load_world(cfg), **kwargs)``: the view of the world the ``env`` config (EnvConfig) selects."""
    return GoalEnvView(load_world(cfg), **kwargs)


def make_goal_view(
    env_id: str | None = None,
    cfg=None,
    observation: str = "onehot",
    goal: str = "onehot",
    max_episode_steps: int | None = None,
    render_mode: str | None = None,
    **env: Any,
) -> GoalEnvView:
    """The entry point of ``uvfa/GoalView-v0``: the view (``observation``, ``goal``, ``max_episode_steps``,
    ``render_mode``: :class:`GoalEnvView`'s) of the world of an ``env`` config, given whole (``cfg``, an
    EnvConfig) or as its fields (``**env``: ``name``, ``layout_file``, ``gamma``, ``observations``, and for a gym
    world ``kwargs``, ``seed``, ``actions``, ``max_states``, ``state_key``). Two fields are renamed, as their
    names are taken: EnvConfig's ``id`` is ``env_id`` (``gym.make`` takes ``id`` itself) and EnvConfig's ``goal``
    (a gym world's achieved-goal function) is ``env_goal`` (``goal`` is the view's goal feature kind). An unknown
    field is a ConfigError naming the allowed ones.

    ``max_episode_steps`` defaults to None here: ``gym.make`` wraps the view in ``TimeLimit`` (100 steps, or
    ``gym.make(..., max_episode_steps=N)``), and takes that keyword for itself.
    """
    from uvfa.core.config import EnvConfig, from_mapping

    if "env_goal" in env:
        env["goal"] = env.pop("env_goal")
    if env_id is not None:
        env["id"] = env_id
    if cfg is None:
        cfg = from_mapping(EnvConfig, "env", env)
    elif env:
        raise ValueError(f"make_goal_view: give cfg or the env fields, not both (got cfg and {sorted(env)})")
    elif not isinstance(cfg, EnvConfig):
        raise ValueError(f"make_goal_view: cfg must be an EnvConfig, got {type(cfg).__name__}")
    return goal_env(
        cfg, observation=observation, goal=goal, max_episode_steps=max_episode_steps, render_mode=render_mode
    )


def register_goal_view() -> str:
    """Register ``uvfa/GoalView-v0`` with gymnasium (idempotent; importing this module does); returns the id."""
    if GOAL_VIEW_ID not in gym.registry:
        gym.register(
            id=GOAL_VIEW_ID,
            entry_point="uvfa.envs.goal_env:make_goal_view",
            max_episode_steps=GOAL_VIEW_EPISODE_STEPS,
        )
    return GOAL_VIEW_ID


register_goal_view()
