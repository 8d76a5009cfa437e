"""Every UVFA architecture of section 3, chosen by name (Figure 1).

    concat               F([x_s, x_g]): one MLP on the joined input, no embeddings and no h.
    two_stream           h(phi(s), psi(g)): two separate MLPs.
    partially_symmetric  as two_stream, but phi and psi share their first layer (G subset of S:
                         goals are states, with the same features), so common features are learned
                         for both; the layers above it are separate.
    symmetric            phi = psi: one MLP embeds both, with a symmetric h; for a symmetric UVFA
                         (V*_g(s) = V*_s(g)), V form only.

``form`` 'V' approximates V*_g(s); 'Q' approximates Q*_g(s, a). For Q, phi embeds (s, a) as A
heads of n outputs: phi(s) is (A, n), row a being phi(s, a) (so Algorithm 1's phi(s_t, a_t) is
row a_t). The concat Q net has A outputs.

``h`` (two-stream kinds) maps two embeddings to the value:
    dot       h(a, b) = a . b  (sections 3, 4)
    distance  h(a, b) = gamma ** ||a - b||_2  (section 5.3), in (0, 1]: 1 exactly when a = b.

All MLPs are supplement B's: two hidden layers of ``hidden`` ReLU units. Initialisation is torch's
default distribution drawn from a torch.Generator (uvfa.models.networks.init_), so a seed fixes it.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from uvfa.models.networks import MLP, init_

ARCHS = ("concat", "two_stream", "partially_symmetric", "symmetric")
FORMS = ("V", "Q")
HS = ("dot", "distance")
TWO_STREAM_ARCHS = ("two_stream", "partially_symmetric", "symmetric")


# ---------------------------------------------------------------------------------------------
# Output functions h
# ---------------------------------------------------------------------------------------------


def h_dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a . b over the last axis (broadcasting the others)."""
    return (a * b).sum(dim=-1)


def h_distance(a: torch.Tensor, b: torch.Tensor, gamma: float) -> torch.Tensor:
    """gamma ** ||a - b||_2 over the last axis (broadcasting the others); in (0, 1].

    Computed as exp(||a - b|| log gamma): exactly 1 where a = b (and the gradient of the norm
    there is torch's subgradient 0, not NaN). Clamped below at the smallest normal float so
    that very distant embeddings (||a - b|| > ~840 in float32 for gamma = 0.9) give a tiny
    positive value instead of underflowing to 0.
    """
    dist = torch.linalg.vector_norm(a - b, dim=-1)
    return torch.exp(dist * math.log(gamma)).clamp_min(torch.finfo(dist.dtype).tiny)


# ---------------------------------------------------------------------------------------------
# The models
# ---------------------------------------------------------------------------------------------


class UVFA(nn.Module):
    """Common interface of every architecture.

    forward(x_s (B, F_s), x_g (B, F_g)) on paired rows -> (B,) for V, (B, A) for Q.
    table(x_s (K, F_s), x_g (G, F_g)) on all pairs -> (G, K) for V, (G, K, A) for Q:
        entry [g, k] is the value of state k for goal g.
    """

    arch: str
    form: str
    h: str | None
    n_state_in: int
    n_goal_in: int
    n_actions: int
    rank: int | None
    gamma: float

    def _describe(
        self,
        arch: str,
        form: str,
        h: str | None,
        n_state_in: int,
        n_goal_in: int,
        n_actions: int,
        rank: int | None,
        gamma: float,
    ) -> None:
        self.arch, self.form, self.h = arch, form, h
        self.n_state_in, self.n_goal_in = n_state_in, n_goal_in
        self.n_actions, self.rank, self.gamma = n_actions, rank, gamma

    @property
    def n_out(self) -> int:
        """Values per (s, g) pair: 1 for V, A for Q."""
        return 1 if self.form == "V" else self.n_actions

    def _check_inputs(self, x_s: torch.Tensor, x_g: torch.Tensor, paired: bool) -> None:
        if x_s.ndim != 2 or x_s.shape[1] != self.n_state_in:
            raise ValueError(f"x_s must be (rows, {self.n_state_in}) state features, got shape {tuple(x_s.shape)}")
        if x_g.ndim != 2 or x_g.shape[1] != self.n_goal_in:
            raise ValueError(f"x_g must be (rows, {self.n_goal_in}) goal features, got shape {tuple(x_g.shape)}")
        if paired and x_s.shape[0] != x_g.shape[0]:
            raise ValueError(
                f"forward takes paired rows: x_s has {x_s.shape[0]} rows, x_g {x_g.shape[0]}; use table() for all pairs"
            )

    def extra_repr(self) -> str:
        return f"arch={self.arch}, form={self.form}, h={self.h}, rank={self.rank}"


class ConcatUVFA(UVFA):
    """F([x_s, x_g]): one MLP on the joined state and goal features -> 1 (V) or A (Q) outputs."""

    def __init__(self, form: str, n_state_in: int, n_goal_in: int, n_actions: int, hidden: int):
        super().__init__()
        self._describe("concat", form, None, n_state_in, n_goal_in, n_actions, None, float("nan"))
        self.net = MLP(n_state_in + n_goal_in, self.n_out, hidden)

    def _out(self, joined: torch.Tensor) -> torch.Tensor:
        out = self.net(joined)
        return out.squeeze(-1) if self.form == "V" else out

    def forward(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        self._check_inputs(x_s, x_g, paired=True)
        return self._out(torch.cat([x_s, x_g], dim=1))

    def table(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        """All G * K pairs in one batch, [g, k] row-major."""
        self._check_inputs(x_s, x_g, paired=False)
        k, g = x_s.shape[0], x_g.shape[0]
        joined = torch.cat([x_s[None].expand(g, k, -1), x_g[:, None].expand(g, k, -1)], dim=2)
        out = self._out(joined.reshape(g * k, -1))
        return out.reshape(g, k) if self.form == "V" else out.reshape(g, k, self.n_actions)

    def embed_state(self, x_s: torch.Tensor) -> torch.Tensor:
        raise TypeError(
            "the concat architecture has no state embedding phi (it is not two-stream); "
            "use arch two_stream, partially_symmetric or symmetric"
        )

    def embed_goal(self, x_g: torch.Tensor) -> torch.Tensor:
        raise TypeError(
            "the concat architecture has no goal embedding psi (it is not two-stream); "
            "use arch two_stream, partially_symmetric or symmetric"
        )


class TwoStreamBase(UVFA):
    """h(phi(s), psi(g)). Subclasses provide the modules ``phi`` (F_s -> n_out * n) and ``psi`` (F_g -> n)."""

    phi: nn.Module
    psi: nn.Module

    def embed_state(self, x_s: torch.Tensor) -> torch.Tensor:
        """phi: (K, F_s) -> (K, n) for V, (K, A, n) for Q (row a is phi(s, a))."""
        if x_s.ndim != 2 or x_s.shape[1] != self.n_state_in:
            raise ValueError(f"x_s must be (rows, {self.n_state_in}) state features, got shape {tuple(x_s.shape)}")
        e = self.phi(x_s)
        return e if self.form == "V" else e.reshape(x_s.shape[0], self.n_actions, self.rank)

    def embed_goal(self, x_g: torch.Tensor) -> torch.Tensor:
        """psi: (G, F_g) -> (G, n)."""
        if x_g.ndim != 2 or x_g.shape[1] != self.n_goal_in:
            raise ValueError(f"x_g must be (rows, {self.n_goal_in}) goal features, got shape {tuple(x_g.shape)}")
        return self.psi(x_g)

    def h_fn(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """h over the last axis, broadcasting the others."""
        return h_dot(a, b) if self.h == "dot" else h_distance(a, b, self.gamma)

    def combine(self, e_s: torch.Tensor, e_g: torch.Tensor) -> torch.Tensor:
        """h on paired embeddings: e_s (B, n) or (B, A, n), e_g (B, n) -> (B,) or (B, A)."""
        return self.h_fn(e_s, e_g if self.form == "V" else e_g[:, None, :])

    def combine_table(self, e_s: torch.Tensor, e_g: torch.Tensor) -> torch.Tensor:
        """h on all pairs: e_s (K, n) or (K, A, n), e_g (G, n) -> (G, K) or (G, K, A)."""
        if self.h == "dot":
            return e_g @ e_s.T if self.form == "V" else torch.einsum("gn,kan->gka", e_g, e_s)
        if self.form == "V":
            return self.h_fn(e_s[None, :, :], e_g[:, None, :])
        return self.h_fn(e_s[None, :, :, :], e_g[:, None, None, :])

    def forward(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        self._check_inputs(x_s, x_g, paired=True)
        return self.combine(self.embed_state(x_s), self.embed_goal(x_g))

    def table(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        """Each embedding computed once (K + G network passes), then h on all pairs."""
        self._check_inputs(x_s, x_g, paired=False)
        return self.combine_table(self.embed_state(x_s), self.embed_goal(x_g))


class TwoStreamUVFA(TwoStreamBase):
    """Separate MLPs phi and psi (Figure 1, middle)."""

    def __init__(self, form, h, n_state_in, n_goal_in, n_actions, rank, hidden, gamma):
        super().__init__()
        self._describe("two_stream", form, h, n_state_in, n_goal_in, n_actions, rank, gamma)
        self.phi = MLP(n_state_in, self.n_out * rank, hidden)
        self.psi = MLP(n_goal_in, rank, hidden)


class PartiallySymmetricUVFA(TwoStreamBase):
    """phi and psi share their first layer: ``shared`` is one nn.Linear held by both Sequentials
    (so one weight and one bias tensor, counted once in parameters()); the rest is separate."""

    def __init__(self, form, h, n_state_in, n_goal_in, n_actions, rank, hidden, gamma):
        super().__init__()
        self._describe("partially_symmetric", form, h, n_state_in, n_goal_in, n_actions, rank, gamma)
        self.shared = nn.Linear(n_state_in, hidden)
        self.phi = nn.Sequential(
            self.shared, nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, self.n_out * rank)
        )
        self.psi = nn.Sequential(self.shared, nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, rank))


class SymmetricUVFA(TwoStreamBase):
    """phi = psi: one MLP (``phi``; ``psi`` is the same object) and a symmetric h; V form only."""

    def __init__(self, form, h, n_state_in, n_goal_in, n_actions, rank, hidden, gamma):
        super().__init__()
        self._describe("symmetric", form, h, n_state_in, n_goal_in, n_actions, rank, gamma)
        self.phi = MLP(n_state_in, rank, hidden)

    @property
    def psi(self) -> nn.Module:  # type: ignore[override]
        return self.phi


_CLASSES = {"two_stream": TwoStreamUVFA, "partially_symmetric": PartiallySymmetricUVFA, "symmetric": SymmetricUVFA}


# ---------------------------------------------------------------------------------------------
# Construction by name
# ---------------------------------------------------------------------------------------------


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def build_uvfa(
    arch: str,
    form: str,
    h: str | None,
    n_state_in: int,
    n_goal_in: int,
    n_actions: int | None,
    rank: int | None,
    hidden: int = 128,
    gamma: float = 0.9,
    generator: torch.Generator | None = None,
) -> UVFA:
    """A UVFA of kind ``arch`` ('concat', 'two_stream', 'partially_symmetric', 'symmetric'),
    ``form`` 'V' or 'Q', output function ``h`` ('dot' or 'distance'; two-stream kinds only).

    n_state_in / n_goal_in: feature sizes of states and goals; n_actions: A (Q form; ignored
    and may be None for V); rank: the embedding size n (two-stream kinds; ignored and may be
    None for concat); hidden: width of the two hidden layers; gamma: the base of h = 'distance'.
    For concat, ``h`` must be None or 'dot' (concat has no h; 'dot' is accepted as "unused",
    and the model's ``h`` attribute is None).
    Parameters are drawn from ``generator`` (default: a fresh torch.Generator seeded with 0),
    so equal seeds give equal models. Combinations that do not fit raise ValueError.
    """
    if arch not in ARCHS:
        raise ValueError(f"arch must be one of {', '.join(ARCHS)}, got {arch!r}")
    if form not in FORMS:
        raise ValueError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    n_state_in = _positive_int("n_state_in", n_state_in)
    n_goal_in = _positive_int("n_goal_in", n_goal_in)
    hidden = _positive_int("hidden", hidden)
    n_actions = _positive_int("n_actions", n_actions) if form == "Q" or n_actions is not None else 1
    if arch == "concat":
        if h not in (None, "dot"):
            raise ValueError(
                f"h: the concat architecture has no output function h (it maps [s, g] to the value "
                f"directly); pass h=None (or 'dot', meaning unused), got {h!r}"
            )
        model: UVFA = ConcatUVFA(form, n_state_in, n_goal_in, n_actions, hidden)
    else:
        if h not in HS:
            raise ValueError(f"h must be one of {', '.join(HS)} for arch {arch}, got {h!r}")
        rank = _positive_int("rank", rank)
        if h == "distance" and not (
            isinstance(gamma, (int, float)) and not isinstance(gamma, bool) and 0.0 < gamma < 1.0
        ):
            raise ValueError(f"gamma must lie in (0, 1) for h='distance' (h = gamma ** ||a - b||), got {gamma!r}")
        if arch in ("partially_symmetric", "symmetric") and n_state_in != n_goal_in:
            raise ValueError(
                f"arch {arch} shares layers between phi and psi, so goals must be states with the same "
                f"features (G subset of S): n_state_in = {n_state_in} != n_goal_in = {n_goal_in}"
            )
        if arch == "symmetric" and form == "Q":
            raise ValueError(
                "arch symmetric needs form 'V': with form 'Q' phi embeds (s, a) and psi embeds g, "
                "so they cannot be the same function; use partially_symmetric or two_stream for Q"
            )
        model = _CLASSES[arch](form, h, n_state_in, n_goal_in, n_actions, rank, hidden, float(gamma))
    if generator is None:
        generator = torch.Generator().manual_seed(0)
    return init_(model, generator)


def parameter_groups(model: UVFA) -> dict[str, list[nn.Parameter]]:
    """The parameters of a two-stream model by side: 'shared' (used by phi and psi), 'phi' (state
    side only), 'psi' (goal side only). Each parameter is in exactly one group; for symmetric all
    are 'shared', for two_stream 'shared' is empty. Concat has no sides: ValueError.
    """
    if not isinstance(model, TwoStreamBase):
        raise ValueError(
            f"parameter_groups needs a two-stream architecture ({', '.join(TWO_STREAM_ARCHS)}), "
            f"got {getattr(model, 'arch', type(model).__name__)}"
        )
    phi_ids = {id(p) for p in model.phi.parameters()}
    psi_ids = {id(p) for p in model.psi.parameters()}
    groups: dict[str, list[nn.Parameter]] = {"shared": [], "phi": [], "psi": []}
    for p in model.parameters():
        on_phi, on_psi = id(p) in phi_ids, id(p) in psi_ids
        groups["shared" if on_phi and on_psi else "phi" if on_phi else "psi"].append(p)
    return groups
