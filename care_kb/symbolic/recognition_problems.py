"""Goal-recognition problems for :mod:`care_kb.symbolic.recognition`: from a KB world, or as the
field exchanges them.

The exchange format is Ramírez & Geffner's (their IJCAI 2009 / AAAI 2010 benchmarks, and the
suites built on them), a directory or a ``.tar.bz2`` of one holding:

- ``domain.pddl`` — the domain;
- ``template.pddl`` — the problem, its goal left out as ``<HYPOTHESIS>``
  (``(:goal (and <HYPOTHESIS>))``);
- ``hyps.dat`` — one goal hypothesis a line, its atoms separated by commas:
  ``(on a b), (on b c)``;
- ``obs.dat`` — one observed ground action a line, in the order seen: ``(stack b c)``;
- ``real_hyp.dat`` — the true hypothesis, written as in ``hyps.dat`` (optional).

Names are case-insensitive (unified-planning lowers them; the benchmarks often write
``(STACK B C)``). An archive is unpacked with tarfile's ``data`` filter: no paths outside it.
"""

from __future__ import annotations

import re
import tarfile
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from care_kb.errors import UserError
from care_kb.kb import KnowledgeBase
from care_kb.symbolic.domain import domain
from care_kb.symbolic.facts import object_types, state
from care_kb.symbolic.problem import make_problem, parse_action, parse_goal
from care_kb.symbolic.recognition import Hypothesis, Observation, Recognizer

FILES = ("domain.pddl", "template.pddl", "hyps.dat", "obs.dat")
PLACEHOLDER = "<HYPOTHESIS>"
_ATOM = re.compile(r"\(\s*([^()\s]+)((?:\s+[^()\s]+)*)\s*\)")


# ------------------------------------------------------------------------------ KB worlds
def kb_recognizer(kb: KnowledgeBase, goals: Sequence[str], time_limit: float | None = None) -> Recognizer:
    """A recognizer on the world's state (the KB's facts; geometric atoms assumed to hold, as
    the planner does) over goal hypotheses in PDDL (``(filled bowl water)``, ``(and …)``)."""
    dom = domain()
    objects = object_types(kb)
    problem = make_problem(kb, facts=state(kb))
    em = problem.environment.expression_manager
    hypotheses = []
    for text in goals:
        literals = parse_goal(text, objects, dom)
        atoms = [problem.fluent(lit.fact.predicate)(*(problem.object(a) for a in lit.fact.args))
                 for lit in literals]
        hypotheses.append(Hypothesis(text, tuple(a if lit.positive else em.Not(a)
                                                 for a, lit in zip(atoms, literals, strict=True))))
    return Recognizer(problem, hypotheses, time_limit=time_limit)


def kb_observation(kb: KnowledgeBase, text: str) -> Observation:
    """An observed action of the world's domain, checked as ``care-kb apply`` checks one."""
    action = parse_action(text, object_types(kb), domain())
    return Observation(action.name, tuple(action.args))


def read_goals(path: Path) -> list[str]:
    """A goals file: one hypothesis a line (PDDL), ``#`` comments and blank lines skipped."""
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise UserError(f"--goals {path}: cannot read it ({exc.strerror})") from None
    goals = [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not goals:
        raise UserError(f"--goals {path}: no goal hypotheses in it (one PDDL goal a line)")
    return goals


# ------------------------------------------------------------------------ exchange format
@dataclass(frozen=True)
class ExchangeProblem:
    """One goal-recognition problem of the exchange format, ready to recognize."""

    name: str
    recognizer: Recognizer
    observations: tuple[Observation, ...]
    true_goal: str | None
    """The true hypothesis's text as ``hyps.dat`` writes it (None: not given)."""


def load_exchange(path: Path, time_limit: float | None = None) -> ExchangeProblem:
    """A problem from a directory or a ``.tar.bz2`` of the exchange format."""
    if not path.exists():
        raise UserError(f"--problem {path}: no such file or directory")
    if path.is_dir():
        return _from_directory(path, path.name, time_limit)
    if not tarfile.is_tarfile(path):
        raise UserError(f"--problem {path}: expected a directory or a .tar.bz2 of "
                        f"{', '.join(FILES)} (and real_hyp.dat)")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            with tarfile.open(path) as archive:
                archive.extractall(tmp, filter="data")
        except tarfile.FilterError as exc:
            raise UserError(f"--problem {path}: unsafe member in the archive ({exc})") from None
        except tarfile.TarError as exc:
            raise UserError(f"--problem {path}: not a readable archive ({exc})") from None
        root = _root_of(Path(tmp))
        return _from_directory(root, path.name.split(".")[0], time_limit)


def _root_of(tmp: Path) -> Path:
    """Where the files are: the archive's top, or its single directory."""
    if (tmp / "domain.pddl").exists():
        return tmp
    inner = [p for p in tmp.iterdir() if p.is_dir()]
    return inner[0] if len(inner) == 1 else tmp


def _from_directory(root: Path, name: str, time_limit: float | None) -> ExchangeProblem:
    from unified_planning.io import PDDLReader

    missing = [f for f in FILES if not (root / f).is_file()]
    if missing:
        raise UserError(f"{name}: missing {', '.join(missing)} (expected {', '.join(FILES)}, "
                        "and real_hyp.dat for the true goal)")
    template = (root / "template.pddl").read_text()
    if PLACEHOLDER not in template:
        raise UserError(f"{name}: template.pddl has no {PLACEHOLDER} where the goal goes")
    hyp_lines = [ln.strip() for ln in (root / "hyps.dat").read_text().splitlines() if ln.strip()]
    if not hyp_lines:
        raise UserError(f"{name}: hyps.dat has no hypotheses")
    try:  # the goal left empty: each hypothesis's is set on the parsed problem
        problem = PDDLReader().parse_problem_string((root / "domain.pddl").read_text(),
                                                   template.replace(PLACEHOLDER, ""))
    except Exception as exc:  # the reader raises its own types for bad PDDL
        raise UserError(f"{name}: the domain or template does not parse: {exc}") from None
    hypotheses = [Hypothesis(line, tuple(_expression(problem, atom, f"{name}: hyps.dat line {i}")
                                         for atom in _atoms(line, f"{name}: hyps.dat line {i}")))
                  for i, line in enumerate(hyp_lines, 1)]
    recognizer = Recognizer(problem, hypotheses, time_limit=time_limit)
    observations = []
    for i, line in enumerate((root / "obs.dat").read_text().splitlines(), 1):
        if not line.strip():
            continue
        match = _ATOM.fullmatch(line.strip().lower())
        if match is None:
            raise UserError(f"{name}: obs.dat line {i}: expected one ground action (NAME OBJECT ...), "
                            f"got {line.strip()!r}")
        observations.append(recognizer.observation(match[1], match[2].split()))
    true_goal = None
    if (root / "real_hyp.dat").is_file():
        true_goal = _true_goal((root / "real_hyp.dat").read_text(), hyp_lines, name)
    return ExchangeProblem(name, recognizer, tuple(observations), true_goal)


def _atoms(line: str, where: str) -> list[str]:
    atoms = [a.strip().lower() for a in line.split(",") if a.strip()]
    bad = [a for a in atoms if _ATOM.fullmatch(a) is None]
    if not atoms or bad:
        raise UserError(f"{where}: expected atoms separated by commas, e.g. (on a b), (on b c); "
                        f"got {line!r}")
    return atoms


def _expression(problem: Any, atom: str, where: str) -> Any:
    match = _ATOM.fullmatch(atom)
    assert match is not None
    predicate, args = match[1], match[2].split()
    if not problem.has_fluent(predicate):
        raise UserError(f"{where}: unknown predicate {predicate!r}")
    missing = [a for a in args if not problem.has_object(a)]
    if missing:
        raise UserError(f"{where}: unknown object(s) {', '.join(missing)}")
    return problem.fluent(predicate)(*(problem.object(a) for a in args))


def _true_goal(text: str, hypotheses: Sequence[str], name: str) -> str:
    wanted = set(_atoms(text.strip(), f"{name}: real_hyp.dat"))
    for line in hypotheses:
        if set(_atoms(line, name)) == wanted:
            return line
    raise UserError(f"{name}: real_hyp.dat names no hypothesis of hyps.dat ({text.strip()!r})")
