"""A posterior over the feasible candidates, from the history of the user's commands.

Thesis 6.2.2: the closest feasible object is not always the intended one (two cups; a sponge
over a table: wipe it or put the sponge down), and "a weighted history of the user's commands"
should decide. This is that history, as a Bayesian filter on top of the graph's feasibility.

**Likelihood: maximum-entropy cost-to-go** (Dragan & Srinivasa, "A policy-blending formalism for
shared control", IJRR 2013, eq. (5); Javdani, Srinivasa & Bagnell, "Shared autonomy via
hindsight optimization", RSS 2015, §IV). A user heading for goal ``g`` is noisily optimal for a
cost ``C``: ``P(ξ_{S→U} | g) ∝ exp(−β·C(ξ_{S→U}) − β·V_g(U)) / exp(−β·V_g(S))``, with ``V_g`` the
cost-to-go. With path length as the cost, one step's term ``−β·|δ|`` is common to every goal and
cancels in the normalisation, leaving the **progress** the command makes::

    log P(δ_t | g) = β · (V_g(x_t) − V_g(x_t + δ_t)) + const

``V_g`` is the distance between the candidate's interaction points (:mod:`.interaction`: what
the activity's first phase tests — the hand to a cup, the bottle's rim to a pouring frame, the
sponge to the table top) and ``δ_t`` the user's *commanded* displacement after the safety filter
— not the executed one, which the assistance has bent and which would feed the inference its
own guess. Sweeping activities (``care:sweepBand``) count the motion along their surface.

**Arrival.** The progress term reads the command's direction only; its speed says something
too. Max-ent with a quadratic effort (Ziebart's noisy-rational controller; the velocity form of
the same model) gives ``log P(u | g) = −(β/2s)·|u − u*_g|²·dt + const``, ``u*_g`` the command a
person heading for ``g`` gives: about ``s`` (the **cruise** speed) toward it while it is far,
fading as the hand gets there — ``u*_g = s·h_g·dir_g`` with ``h_g = min(1, V_g/r)`` within the
**arrival** radius ``r`` of a point target. Expanded, ``−(β/2s)|u|²`` is common to every goal,
the cross term is ``h_g`` times the progress term above (kept at full weight: the direction
of a slow final approach still counts), and what is left is ``−(β·s/2)·h_g²·dt``: per second,
a goal the hand has reached and lingers at earns up to ``β·s/2`` nats over one it has not. So
a hand held at the bottle while the person's command creeps 1 cm/s sideways (a correction
of a few millimetres the grasp's fixture does not pass, dev trial 5000) stays the bottle's: the
creep is worth ``β·|u|·cos θ`` ≈ 0.9 nats/s toward a cup beside it, the arrival ≈ 3.75; a push
toward that cup at the person's full speed (``|u|·cos θ > s/2``) still wins. Only for point
targets — a grasp, a pouring frame —: a surface is reached by contact and acted on at once
(the put-down lets go), and on a sweep's surface the expected command is the stroke, not
stillness. Each step's arrival evidence is capped so that the candidate's evidence stays
within ``β·L``, the steady state of a straight approach: standing at a goal is as sure a sign
as having moved straight at it, not surer, so a change of mind undoes it as fast.

**Forgetting.** The log-evidence of each candidate is a leaky sum, ``E ← λ·E + β·progress``
with ``λ = exp(−|δ|/L − dt/τ)``: exponential forgetting **per metre commanded** (``L``, default
0.2 m) and, slowly, per second (``τ``, default 30 s). Forgetting by path rather than by time
keeps the belief of a user who holds still — holding still says nothing new about where they
are going, so the assistance should not fade while they pause at the cup — and makes the
steady state independent of speed: a user moving straight at ``g`` settles at
``E_g = β·L·cos θ_g`` (``θ_g`` the angle between the motion and the direction to ``g``), so
two goals ``Δθ`` apart are told apart by ``β·L·(cos θ₁ − cos θ₂)`` whatever the speed, after
about ``L`` of path. The time term only clears a history left for half a minute. Both are
Dragan's trajectory-so-far term over an exponential window instead of the whole trajectory
(``L, τ → ∞`` is their formula).

``L`` trades noise for responsiveness. A person's direction wanders (the operator model's
``direction_noise``); the steady state ``E_g`` sums ``β·progress`` over about the last ``L`` of
path, so its mean ``β·L·cos θ_g`` grows as ``L`` and its spread only as ``√L`` — and a change of
mind takes about ``L`` of path to show. 0.1 m let a noisy person's last 10 cm (a steep stretch
of a wiping glide, a wander toward the bottle on the way to a cup) outvote the approach before
it; 0.2 m (about the length of an approach in the study's scenes) keeps it. The price: a
straight reversal between two goals flips the posterior after ``L·ln 2`` of path, 14 cm instead
of 7 (from the steady states ``±β·L``: ``E_g − E_h = 2βL·(2e^(−s/L) − 1)``); the activity's
own phase shifts still cancel it as soon as the hand leaves its region (issue 8,
docs/bench_inference_accuracy.md).

**Prior.** ``π_g`` from ``care:intentionPrior`` of the candidate's *focus* object (instance,
class, superclasses — nearest first, as every attribute; default 1): a class or an instance may
raise (or lower) the prior of the activities aimed at it. Times a **proximity** factor
``exp(−γ·d_g)``, ``d_g`` the candidate's ranking distance (the thesis's closest-object rule,
softened; ``γ`` = 5 /m: 10 cm nearer is worth 0.5 nats). It is the term Dragan & Srinivasa's
formula keeps when it is not normalised by the start (``exp(−V_g(U))``): it decides while the
history says little — the first steps, a person lining up in front of an object or pausing at
it, two goals in a line — and weighs little against a history that points elsewhere (a straight
approach is worth ``β·L·Δcos θ``, several nats).

**Posterior.** ``p_g = π_g·exp(E_g) / Σ_h π_h·exp(E_h)`` over the *feasible* candidates only:
an infeasible action (the full cup, the cereal bowl for water) has probability exactly 0, and
its evidence still decays, so an action whose geometric precondition flickers keeps its
history. Ties keep the graph's ranking order (nearest first): with no evidence, the
posterior's top is the closest-object rule's choice. A session given goal hypotheses adds a
**plan prior** (:attr:`IntentionPosterior.plan_prior`): the actions that come next on the
plans to the probable goals weigh more (:mod:`care_kb.control.goals`).

Per step: one dict lookup per candidate, a few 3-vector products and one ``exp`` each — no
SPARQL, no allocation beyond the result.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from care_kb.errors import UserError
from care_kb.inference.interaction import InteractionModel
from care_kb.inference.motion import Motion
from care_kb.inference.ranking import Candidate
from care_kb.kb import CARE, KnowledgeBase
from care_kb.symbolic.types import GroundAction

Array = npt.NDArray[np.float64]
Key = tuple[str, tuple[str, ...]]

PRUNE = 1e-9
"""Evidence of an action no longer feasible is dropped once it has decayed below this."""


@dataclass(frozen=True)
class PosteriorParams:
    """``beta`` (1/m): rationality — log-odds gained per metre of progress; ``length`` (m): the
    forgetting length (per metre of commanded hand motion); ``tau`` (s): the forgetting time;
    ``proximity`` (1/m, ≥ 0): the weight of the closest-object prior ``exp(−γ·d)``;
    ``cruise`` (m/s, ≥ 0; 0: off) and ``arrival`` (m): the arrival term's speed of a person
    heading for a goal not yet reached and the radius within which it fades to stillness."""

    beta: float = 150.0
    length: float = 0.2
    tau: float = 30.0
    proximity: float = 5.0
    cruise: float = 0.05
    arrival: float = 0.05

    def __post_init__(self) -> None:
        for name in ("beta", "length", "tau", "arrival"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UserError(f"posterior: {name} expected a finite number > 0, got {value!r}")
        for name in ("proximity", "cruise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UserError(f"posterior: {name} expected a finite number >= 0, got {value!r}")


def key_of(action: GroundAction) -> Key:
    """The cheap identity of an action (hashing a GroundAction hashes all its conditions)."""
    return (action.name, action.args)


@dataclass(frozen=True)
class Belief:
    """The posterior of one step: feasible actions, most probable first, and their probabilities."""

    actions: tuple[GroundAction, ...] = ()
    probabilities: tuple[float, ...] = ()

    @property
    def top(self) -> GroundAction | None:
        return self.actions[0] if self.actions else None

    @property
    def top_probability(self) -> float:
        return self.probabilities[0] if self.probabilities else 0.0

    def probability(self, action: GroundAction | None) -> float:
        """The action's probability; exactly 0 when it is not feasible."""
        if action is None:
            return 0.0
        k = key_of(action)
        for a, p in zip(self.actions, self.probabilities, strict=True):
            if key_of(a) == k:
                return p
        return 0.0

    def items(self, n: int | None = None) -> list[tuple[GroundAction, float]]:
        pairs = list(zip(self.actions, self.probabilities, strict=True))
        return pairs if n is None else pairs[:n]

    def as_dicts(self, n: int | None = None, digits: int = 4) -> list[dict[str, object]]:
        return [{"action": str(a), "p": round(p, digits)} for a, p in self.items(n)]


class ForgettingPosterior:
    """The filter itself, free of geometry: log-evidence per action key with exponential
    forgetting, normalised over the feasible set each step (hand-checkable). ``evidence`` is
    the memory of the commands' progress alone (the controller reads it as net progress toward
    an action before it commits to a grasp); ``arrived`` the arrival term's, kept apart and
    forgotten alike."""

    def __init__(self, params: PosteriorParams | None = None) -> None:
        self.params = params or PosteriorParams()
        self.evidence: dict[Key, float] = {}
        self.arrived: dict[Key, float] = {}

    def reset(self) -> None:
        self.evidence.clear()
        self.arrived.clear()

    def step(
        self,
        keys: Sequence[Key],
        progress: Sequence[float],
        dt: float,
        moved: float = 0.0,
        log_priors: Sequence[float] | None = None,
        arrival: Sequence[float] | None = None,
    ) -> list[float]:
        """Forget (``moved`` metres commanded in ``dt`` seconds), add ``β·progress`` for the
        feasible ``keys`` and their ``arrival`` evidence (nats; each capped so that the key's
        evidence and arrival together do not pass ``β·L``), return their probabilities (in the
        order of ``keys``)."""
        if not (dt >= 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a finite number >= 0, got {dt!r}")
        if not (moved >= 0 and math.isfinite(moved)):
            raise ValueError(f"moved must be a finite distance >= 0, got {moved!r}")
        decay = math.exp(-moved / self.params.length - dt / self.params.tau)
        beta = self.params.beta
        cap = beta * self.params.length
        evidence, arrived = self.evidence, self.arrived
        for memory in (evidence, arrived):
            for k in list(memory):
                v = memory[k] * decay
                if abs(v) < PRUNE:
                    del memory[k]
                else:
                    memory[k] = v
        scores = []
        for i, k in enumerate(keys):
            step = progress[i]
            e = evidence.get(k, 0.0) + (beta * step if math.isfinite(step) else 0.0)
            if e != 0.0:
                evidence[k] = e
            a = arrived.get(k, 0.0)
            if arrival is not None and arrival[i] > 0.0 and e + a < cap:
                a += min(arrival[i], cap - e - a)
                arrived[k] = a
            scores.append(e + a + (log_priors[i] if log_priors is not None else 0.0))
        if not scores:
            return []
        top = max(scores)
        weights = [math.exp(s - top) for s in scores]
        total = sum(weights)
        return [w / total for w in weights]


class IntentionPosterior:
    """The posterior over an engine's candidates: geometry (:class:`InteractionModel`), the
    forgetting filter and the ODB's priors. ``update`` once per control step."""

    def __init__(self, kb: KnowledgeBase, model: InteractionModel,
                 params: PosteriorParams | None = None) -> None:
        self.kb = kb
        self.model = model
        self.filter = ForgettingPosterior(params)
        self._log_prior: dict[str, float] = {}
        self.plan_prior: dict[str, float] = {}
        """Log-weights by action text from a longer-term source (the goal posterior's likely
        next actions, :mod:`care_kb.control.goals`); absent actions get 0."""
        self.belief = Belief()

    @property
    def params(self) -> PosteriorParams:
        return self.filter.params

    def forget(self, names: Iterable[str]) -> None:
        """Class data or instances changed: re-read their priors and frames."""
        names = set(names)
        for name in names:
            self._log_prior.pop(name, None)
        self.model.forget(names)

    def reset(self) -> None:
        self.filter.reset()
        self.model.reset()
        self.belief = Belief()

    def log_prior(self, focus: str) -> float:
        """``log care:intentionPrior`` of the focus object (nearest first; default 1)."""
        value = self._log_prior.get(focus)
        if value is None:
            try:
                prior = float(self.kb.value(focus, CARE.intentionPrior, 1.0))
            except Exception:  # an object without an instance (a content): the default
                prior = 1.0
            if not (math.isfinite(prior) and prior > 0):
                raise UserError(f"{focus}: care:intentionPrior must be a number > 0, got {prior!r}")
            value = self._log_prior[focus] = math.log(prior)
        return value

    def _priors(self, candidates: Sequence[Candidate]) -> list[float]:
        """``log π``: the focus's ``care:intentionPrior``, the proximity term and the plan prior."""
        gamma = self.filter.params.proximity
        plan = self.plan_prior
        return [self.log_prior(c.focus) - (gamma * c.distance if math.isfinite(c.distance) else 0.0)
                + (plan.get(str(c.action), 0.0) if plan else 0.0)
                for c in candidates]

    def _arrival(self, distances: Sequence[float | None], dt: float) -> list[float] | None:
        """Each candidate's arrival evidence this step: ``β·(s/2)·(1 − h²)·dt``, ``h = min(1,
        V/r)`` for a point target ``V`` away (0 for any other target)."""
        p = self.filter.params
        if p.cruise <= 0.0 or dt <= 0.0:
            return None
        rate = p.beta * 0.5 * p.cruise * dt
        out = []
        for d in distances:
            h = 1.0 if d is None or not math.isfinite(d) else min(1.0, d / p.arrival)
            out.append(rate * (1.0 - h * h))
        return out

    def update(self, candidates: Sequence[Candidate], motion: Motion | None, dt: float) -> Belief:
        """One step: the feasible candidates (ranked, nearest first), the commanded motion (None:
        no command — only forgetting), the step's duration."""
        keys = [key_of(c.action) for c in candidates]
        arrival: list[float] | None = None
        if motion is None:
            progress, moved = [0.0] * len(keys), 0.0
        else:
            progress, distances = self.model.scores(candidates, motion)
            moved = math.dist(motion.hand_now, motion.hand_next)
            arrival = self._arrival(distances, dt)
        priors = self._priors(candidates)
        probs = self.filter.step(keys, progress, dt, moved, priors, arrival)
        order = sorted(range(len(candidates)), key=lambda i: -probs[i])  # stable: ties keep ranking
        self.belief = Belief(tuple(candidates[i].action for i in order), tuple(probs[i] for i in order))
        return self.belief

    def belief_of(self, candidates: Sequence[Candidate]) -> Belief:
        """The posterior over ``candidates`` from the evidence so far, without a step."""
        keys = [key_of(c.action) for c in candidates]
        probs = self.filter.step(keys, [0.0] * len(keys), 0.0, 0.0, self._priors(candidates))
        order = sorted(range(len(candidates)), key=lambda i: -probs[i])
        return Belief(tuple(candidates[i].action for i in order), tuple(probs[i] for i in order))
