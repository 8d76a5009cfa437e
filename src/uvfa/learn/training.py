"""Supervised training of UVFAs, the modes of section 3.1.

    train_e2e        end-to-end: Adam on the MSE of the observed entries V*_g(s) (or Q*_g(s, a)),
                     minibatches of 20 entries (supplement B). Any architecture.
    factor_targets   stage 1 of two-stage training for a full data matrix: rank-n truncated SVD,
                     M ~ phi_hat psi_hat^T (Algorithm 1, line 17).
    train_two_stage  stage 2: separate multivariate regressions of phi onto phi_hat and of psi onto
                     psi_hat (Figure 1, right; Algorithm 1, lines 18-24). Two-stream kinds.
    fine_tune        the optional third stage: train_e2e on a model already two-stage trained.

Data layout. Supervised entries are indices into feature tables: entry i is the value ``target[i]``
of state ``x_states[state_idx[i]]`` (and action ``action_idx[i]`` for Q) for goal
``x_goals[goal_idx[i]]``. The data matrix of stage 1 has one row per observed state (for Q, one
row per (state, action), state-major: row s * A + a) and one column per observed goal; note that
``model.table`` returns the transpose layout, (G, K[, A]).

No global state: every random draw comes from the torch.Generator passed in (a CPU generator;
draws are moved to the device), so a seed fixes a run on a given device.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
import torch
from torch.optim.adam import adam as adam_step
from tqdm import tqdm

from uvfa.core.factorise import Factors, svd_factorise
from uvfa.models.architectures import UVFA, TwoStreamBase

# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------


def _index_tensor(name: str, value) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value).detach().cpu()
    if t.dtype == torch.bool or t.is_floating_point() or t.is_complex():
        raise ValueError(f"{name} must hold integer indices, got dtype {t.dtype}")
    if t.ndim != 1:
        raise ValueError(f"{name} must be 1-D (one index per entry), got shape {tuple(t.shape)}")
    return t.to(torch.int64)


def _float_tensor(name: str, value, ndim: int) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value).detach().cpu()
    if t.dtype == torch.bool or t.is_complex():
        raise ValueError(f"{name} must be real numbers, got dtype {t.dtype}")
    t = t.to(torch.float32)
    if t.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {tuple(t.shape)}")
    if not torch.isfinite(t).all():
        bad = int((~torch.isfinite(t)).sum())
        raise ValueError(f"{name} has {bad} NaN or infinite value(s)")
    return t


def _check_range(name: str, idx: torch.Tensor, size: int, table: str) -> None:
    if idx.numel() and (int(idx.min()) < 0 or int(idx.max()) >= size):
        raise ValueError(
            f"{name} must index {table} (0 .. {size - 1}), got values in [{int(idx.min())}, {int(idx.max())}]"
        )


@dataclass(frozen=True)
class SupervisedData:
    """Observed entries: ``target`` (N,) at (``state_idx`` (N,), ``goal_idx`` (N,)[, ``action_idx`` (N,)])
    into ``x_states`` (S, F_s) and ``x_goals`` (G, F_g). Inputs may be numpy arrays or tensors;
    they are stored as CPU tensors (indices int64, the rest float32). Inconsistent data
    (mismatched lengths, out-of-range indices, NaN or infinite values, no entries) is a ValueError.
    """

    state_idx: torch.Tensor
    goal_idx: torch.Tensor
    target: torch.Tensor
    x_states: torch.Tensor
    x_goals: torch.Tensor
    action_idx: torch.Tensor | None = None

    def __post_init__(self) -> None:
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen dataclass)
        put("state_idx", _index_tensor("state_idx", self.state_idx))
        put("goal_idx", _index_tensor("goal_idx", self.goal_idx))
        put("target", _float_tensor("target", self.target, 1))
        put("x_states", _float_tensor("x_states", self.x_states, 2))
        put("x_goals", _float_tensor("x_goals", self.x_goals, 2))
        if self.action_idx is not None:
            put("action_idx", _index_tensor("action_idx", self.action_idx))
        lengths = {"state_idx": len(self.state_idx), "goal_idx": len(self.goal_idx), "target": len(self.target)}
        if self.action_idx is not None:
            lengths["action_idx"] = len(self.action_idx)
        if len(set(lengths.values())) != 1:
            raise ValueError(
                "entry arrays must have one value per entry, got lengths "
                + ", ".join(f"{k} {v}" for k, v in lengths.items())
            )
        if len(self.target) == 0:
            raise ValueError("no entries: state_idx, goal_idx and target are empty")
        _check_range("state_idx", self.state_idx, self.x_states.shape[0], "the rows of x_states")
        _check_range("goal_idx", self.goal_idx, self.x_goals.shape[0], "the rows of x_goals")
        if self.action_idx is not None and int(self.action_idx.min()) < 0:
            raise ValueError(f"action_idx must be >= 0, got {int(self.action_idx.min())}")

    def __len__(self) -> int:
        return len(self.target)

    def check_fits(self, model: UVFA) -> None:
        """ValueError unless this data can train ``model`` (feature sizes, V vs Q, action range)."""
        if self.x_states.shape[1] != model.n_state_in:
            raise ValueError(f"x_states has {self.x_states.shape[1]} features, the model takes {model.n_state_in}")
        if self.x_goals.shape[1] != model.n_goal_in:
            raise ValueError(f"x_goals has {self.x_goals.shape[1]} features, the model takes {model.n_goal_in}")
        if model.form == "Q" and self.action_idx is None:
            raise ValueError("the model is a Q form: the data needs action_idx (the action of each entry)")
        if model.form == "V" and self.action_idx is not None:
            raise ValueError("the model is a V form: the data must not have action_idx (use a Q-form model for Q*)")
        if self.action_idx is not None:
            _check_range("action_idx", self.action_idx, model.n_actions, "the model's actions")


def data_from_table(values, x_states, x_goals, mask=None) -> SupervisedData:
    """Entries for every pair of a value table laid out as ``model.table`` returns it:
    ``values`` (G, S) for V*_g(s) or (G, S, A) for Q*_g(s, a), row g for goal x_goals[g] and
    column s for state x_states[s]. ``mask`` (same shape, bool) keeps only the entries it marks.
    """
    values = np.asarray(values)
    if values.ndim not in (2, 3):
        raise ValueError(f"values must be (G, S) or (G, S, A), got shape {values.shape}")
    keep = np.ones(values.shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if keep.shape != values.shape:
        raise ValueError(f"mask must have the shape of values {values.shape}, got {keep.shape}")
    where = np.nonzero(keep)
    return SupervisedData(
        state_idx=where[1],
        goal_idx=where[0],
        target=values[where],
        x_states=x_states,
        x_goals=x_goals,
        action_idx=where[2] if values.ndim == 3 else None,
    )


# ---------------------------------------------------------------------------------------------
# Learning curves
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LearningCurve:
    """One point every ``eval_every`` steps and at the last step. Each array is (P,).

    step: updates done; seconds: wall-clock seconds of training up to the point, evaluation
    excluded; loss: the mean training minibatch loss over the updates since the previous point;
    metrics: per name, what ``eval_fn`` returned at each point (a float is named 'eval'), and
    for two-stage training the parts of the loss, 'phi_loss' and 'psi_loss'.
    """

    step: np.ndarray
    seconds: np.ndarray
    loss: np.ndarray
    metrics: dict[str, np.ndarray] = field(default_factory=dict)


class Recorder:
    """Keeps the clock (training time only) and the curve's columns."""

    def __init__(self, device: torch.device, eval_fn, model):
        self.device, self.eval_fn, self.model = device, eval_fn, model
        self.steps: list[int] = []
        self.seconds: list[float] = []
        self.loss: list[float] = []
        self.metrics: dict[str, list[float]] = {}
        self.trained = 0.0
        self.resumed = time.perf_counter()

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def record(self, step: int, loss: float, parts: dict[str, float] | None = None) -> dict[str, float]:
        """Called with the clock running; stops it for the evaluation and restarts it after.
        Returns the point's values (loss, parts, eval_fn's), for ``stop_fn``."""
        self._sync()
        self.trained += time.perf_counter() - self.resumed
        self.steps.append(step)
        self.seconds.append(self.trained)
        self.loss.append(loss)
        values = dict(parts or {})
        if self.eval_fn is not None:
            with torch.no_grad():
                out = self.eval_fn(self.model)
            values.update(out if isinstance(out, dict) else {"eval": out})
        for name, value in values.items():
            self.metrics.setdefault(name, []).append(float(value))
        self._sync()
        self.resumed = time.perf_counter()
        return {"step": step, "loss": loss, **values}

    def curve(self) -> LearningCurve:
        lengths = {name: len(v) for name, v in self.metrics.items()}
        if any(n != len(self.steps) for n in lengths.values()):
            raise ValueError(f"eval_fn must return the same names at every point, got counts {lengths}")
        return LearningCurve(
            np.array(self.steps, dtype=np.int64),
            np.array(self.seconds),
            np.array(self.loss),
            {name: np.array(v) for name, v in self.metrics.items()},
        )


class Adam:
    """The optimiser of supplement B: torch.optim.Adam's update (betas 0.9, 0.999, eps 1e-8, no weight decay) through
    its functional form, torch.optim.adam.adam, on moments kept here.

    The same calls torch.optim.Adam(params, lr=lr, fused=fused).step() makes, with the same state (moments zeros_like
    each parameter, step counters as torch keeps them), so the weights are bit for bit torch's (tests/test_training.py);
    what it leaves out is the optimizer object's per-step bookkeeping (grouping, state lookup, hooks, profiler
    records), which cost as much as the update on networks this small. A parameter whose grad is None is skipped
    that step, as torch does. fused=False: torch's per-parameter loop, which every recorded section-4 experiment
    used; fused=True: its fused kernel, the same rule to float rounding.
    """

    def __init__(self, params, lr: float, fused: bool):
        if not isinstance(fused, bool):
            raise ValueError(f"fused_adam must be true or false, got {fused!r}")
        if not (isinstance(lr, (int, float)) and not isinstance(lr, bool) and lr >= 0):  # torch's check (inf passes)
            raise ValueError(f"lr must be a number >= 0, got {lr!r}")
        self.params = list(params)
        self.lr, self.fused = float(lr), fused
        self.exp_avgs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in self.params]
        self.exp_avg_sqs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in self.params]
        # torch.optim.Adam's step counters: on the parameter's device when fused, else a CPU scalar of the default dtype
        scalar = torch.float32 if fused or torch.get_default_dtype() != torch.float64 else torch.float64
        self.steps = [torch.zeros((), dtype=scalar, device=p.device if fused else "cpu") for p in self.params]

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Drop every parameter's gradient (set_to_none, torch's default) or zero it in place."""
        for p in self.params:
            if set_to_none:
                p.grad = None
            elif p.grad is not None:
                p.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """One Adam update of every parameter that has a gradient."""
        live = [i for i, p in enumerate(self.params) if p.grad is not None]
        if not live:
            return
        adam_step(
            [self.params[i] for i in live],
            [self.params[i].grad for i in live],
            [self.exp_avgs[i] for i in live],
            [self.exp_avg_sqs[i] for i in live],
            [],
            [self.steps[i] for i in live],
            foreach=None,
            fused=self.fused,
            lr=self.lr,
            beta1=0.9,
            beta2=0.999,
            eps=1e-8,
            weight_decay=0.0,
            amsgrad=False,
            maximize=False,
            capturable=False,
            differentiable=False,
            grad_scale=None,
            found_inf=None,
            has_complex=False,
        )


def adam(params, lr: float, fused: bool) -> Adam:
    """:class:`Adam` over ``params`` (the one optimiser of the supervised and bootstrapping learners)."""
    return Adam(params, lr, fused)


# ---------------------------------------------------------------------------------------------
# Minibatches
# ---------------------------------------------------------------------------------------------


class Draw(NamedTuple):
    """One index draw of an update: ``size`` indices into range(``n``), uniform with replacement, or, when
    ``distinct``, without (``size`` <= ``n``)."""

    n: int
    size: int
    distinct: bool = False


def draw_minibatch(generator: torch.Generator, *draws: Draw) -> tuple[torch.Tensor, ...]:
    """One update's minibatch indices: each of ``draws`` in turn from ``generator``, ``torch.randint(n, (size,))``
    (uniform, with replacement) or, when ``distinct``, the first ``size`` of ``torch.randperm(n)`` (uniform, without
    replacement); each (size,) int64 on the CPU (``generator`` a CPU one; the loops move them to the model's device).

    Every torch learner of uvfa.learn draws its minibatches here (the tabular Horde draws with numpy:
    uvfa.learn.horde.draw_updates): an autograd loop once per update, a compiled path for a stretch of updates at once
    (:func:`draw_minibatches`), so a learner's two paths take the same indices from the same generator in the same
    order (which draws each learner makes: the docstring of uvfa.learn.kernels)."""
    return tuple(
        torch.randperm(d.n, generator=generator)[: d.size]
        if d.distinct
        else torch.randint(d.n, (d.size,), generator=generator)
        for d in draws
    )


def draw_minibatches(generator: torch.Generator, updates: int, *draws: Draw) -> tuple[np.ndarray, ...]:
    """:func:`draw_minibatch` for ``updates`` updates in turn, as the compiled kernels take them: one (updates, size)
    int64 array per draw, row i update i's (a CPU generator)."""
    out = tuple(np.empty((updates, d.size), dtype=np.int64) for d in draws)
    for i in range(updates):
        for rows, drawn in zip(out, draw_minibatch(generator, *draws)):
            rows[i] = drawn.numpy()
    return out


def _check_loop_args(steps: int, lr: float, batch_size: int, eval_every: int, generator) -> None:
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
    if not (isinstance(lr, (int, float)) and np.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a positive number, got {lr!r}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    if isinstance(eval_every, bool) or not isinstance(eval_every, int) or eval_every < 1:
        raise ValueError(f"eval_every must be a positive integer, got {eval_every!r}")
    if not isinstance(generator, torch.Generator) or generator.device.type != "cpu":
        raise ValueError("generator must be a CPU torch.Generator (e.g. torch.Generator().manual_seed(seed))")


def _device(model: UVFA, device) -> torch.device:
    return next(model.parameters()).device if device is None else torch.device(device)


# ---------------------------------------------------------------------------------------------
# End-to-end training (and fine-tuning)
# ---------------------------------------------------------------------------------------------


def train_e2e(
    model: UVFA,
    data: SupervisedData,
    steps: int,
    *,
    generator: torch.Generator,
    lr: float = 0.005,
    batch_size: int = 20,
    eval_fn: Callable[[UVFA], float | dict] | None = None,
    eval_every: int = 100,
    stop_fn: Callable[[dict], bool] | None = None,
    device: str | torch.device | None = None,
    fused_adam: bool = False,
) -> LearningCurve:
    """``steps`` Adam updates, each on the MSE (V(s, g) - V*_g(s))^2 of ``batch_size`` entries
    drawn uniformly with replacement (for Q, of the entry's action's output). In place on
    ``model``, which is moved to ``device`` (default: where it is). ``eval_fn(model)`` is called
    under no_grad at each curve point (outside the training clock); ``stop_fn(point)``, if given,
    is called after it with the point's values ({'step', 'loss', eval_fn's names}) and ends
    training early when it returns True (the curve then ends at that point). ``fused_adam``: see :func:`adam`.
    """
    _check_loop_args(steps, lr, batch_size, eval_every, generator)
    if not isinstance(data, SupervisedData):
        raise ValueError(f"data must be a SupervisedData, got {type(data).__name__}")
    data.check_fits(model)
    device = _device(model, device)
    model.to(device)
    x_states, x_goals = data.x_states.to(device), data.x_goals.to(device)
    state_idx, goal_idx, target = data.state_idx.to(device), data.goal_idx.to(device), data.target.to(device)
    action_idx = data.action_idx.to(device) if data.action_idx is not None else None
    opt = adam(model.parameters(), lr, fused_adam)
    n_entries = len(data)

    record = Recorder(device, eval_fn, model)
    window_loss, window = torch.zeros((), device=device), 0
    # a progress bar on stderr only when it is a terminal (disable=None), so logs and tests see none
    for step in tqdm(range(1, steps + 1), desc="e2e", unit="step", disable=None, mininterval=1.0, leave=False):
        (batch,) = draw_minibatch(generator, Draw(n_entries, batch_size))
        batch = batch.to(device)
        pred = model(x_states[state_idx[batch]], x_goals[goal_idx[batch]])  # (B,) or (B, A)
        if action_idx is not None:
            pred = pred.gather(1, action_idx[batch, None]).squeeze(1)
        loss = torch.mean((pred - target[batch]) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        window_loss += loss.detach()
        window += 1
        if step % eval_every == 0 or step == steps:
            point = record.record(step, float(window_loss) / window)
            if stop_fn is not None and stop_fn(point):
                break
            window_loss.zero_()
            window = 0
    return record.curve()


#: The optional third stage of two-stage training: end-to-end training of the two-stage result.
fine_tune = train_e2e


@torch.no_grad()
def mse(model: UVFA, data: SupervisedData, chunk: int = 65536) -> float:
    """Mean squared error of ``model`` on all the entries of ``data`` (the e2e objective)."""
    data.check_fits(model)
    device = next(model.parameters()).device
    x_states, x_goals = data.x_states.to(device), data.x_goals.to(device)
    total = 0.0
    for start in range(0, len(data), chunk):
        sl = slice(start, start + chunk)
        pred = model(x_states[data.state_idx[sl].to(device)], x_goals[data.goal_idx[sl].to(device)])
        if data.action_idx is not None:
            pred = pred.gather(1, data.action_idx[sl].to(device)[:, None]).squeeze(1)
        total += float(((pred - data.target[sl].to(device)) ** 2).sum())
    return total / len(data)


# ---------------------------------------------------------------------------------------------
# Two-stage training
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FactorTargets:
    """Stage 1's result: phi (S, n) for V or (S, A, n) for Q; psi (G, n); the Factors behind them."""

    phi: np.ndarray
    psi: np.ndarray
    factors: Factors


def factor_targets(matrix: np.ndarray, rank: int, n_actions: int | None = None) -> FactorTargets:
    """Stage 1 for a full data matrix: rank-n truncated SVD (uvfa.core.factorise.svd_factorise).

    matrix: (S, G) with M[s, g] = V*_g(s) (V form, ``n_actions`` None), or (S * A, G) with
    M[s * A + a, g] = Q*_g(s, a) (Q form, ``n_actions`` = A; the phi targets come back (S, A, n)).
    The targets suit h = dot: phi[s] . psi[g] reconstructs M[s, g].
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if n_actions is not None:
        if isinstance(n_actions, bool) or not isinstance(n_actions, int) or n_actions < 1:
            raise ValueError(f"n_actions must be a positive integer or None, got {n_actions!r}")
        if matrix.ndim != 2 or matrix.shape[0] % n_actions:
            raise ValueError(f"a Q data matrix must be (S * A, G) with A = {n_actions}, got shape {matrix.shape}")
    factors = svd_factorise(matrix, rank)
    phi = factors.phi_hat
    if n_actions is not None:
        phi = phi.reshape(matrix.shape[0] // n_actions, n_actions, rank)
    return FactorTargets(phi=phi, psi=factors.psi_hat, factors=factors)


def _regress_draws(n_rows: int, n_cols: int, batch_size: int) -> tuple[Draw, Draw]:
    """A two-stage update's draws, for both paths of :func:`train_two_stage`: ``batch_size`` state rows (line 20),
    then ``batch_size`` goal rows (line 22), each uniform with replacement."""
    return Draw(n_rows, batch_size), Draw(n_cols, batch_size)


def train_two_stage(
    model: UVFA,
    x_state_rows,
    target_phi,
    x_goal_rows,
    target_psi,
    steps: int,
    *,
    generator: torch.Generator,
    lr: float = 0.005,
    batch_size: int = 20,
    eval_fn: Callable[[UVFA], float | dict] | None = None,
    eval_every: int = 100,
    stop_fn: Callable[[dict], bool] | None = None,
    device: str | torch.device | None = None,
    targets_match_h: bool = False,
    fused_adam: bool = False,
    compiled: bool = False,
) -> LearningCurve:
    """Stage 2: ``steps`` updates, each a regression of phi on ``batch_size`` random state rows
    toward their targets and of psi on ``batch_size`` random goal rows toward theirs (lines 20-23).

    x_state_rows (S_obs, F_s): the features of the data matrix's rows, target_phi (S_obs, n) for V
    or (S_obs, A, n) for Q (all A heads of a drawn state are regressed); x_goal_rows (G_obs, F_g):
    the features of its columns, target_psi (G_obs, n). Loss: MSE(phi) + MSE(psi) under one Adam
    over all parameters. For two_stream this is exactly two separate regressions (Adam is
    elementwise and the two losses touch disjoint parameters); for partially_symmetric the shared
    first layer gets both gradients; for symmetric one network is regressed onto both target sets,
    so a state that is also a goal should have phi target = psi target (a symmetric factorisation),
    otherwise it learns their compromise.

    Only for two-stream kinds. The regression is the same for every h, but factor_targets gives
    targets for h = 'dot'; a model with h = 'distance' raises ValueError unless
    ``targets_match_h=True`` says the targets come from a factorisation with M ~ gamma ** ||phi - psi||.
    ``eval_fn``, ``stop_fn``, ``fused_adam`` and the curve are as in train_e2e (the point's values also hold
    'phi_loss' and 'psi_loss').

    compiled=True: the updates as one numba kernel, uvfa.learn.kernels.regress_updates, with the gradient written out
    and Adam in its own loop (what it covers, its draws and how it matches compiled=False: that module's docstring);
    on small networks a torch step's cost is per-op overhead, which this removes.
    """
    _check_loop_args(steps, lr, batch_size, eval_every, generator)
    if not isinstance(model, TwoStreamBase):
        raise ValueError(
            f"two-stage training needs a two-stream architecture (two_stream, partially_symmetric, "
            f"symmetric), got {getattr(model, 'arch', type(model).__name__)}: concat has no phi and psi"
        )
    if model.h != "dot" and not targets_match_h:
        raise ValueError(
            f"two-stage training with h={model.h!r}: factor_targets gives targets for h='dot' "
            f"(phi . psi = M); pass targets from a factorisation that matches h and targets_match_h=True"
        )
    x_s = _float_tensor("x_state_rows", x_state_rows, 2)
    x_g = _float_tensor("x_goal_rows", x_goal_rows, 2)
    t_phi = _float_tensor("target_phi", target_phi, 2 if model.form == "V" else 3)
    t_psi = _float_tensor("target_psi", target_psi, 2)
    phi_shape = (x_s.shape[0], model.rank) if model.form == "V" else (x_s.shape[0], model.n_actions, model.rank)
    if x_s.shape[1] != model.n_state_in:
        raise ValueError(f"x_state_rows has {x_s.shape[1]} features, the model takes {model.n_state_in}")
    if x_g.shape[1] != model.n_goal_in:
        raise ValueError(f"x_goal_rows has {x_g.shape[1]} features, the model takes {model.n_goal_in}")
    if tuple(t_phi.shape) != phi_shape:
        raise ValueError(
            f"target_phi must be {phi_shape} (one target per state row, rank {model.rank}), got {tuple(t_phi.shape)}"
        )
    if tuple(t_psi.shape) != (x_g.shape[0], model.rank):
        raise ValueError(
            f"target_psi must be {(x_g.shape[0], model.rank)} (one target per goal row, rank "
            f"{model.rank}), got {tuple(t_psi.shape)}"
        )
    if x_s.shape[0] == 0 or x_g.shape[0] == 0:
        raise ValueError("two-stage training needs at least one state row and one goal row")
    if not isinstance(compiled, bool):
        raise ValueError(f"compiled must be true or false, got {compiled!r}")
    if compiled and model.arch != "two_stream":
        raise ValueError(
            f"compiled=True needs the two_stream architecture (separate phi and psi), got {model.arch}: "
            "its streams share parameters, so they are not two independent regressions"
        )
    device = _device(model, device)
    model.to(device)
    x_s, x_g, t_phi, t_psi = x_s.to(device), x_g.to(device), t_phi.to(device), t_psi.to(device)
    if compiled:
        return _two_stage_compiled(
            model, x_s, t_phi, x_g, t_psi, steps, generator, lr, batch_size, eval_fn, eval_every, stop_fn
        )
    opt = adam(model.parameters(), lr, fused_adam)
    draws = _regress_draws(x_s.shape[0], x_g.shape[0], batch_size)

    record = Recorder(device, eval_fn, model)
    phi_sum, psi_sum, window = torch.zeros((), device=device), torch.zeros((), device=device), 0
    for step in tqdm(range(1, steps + 1), desc="two-stage", unit="step", disable=None, mininterval=1.0, leave=False):
        rows, cols = (x.to(device) for x in draw_minibatch(generator, *draws))  # lines 20 and 22
        loss_phi = torch.mean((model.embed_state(x_s[rows]) - t_phi[rows]) ** 2)  # line 21
        loss_psi = torch.mean((model.embed_goal(x_g[cols]) - t_psi[cols]) ** 2)  # line 23
        opt.zero_grad(set_to_none=True)
        (loss_phi + loss_psi).backward()
        opt.step()
        phi_sum += loss_phi.detach()
        psi_sum += loss_psi.detach()
        window += 1
        if step % eval_every == 0 or step == steps:
            phi_loss, psi_loss = float(phi_sum) / window, float(psi_sum) / window
            point = record.record(step, phi_loss + psi_loss, {"phi_loss": phi_loss, "psi_loss": psi_loss})
            if stop_fn is not None and stop_fn(point):
                break
            phi_sum.zero_()
            psi_sum.zero_()
            window = 0
    return record.curve()


class CompiledState:
    """The parameters of a two_stream model's phi and psi (uvfa.models.networks.MLP each) as one float32 numpy vector
    ``flat``, with a view per parameter (``phi``, ``psi``: an MLP's 6 arrays, weights as nn.Linear holds them), a
    gradient vector of the same layout (``grad``; views ``phi_g``, ``psi_g``), Adam's moments (``m1``, ``m2``) and
    step count (``adam_t``): the state a kernel of uvfa.learn.kernels updates in place. :meth:`write_back` copies
    the vector into the model's parameters (which start it)."""

    def __init__(self, model: TwoStreamBase):
        kinds = [[type(m).__name__ for m in mlp] for mlp in (model.phi, model.psi)]
        if kinds != [["Linear", "ReLU", "Linear", "ReLU", "Linear"]] * 2:
            raise ValueError(f"a compiled learner needs phi and psi as uvfa.models.networks.MLP, got layers {kinds}")
        self.params = list(model.phi.parameters()) + list(model.psi.parameters())
        if any(p.device.type != "cpu" or p.dtype != torch.float32 for p in self.params):
            raise ValueError("a compiled learner runs on the CPU in float32: move the model there (model.cpu())")
        self.flat = np.concatenate([p.detach().numpy().reshape(-1) for p in self.params])
        self.grad = np.zeros_like(self.flat)
        self.m1, self.m2 = np.zeros_like(self.flat), np.zeros_like(self.flat)
        self.adam_t = np.zeros(1, dtype=np.int64)
        views, grads, at = [], [], 0
        for p in self.params:
            views.append(self.flat[at : at + p.numel()].reshape(p.shape))
            grads.append(self.grad[at : at + p.numel()].reshape(p.shape))
            at += p.numel()
        self.views = views
        self.phi, self.psi = tuple(views[:6]), tuple(views[6:])
        self.phi_g, self.psi_g = tuple(grads[:6]), tuple(grads[6:])

    def kernel_args(self) -> tuple:
        """(phi, psi, phi_g, psi_g, flat, grad, m1, m2, adam_t): the first arguments of every kernel."""
        return self.phi, self.psi, self.phi_g, self.psi_g, self.flat, self.grad, self.m1, self.m2, self.adam_t

    @torch.no_grad()
    def write_back(self) -> None:
        """Copy the vector into the model's parameters."""
        for p, v in zip(self.params, self.views):
            p.copy_(torch.from_numpy(v))


def curve_points(steps: int, eval_every: int, points: set[int] | None = None) -> list[int]:
    """The 1-based steps at which a learner records its curve, in order: every ``eval_every``-th (or, if given, the
    ``points``) and the last."""
    due = sorted(points) if points is not None else list(range(eval_every, steps + 1, eval_every))
    if not due or due[-1] != steps:
        due.append(steps)
    return due


def _two_stage_compiled(
    model, x_s, t_phi, x_g, t_psi, steps, generator, lr, batch_size, eval_fn, eval_every, stop_fn
) -> LearningCurve:
    """train_two_stage's loop by uvfa.learn.kernels.regress_updates: the loop's draws (:func:`_regress_draws`) for each
    stretch between curve points, then one kernel call."""
    from uvfa.learn.kernels import regress_updates  # numba loads here, on first use

    state = CompiledState(model)
    n_rows, n_cols = x_s.shape[0], x_g.shape[0]
    draws = _regress_draws(n_rows, n_cols, batch_size)
    arrays = [np.ascontiguousarray(a.numpy(), dtype=np.float32) for a in (x_s, t_phi.reshape(n_rows, -1), x_g, t_psi)]
    entries = (batch_size * arrays[1].shape[1], batch_size * arrays[3].shape[1])
    record = Recorder(torch.device("cpu"), eval_fn, model)
    done = 0
    for end in curve_points(steps, eval_every):
        c = end - done
        rows, cols = draw_minibatches(generator, c, *draws)  # lines 20 and 22
        sse = np.empty((c, 2))
        regress_updates(*state.kernel_args(), float(lr), *arrays, rows, cols, sse)  # lines 21 and 23
        done = end
        phi_loss, psi_loss = float(sse[:, 0].sum() / (entries[0] * c)), float(sse[:, 1].sum() / (entries[1] * c))
        if eval_fn is not None:
            state.write_back()
        point = record.record(done, phi_loss + psi_loss, {"phi_loss": phi_loss, "psi_loss": psi_loss})
        if stop_fn is not None and stop_fn(point):
            break
    state.write_back()
    return record.curve()
