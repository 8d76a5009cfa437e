"""Direct bootstrapping of a Q-form UVFA from a transition history (section 5.3, Equation 1).

Equation 1 is a Q-learning update applied at a random transition (s_t, a_t, s_{t+1}) and a
random goal g:

    Q(s_t, a_t, g) <- alpha (r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g)) + (1 - alpha) Q(s_t, a_t, g)

with r_g = R_g(s_t, a_t, s_{t+1}) and the goal's pseudo-discount of the state entered
(section 4, :mod:`uvfa.core.goals`):

    R_g(s, a, s') = 1 iff s' = g and gamma_ext(s) != 0;   gamma_g(s') = 0 at s' = g, else gamma_ext(s').

With function approximation the tabular step of size alpha becomes a semi-gradient step: an
Adam update on the squared TD error (Q(s_t, a_t, g) - y)^2, the target y held fixed (no gradient
flows through it). y is computed with the current model, or, with ``target_update_every = k > 0``,
with a frozen copy of the model whose weights are refreshed every k updates. The target, the loss,
the target network and the divergence guard are uvfa.learn.td's, shared with the Hordes.

Held-out pairs (Figure 11): a (S, G) bool mask of (s, g) pairs that are never updated. A drawn
pair (s_t, g) that is held out is *dropped* from the minibatch: its weight in the loss is 0, so it
gives no gradient (the loss is the mean over the kept pairs; a minibatch with no kept pair makes
no optimiser step at all, so Adam's moments do not move the model either). Held-out pairs may
still appear as the bootstrap state (s_{t+1}, g) of a kept pair's target: they are read, never
written, as in the paper's generalisation experiment.

Pure functions: every draw comes from a seeded torch.Generator; nothing here reads global state.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np
import torch
from tqdm import tqdm

from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.validate import Config, is_int, param
from uvfa.data.experience import History
from uvfa.learn.td import DivergenceError, DivergenceGuard, TargetNetwork, q_learning_target, td_loss
from uvfa.learn.training import (
    CompiledState,
    Draw,
    LearningCurve,
    Recorder,
    adam,
    curve_points,
    draw_minibatch,
    draw_minibatches,
)
from uvfa.models.architectures import UVFA, TwoStreamUVFA

__all__ = [
    "BootstrapConfig",
    "DivergenceError",
    "bootstrap_targets",
    "held_out_pairs",
    "lr_at",
    "one_hot_columns",
    "train_bootstrap",
]


def _check_count(param: str, value: Any, low: int = 1, why: str = "") -> None:
    """An integer (not a bool) >= ``low``; ``why``, if given, is said in parentheses after the bound."""
    if not is_int(value) or value < low:
        note = f" ({why})" if why else ""
        raise ValueError(f"{param} must be an integer >= {low}{note}, got {value!r}")


def _check_rate(param: str, value: Any) -> None:
    """A finite int or float (not a bool) > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{param} must be a finite number > 0, got {value!r}")


def _check_span(param: str, value: Any, low: float, high: float, low_open: bool, high_open: bool) -> None:
    """An int or float (not a bool) between ``low`` and ``high``, each end open or closed."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float))
    ok = ok and (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lo, hi = "(" if low_open else "[", ")" if high_open else "]"
        raise ValueError(f"{param} must be a number in {lo}{low}, {high}{hi}, got {value!r}")


def _check_bool(param: str, value: Any) -> None:
    """A Python bool."""
    if not isinstance(value, bool):
        raise ValueError(f"{param} must be true or false, got {value!r}")


@dataclass(frozen=True)
class BootstrapConfig(Config):
    """Settings of :func:`train_bootstrap` (section 5.3).

    A learner's config, not a params section: each field's check raises a ValueError naming the bare field
    (``steps must be an integer >= 1, got 0``). ``BootstrapConfig.from_config(cfg, **overrides)``
    (uvfa.core.validate.Config.from_config) takes the fields a stage's or an experiment's config shares with it, by
    name: for the root stage's uvfa.core.config.BootstrapStageConfig steps, batch_size, lr, target_update_every,
    held_out_fraction, seed, goal_batch and compiled; for the experiments, uvfa.experiments.bootstrapping.boot_config.
    """

    section: ClassVar[str] = ""

    steps: int = param(dataclasses.MISSING, _check_count)  # no default: every config states it
    """number of updates (>= 1)."""
    batch_size: int = param(20, _check_count)
    """B, transitions (each with its own goal) per update."""
    lr: float = param(0.005, _check_rate)
    """Adam's learning rate (> 0, finite)."""
    target_update_every: int = param(0, _check_count, 0, why="0 = no target network")
    """0 = targets from the current model, k > 0 = from a target network copied from the model every k updates."""
    held_out_fraction: float = param(0.0, _check_span, 0, 1, False, True)
    """the fraction of (s, g) pairs :func:`held_out_pairs` holds out, in [0, 1)."""
    seed: int = param(0, _check_count, 0)
    """seeds the generator when :func:`train_bootstrap` is given none."""
    goal_batch: int = param(0, _check_count, 0, why="0 = one goal per transition")
    """0 = one random goal per transition (B pairs per update), k > 0 = k distinct random goals shared by the B
    transitions (B * k pairs per update; k >= G means every goal): vectorised over goals, and every update then sees
    the reward of each transition's goal s_{t+1} when it is drawn."""
    check_every: int = param(50, _check_count)
    """the parameters are checked for NaN / inf after every k-th update and the last (the loss at every update;
    uvfa.learn.td.DivergenceGuard): a run that does not diverge gives the same result for any k."""
    reuse_psi: bool = param(True, _check_bool)
    """with goal_batch > 0 and targets from the model itself (target_update_every = 0), psi of the k goals is computed
    once per update and serves both the target (detached) and the trained values; False computes it twice, the
    straightforward form (the same numbers, bit for bit; tests/test_bootstrap_experiments.py holds that). With
    reuse_psi, an update that would pass more state rows through phi than there are states computes every state's
    values once and reads its rows from them: the same values to float rounding, not bit for bit."""
    fused_adam: bool = param(True, _check_bool)
    """Adam's fused kernel (one call per step over all parameters; torch.optim.Adam(fused=True)), the same update rule
    as the per-parameter loop (False) to float rounding (about 1 ulp per step, not bit for bit), at a quarter to a
    third of its cost on small models."""
    compiled: bool = param(False, _check_bool)
    """the updates as one numba kernel, uvfa.learn.kernels.bootstrap_updates, with the gradient written out instead of
    recorded by autograd, without torch's per-op cost, which is most of an update's time on models this small. What
    it covers and how it matches False: the docstring of :mod:`uvfa.learn.kernels`; any other model or setting with
    compiled = True is a ValueError."""
    lr_decay_from: float = param(1.0, _check_span, 0, 1, False, False)
    """with ``lr_final``: Adam's learning rate stays ``lr`` for the first fraction ``lr_decay_from`` of the updates,
    then decays geometrically to ``lr * lr_final`` at the last one (:func:`lr_at`); the defaults (1.0, 1.0) keep it
    constant, as the paper's Adam (supplement B) does. The paper states no schedule; the figD experiment chooses one
    (experiments/README.md, its choices where the paper is silent)."""
    lr_final: float = param(1.0, _check_span, 0, 1, True, False)
    """the learning rate at the last update, as a fraction of ``lr``, in (0, 1] (see ``lr_decay_from``)."""

    @property
    def constant_lr(self) -> bool:
        """True when :func:`lr_at` is ``lr`` at every update."""
        return self.lr_final == 1.0 or self.lr_decay_from == 1.0


def lr_at(config: BootstrapConfig, step: int) -> float:
    """Adam's learning rate at update ``step`` (1-based) of ``config.steps``: ``lr`` while step / steps <=
    lr_decay_from, then lr * lr_final ** ((step / steps - lr_decay_from) / (1 - lr_decay_from)), which is
    lr * lr_final at the last update."""
    frac = step / config.steps
    if config.constant_lr or frac <= config.lr_decay_from:
        return float(config.lr)
    return float(config.lr * config.lr_final ** ((frac - config.lr_decay_from) / (1.0 - config.lr_decay_from)))


#: The Q-learning target of Equation 1, r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g), under the
#: name this module has always given it: uvfa.learn.td.q_learning_target itself.
bootstrap_targets = q_learning_target


def held_out_pairs(n_states: int, n_goals: int, fraction: float, rng: torch.Generator) -> torch.Tensor:
    """(S, G) bool mask, True at the (s, g) pairs never used for updates (Figure 11).

    Exactly round(fraction * S * G) pairs, chosen uniformly without replacement from ``rng``.
    """
    if not is_int(n_states) or n_states < 1:
        raise ValueError(f"n_states must be an integer >= 1, got {n_states!r}")
    if not is_int(n_goals) or n_goals < 1:
        raise ValueError(f"n_goals must be an integer >= 1, got {n_goals!r}")
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not (0.0 <= fraction <= 1.0):
        raise ValueError(f"fraction must be a number in [0, 1], got {fraction!r}")
    if not isinstance(rng, torch.Generator):
        raise ValueError("rng must be a torch.Generator (e.g. torch.Generator().manual_seed(seed))")
    total = n_states * n_goals
    k = int(round(fraction * total))
    mask = torch.zeros(total, dtype=torch.bool)
    mask[torch.randperm(total, generator=rng)[:k]] = True
    return mask.reshape(n_states, n_goals)


def _check_inputs(model, history, x_states, x_goals, goal_states, held_out, eval_every, generator, next_state_table):
    form = getattr(model, "form", None)
    if not isinstance(model, UVFA) or form not in ("Q", "V"):
        raise ValueError(
            f"model must be a Q-form UVFA from build_uvfa (or a V-form one with next_state_table), got "
            f"{getattr(model, 'form', type(model).__name__)!r}"
        )
    if form == "V" and next_state_table is None:
        raise ValueError(
            "a V-form model needs next_state_table (S, A), the model T used by V-only bootstrapping; "
            "pass mdp.next_state, or train a Q-form UVFA"
        )
    if not isinstance(history, History) or len(history) == 0:
        raise ValueError("history must be a non-empty History")
    if x_states.ndim != 2 or x_states.shape[1] != model.n_state_in:
        raise ValueError(f"x_states must be (S, {model.n_state_in}), got shape {tuple(x_states.shape)}")
    if x_goals.ndim != 2 or x_goals.shape[1] != model.n_goal_in:
        raise ValueError(f"x_goals must be (G, {model.n_goal_in}), got shape {tuple(x_goals.shape)}")
    n_s, n_g = x_states.shape[0], x_goals.shape[0]
    if goal_states.shape != (n_g,):
        raise ValueError(
            f"goal_states must be ({n_g},), one state per row of x_goals, got shape {tuple(goal_states.shape)}"
        )
    checks = [
        ("goal_states", goal_states, n_s),
        ("history.state", history.state, n_s),
        ("history.next_state", history.next_state, n_s),
    ]
    if form == "Q":
        checks.append(("history.action", history.action, model.n_actions))
    else:
        if next_state_table.ndim != 2 or next_state_table.shape[0] != n_s:
            raise ValueError(f"next_state_table must be (S, A) = ({n_s}, A), got shape {tuple(next_state_table.shape)}")
        checks.append(("next_state_table", next_state_table, n_s))
    for name, idx, n in checks:
        idx = np.asarray(idx)
        if idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"{name} must lie in [0, {n}), got range [{idx.min()}, {idx.max()}]")
    if held_out is not None and tuple(held_out.shape) != (n_s, n_g):
        raise ValueError(f"held_out must be an (S, G) = ({n_s}, {n_g}) bool mask, got shape {tuple(held_out.shape)}")
    if not is_int(eval_every) or eval_every < 1:
        raise ValueError(f"eval_every must be an integer >= 1, got {eval_every!r}")
    if generator is not None and not isinstance(generator, torch.Generator):
        raise ValueError("generator must be a torch.Generator or None (None: seeded from config.seed)")


def _values(net: UVFA, x_s: torch.Tensor, x_g: torch.Tensor, table: bool) -> torch.Tensor:
    """Paired (B,)[, A] when ``table`` is False, else all pairs (K, B)[, A] (K = rows of x_g)."""
    return net.table(x_s, x_g) if table else net(x_s, x_g)


def _bootstrap_draws(n_t: int, n_g: int, b: int, k: int) -> tuple[Draw, Draw]:
    """An update's draws, for both paths of :func:`train_bootstrap`: ``b`` transitions of the ``n_t`` (with
    replacement), then, with k > 0 (a goal table), k distinct goals of the ``n_g``, else one goal per transition (with
    replacement)."""
    return Draw(n_t, b), Draw(n_g, k, distinct=True) if k > 0 else Draw(n_g, b)


def train_bootstrap(
    model: UVFA,
    history: History,
    x_states,
    x_goals,
    goal_states,
    config: BootstrapConfig,
    generator: torch.Generator | None = None,
    held_out=None,
    eval_fn: Callable[[UVFA], float | dict] | None = None,
    eval_every: int = 100,
    eval_at=None,
    next_state_table=None,
    progress: bool | None = None,
) -> LearningCurve:
    """Train ``model`` in place by direct bootstrapping (section 5.3, Equation 1, Q-learning form).

    model: a Q-form UVFA (build_uvfa(..., form='Q', ...), or any UVFA subclass such as
    uvfa.models.reachability's); history: T transitions; x_states: (S, F_s) features of every state;
    x_goals: (G, F_g) features of each goal; goal_states: (G,) the state index of each goal;
    held_out: None or (S, G) bool, pairs that are dropped (no gradient; see the module doc).

    Each update draws B transitions uniformly with replacement and, with ``config.goal_batch``
    = 0, one goal per transition (uniformly, with replacement: B pairs); with goal_batch = k > 0,
    k distinct goals shared by the B transitions (B * k pairs, computed with model.table: k
    goal embeddings, 2B state embeddings). All draws come from ``generator`` (default seeded
    with ``config.seed``), in the order the docstring of uvfa.learn.kernels gives. Targets y = r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g) are formed
    without gradient; one Adam step on the mean over kept pairs of (Q(s_t, a_t, g) - y)^2.

    V form (supplement D, "with a model"): pass ``next_state_table`` (S, A), the model T. Then
    Q(s', a', g) is replaced by V(T_a'(s'), g): V is the value of *arriving* at a state (V = 1
    at s = g, where gamma_g = 0), the trained pair is (s_{t+1}, g) and its target
    y = r_g + gamma_g(s_{t+1}) max_a' V(T_a'(s_{t+1}), g); held_out masks (s_{t+1}, g).

    Returns a LearningCurve with one point every ``eval_every`` updates (or, if ``eval_at`` is
    given, at those 1-based steps) and at the last: ``loss`` the mean minibatch loss since the
    previous point, metrics 'kept' (mean fraction of drawn pairs not held out) and eval_fn's
    (called under no_grad). Raises DivergenceError as soon as a loss (checked every update) or a parameter
    (every ``config.check_every`` updates and at the last) is non-finite; the model is then left diverged, so the caller should write no model.
    progress: a tqdm bar on stderr (None: only when stderr is a terminal).
    """
    x_states = torch.as_tensor(np.asarray(x_states, dtype=np.float32))
    x_goals = torch.as_tensor(np.asarray(x_goals, dtype=np.float32))
    goal_states = torch.as_tensor(np.asarray(goal_states, dtype=np.int64))
    if held_out is not None:
        held_out = torch.as_tensor(np.asarray(held_out, dtype=bool))
    if next_state_table is not None:
        next_state_table = np.asarray(next_state_table, dtype=np.int64)
    _check_inputs(model, history, x_states, x_goals, goal_states, held_out, eval_every, generator, next_state_table)
    if not isinstance(config, BootstrapConfig):
        raise ValueError(f"config must be a BootstrapConfig, got {type(config).__name__}")
    if generator is None:
        generator = torch.Generator().manual_seed(config.seed)
    v_form = model.form == "V"
    points = None
    if eval_at is not None:
        points = {int(p) for p in eval_at if 1 <= int(p) <= config.steps}

    if config.compiled:
        return _train_compiled(
            model,
            history,
            x_states,
            x_goals,
            goal_states.numpy(),
            config,
            generator,
            held_out,
            eval_fn,
            eval_every,
            points,
            progress,
        )
    state = torch.as_tensor(history.state, dtype=torch.long)
    action = torch.as_tensor(history.action, dtype=torch.long)
    next_state = torch.as_tensor(history.next_state, dtype=torch.long)
    goal_np = goal_states.numpy()
    next_goal = np.asarray(history.next_achieved)  # achieved(s_{t+1}), compared with the goal
    n_t, n_g, b = len(history), x_goals.shape[0], config.batch_size
    n_s, n_a = x_states.shape[0], 0
    k = min(config.goal_batch, n_g)
    table = k > 0
    if v_form:
        # (S, A); a copy: a world's table may be read-only (a gym world's), and torch warns on a read-only array
        model_next = torch.tensor(np.asarray(next_state_table))
        n_a = model_next.shape[1]

    target = TargetNetwork(model, config.target_update_every)
    # one psi pass per update: table updates whose targets come from the model itself, on a two-stream model
    reuse = config.reuse_psi and table and target.net is model and hasattr(model, "combine_table")
    opt = adam(model.parameters(), config.lr, config.fused_adam)
    params = list(model.parameters())

    record = Recorder(params[0].device, eval_fn, model)
    guard = DivergenceGuard("direct bootstrapping", config, unit="step", check_every=config.check_every)
    window_loss, window_kept, window = 0.0, 0.0, 0
    bar = tqdm(
        range(1, config.steps + 1),
        desc="bootstrap",
        unit="upd",
        mininterval=1.0,
        disable=None if progress is None else not progress,
    )
    draws = _bootstrap_draws(n_t, n_g, b, k)
    for step in bar:
        t, g = draw_minibatch(generator, *draws)
        s, a, s2 = state[t], action[t], next_state[t]
        xg = x_goals[g]
        t_np = t.numpy()
        g_states = goal_np[g.numpy()][:, None] if table else goal_np[g.numpy()]  # (k, 1) or (B,)
        reward = torch.from_numpy(pseudo_reward(next_goal[t_np], g_states, history.state_discount[t_np])).float()
        discount = torch.from_numpy(pseudo_discount(next_goal[t_np], g_states, history.discount[t_np])).float()
        net = target.net
        # psi of the k goals once: the target's (detached) and the trained values' (with gradient) are the same
        e_g = model.embed_goal(xg) if reuse else None
        trained_state = s2 if v_form else s
        # Every state's values once, with gradient, when the update would pass more state rows through phi than the
        # world has states (B * A next states and B entered ones under a model, 2B in Q form): the target reads its
        # detached copy and the trained values its rows, the same values to float rounding for fewer rows of phi and
        # of the distance table (K = S instead of B * A).
        every = None
        if reuse and b * (n_a + 1 if v_form else 2) > n_s:
            every = model.combine_table(model.embed_state(x_states), e_g)  # (k, S) or (k, S, A)
        with torch.no_grad():
            if v_form:
                nxt = model_next[s2].reshape(-1)  # (B * A,) T_a'(s_{t+1})
                if every is not None:
                    v_next = every.detach()[:, nxt].reshape(k, b, n_a)
                elif reuse:
                    v_next = net.combine_table(net.embed_state(x_states[nxt]), e_g.detach()).reshape(k, b, n_a)
                elif table:
                    v_next = net.table(x_states[nxt], xg).reshape(k, b, n_a)
                else:
                    v_next = net(x_states[nxt], xg.repeat_interleave(n_a, dim=0)).reshape(b, n_a)
            elif every is not None:
                v_next = every.detach()[:, s2]  # (k, B, A)
            elif reuse:
                v_next = net.combine_table(net.embed_state(x_states[s2]), e_g.detach())  # (k, B, A)
            else:
                v_next = _values(net, x_states[s2], xg, table)  # (B, A) or (k, B, A)
            y = q_learning_target(v_next, reward, discount)  # (B,) or (k, B)
        if held_out is None:
            keep = torch.ones(y.shape)
        else:
            keep = (~(held_out[trained_state][:, g].T if table else held_out[trained_state, g])).float()
        n_keep = keep.sum()
        if every is not None:
            out = every[:, trained_state]
        elif reuse:
            out = model.combine_table(model.embed_state(x_states[trained_state]), e_g)
        else:
            out = _values(model, x_states[trained_state], xg, table)
        if v_form:
            q = out
        elif table:
            q = out.gather(2, a[None, :, None].expand(k, b, 1)).squeeze(2)  # (k, B)
        else:
            q = out.gather(1, a[:, None]).squeeze(1)  # (B,)
        loss = (keep * td_loss(q - y, "squared")).sum() / n_keep.clamp_min(1.0)
        loss_value = guard.loss(step, loss)
        if n_keep > 0:
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if not config.constant_lr:
                opt.lr = lr_at(config, step)
            opt.step()
            guard.params(step, params, last=step == config.steps)
        target.refresh(step)
        window_loss += loss_value
        window_kept += float(n_keep) / keep.numel()
        window += 1
        due = (step in points) if points is not None else (step % eval_every == 0)
        if due or step == config.steps:
            record.record(step, window_loss / window, {"kept": window_kept / window})
            window_loss, window_kept, window = 0.0, 0.0, 0
    return record.curve()


def one_hot_columns(x: np.ndarray) -> np.ndarray:
    """(R,) int64, the column of each row's single 1 when every row of x (R, F) is a one-hot vector, else empty (the
    compiled kernel then multiplies x in full; with it, a first layer is a gather, the same values)."""
    x = np.asarray(x)
    if x.ndim != 2 or x.shape[0] == 0 or not np.array_equal(np.count_nonzero(x, axis=1), np.ones(x.shape[0])):
        return np.empty(0, dtype=np.int64)
    hot = np.argmax(x != 0, axis=1).astype(np.int64)
    return hot if np.all(x[np.arange(x.shape[0]), hot] == 1.0) else np.empty(0, dtype=np.int64)


def _check_compiled(model: UVFA, config: BootstrapConfig) -> None:
    """ValueError unless config.compiled's kernel covers this model and setting."""
    if type(model) is not TwoStreamUVFA or model.form != "Q":
        raise ValueError(
            f"compiled: true covers a two_stream Q-form UVFA (build_uvfa('two_stream', 'Q', ...)), got arch "
            f"{getattr(model, 'arch', type(model).__name__)!r} form {getattr(model, 'form', None)!r}; "
            "set compiled: false for this model"
        )
    if not config.constant_lr:
        raise ValueError(
            f"compiled: true keeps Adam's learning rate constant, got lr_decay_from {config.lr_decay_from}, lr_final "
            f"{config.lr_final}; set compiled: false or lr_final: 1"
        )
    if config.goal_batch < 1 or config.target_update_every != 0:
        raise ValueError(
            "compiled: true covers goal_batch >= 1 with targets from the model itself (target_update_every 0), got "
            f"goal_batch {config.goal_batch}, target_update_every {config.target_update_every}; set compiled: false"
        )


def _train_compiled(
    model, history, x_states, x_goals, goal_states, config, generator, held_out, eval_fn, eval_every, points, progress
) -> LearningCurve:
    """train_bootstrap's updates by uvfa.learn.kernels.bootstrap_updates (what it covers and how it matches the loop:
    that module's docstring): the loop's draws (:func:`_bootstrap_draws`) for each stretch between curve points, then
    one kernel call; the model's parameters are written back at each point (for eval_fn) and at the end."""
    from uvfa.learn.kernels import bootstrap_updates  # numba loads here, on first use

    _check_compiled(model, config)
    state = CompiledState(model)
    n_t, n_g, b = len(history), x_goals.shape[0], config.batch_size
    draws = _bootstrap_draws(n_t, n_g, b, min(config.goal_batch, n_g))
    arrays = (
        np.ascontiguousarray(x_states.numpy(), dtype=np.float32),
        np.ascontiguousarray(x_goals.numpy(), dtype=np.float32),
        one_hot_columns(x_states.numpy()),
        one_hot_columns(x_goals.numpy()),
        np.ascontiguousarray(goal_states, dtype=np.int64),
        *(
            np.ascontiguousarray(a, dtype=np.int64)
            for a in (history.state, history.action, history.next_state, history.next_achieved)
        ),
        *(np.ascontiguousarray(a, dtype=np.float64) for a in (history.state_discount, history.discount)),
        np.zeros((x_states.shape[0], n_g), dtype=np.bool_) if held_out is None else held_out.numpy(),
    )
    distance = model.h == "distance"
    log_gamma = np.float32(math.log(model.gamma) if distance else 0.0)
    record = Recorder(torch.device("cpu"), eval_fn, model)
    guard = DivergenceGuard("direct bootstrapping", config, unit="step", check_every=config.check_every)
    bar = tqdm(
        total=config.steps,
        desc="bootstrap",
        unit="upd",
        mininterval=1.0,
        disable=None if progress is None else not progress,
    )
    done = 0
    for end in curve_points(config.steps, eval_every, points):
        c = end - done
        t_draws, g_draws = draw_minibatches(generator, c, *draws)
        loss, kept = np.empty(c), np.empty(c)
        i, code = bootstrap_updates(
            *state.kernel_args(),
            float(config.lr),
            distance,
            log_gamma,
            *arrays,
            t_draws,
            g_draws,
            config.check_every,
            done,
            config.steps,
            loss,
            kept,
        )
        guard.loss_history.extend(float(x) for x in loss[: c if code == 0 else i])
        if code:  # the loop's report of the same update: its loss, or (at a check) its parameters
            state.write_back()
            guard.loss(done + i + 1, torch.tensor(loss[i]))
            guard.params(done + i + 1, state.params, last=True)
        bar.update(c)
        done = end
        if eval_fn is not None or done == config.steps:
            state.write_back()
        record.record(done, float(loss.mean()), {"kept": float(kept.mean())})
    bar.close()
    return record.curve()
