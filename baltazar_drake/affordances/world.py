"""A Bayesian network as the world an explorer acts in (`baltazar explore --world`).

The explorer sets the roots (the action, the object's features: what it chooses) to one of
their joint settings, by a strategy (`curiosity.choose`), and the world samples every other
variable given them. Trial t's choice comes from the seed, t and the rows before it, and its
outcome from the seed and t: so a run is a function of its seed, and `explore_world` writes
its table row by row (a CSV of the network's variables, state names, with a provenance
sidecar) and resumes a killed run by replaying the rows it holds, checking each.

`kl_to_world` measures a learned network against the world: the KL divergence of the
learned conditional of the other variables from the world's, averaged uniformly over the
roots' settings.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from baltazar_drake.affordances.curiosity import (Curiosity, CuriositySettings, check_strategy,
                                                  choose)
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import Role, Variable, catalogue_role
from baltazar_drake.errors import BaltazarError, repeated
from baltazar_drake.jsonfile import read_json, write_json
from baltazar_drake.trials import (RowAppender, read_records, refuse_resume, replace_table,
                                   sidecar_path)

KIND = "baltazar-drake/world-exploration"
CANDIDATE_LIMIT = 1 << 16        # joint settings of the roots, at most
KL_DENSE_LIMIT = 1 << 21         # joint states summed exactly by kl_to_world, at most
KL_SAMPLES = 20000               # draws of kl_to_world's estimate beyond that


@dataclass(frozen=True)
class World:
    """A network and the variables an explorer sets in it.

    Attributes:
        network: The world's network (its CPDs are the truth).
        roots: The names of the variables the explorer sets, in candidate-column order.

    Raises:
        BaltazarError: No root, a root named twice or not in the network, every variable
            a root, or more than CANDIDATE_LIMIT joint settings of the roots.
    """

    network: BayesNet
    roots: tuple[str, ...]

    def __post_init__(self):
        roots = tuple(self.roots)
        object.__setattr__(self, "roots", roots)
        if not roots:
            raise BaltazarError("name the variables the explorer sets (--roots)")
        twice = repeated(roots)
        if twice:
            raise BaltazarError(f"--roots names {twice[0]} twice")
        for r in roots:
            if r not in self.network.names:
                raise BaltazarError(f"--roots: {r!r} is not a variable of the world; its "
                                    f"variables are {', '.join(self.network.names)}")
        if len(roots) == len(self.network.names):
            raise BaltazarError("every variable of the world is a root: nothing to observe")
        settings = math.prod(self.network.variables[i].cardinality for i in self.root_indices)
        if settings > CANDIDATE_LIMIT:
            raise BaltazarError(f"the roots {', '.join(roots)} have {settings} joint settings;"
                                f" at most {CANDIDATE_LIMIT} candidates")

    @property
    def root_indices(self) -> tuple[int, ...]:
        """The roots' variable indices, in `roots` order."""
        return tuple(self.network.index(r) for r in self.roots)

    @property
    def variables(self) -> tuple[Variable, ...]:
        """The world's variables as a learner takes them: the roots with their catalogue
        role (interventional), the others effects."""
        return tuple(Variable(v.name, v.states, catalogue_role(v.name) if v.name in self.roots
                              else Role.EFFECT) for v in self.network.variables)

    def candidates(self) -> np.ndarray:
        """Every joint setting of the roots: (C, R) state codes, the last root fastest."""
        cards = [self.network.variables[i].cardinality for i in self.root_indices]
        return np.array(list(itertools.product(*map(range, cards))), dtype=np.int64)

    def outcome(self, setting, seed) -> np.ndarray:
        """One trial: the roots set to `setting`, every other variable drawn given them.

        Args:
            setting: The roots' state codes, in `roots` order.
            seed: The trial's seed (anything numpy's default_rng takes).

        Returns:
            The row's state code of every variable of the network.
        """
        given = dict(zip(self.root_indices, (int(c) for c in setting)))
        return self.network.sample(1, seed, given).codes[0]


def explorer_model(world: World, strategy: str, seed: int,
                   settings: CuriositySettings | None = None) -> Curiosity | None:
    """The model a strategy keeps of the rows so far: a Curiosity for "active", None for
    "random" (it keeps none).

    Args:
        world: The world explored.
        strategy: "random" or "active".
        seed: The run's seed (the structure learning's).
        settings: The active strategy's settings; None: the defaults.

    Returns:
        The Curiosity, or None.
    """
    check_strategy(strategy)
    return (Curiosity(world.variables, world.roots, settings, seed)
            if strategy == "active" else None)


def world_trials(world: World, strategy: str, seed: int, trials: int,
                 model: Curiosity | None) -> Iterator[tuple[int, np.ndarray, float]]:
    """The trials of an exploration of `world`, one after the other.

    Trial t's choice draws its ties (or, at random, the choice) from seed [seed, t, 0] and
    the model of the rows before it; the world's outcome from seed [seed, t, 1].

    Args:
        world: The world.
        strategy: "random" or "active" (`curiosity.choose`).
        seed: The run's seed.
        trials: How many trials.
        model: The strategy's model (`explorer_model`), fresh; it observes every row.

    Yields:
        (t, row codes, seconds the choice took).
    """
    candidates = world.candidates()
    for t in range(trials):
        start = time.perf_counter()
        k = choose(strategy, model, candidates, np.random.default_rng([seed, t, 0]))
        seconds = time.perf_counter() - start
        row = world.outcome(candidates[k], [seed, t, 1])
        if model is not None:
            model.observe(row)
        yield t, row, seconds


def world_provenance(world: World, source: str, digest: str, strategy: str, seed: int,
                     trials: int, settings: CuriositySettings) -> dict:
    """The sidecar of a world exploration: what a resumed run must share, and versions."""
    from baltazar_drake import __version__
    return {"kind": KIND, "world": source, "world_sha256": digest, "roots": list(world.roots),
            "strategy": strategy, "seed": int(seed), "trials": int(trials),
            "curiosity": settings.to_json() if strategy == "active" else None,
            "columns": world.network.names,
            "versions": {"baltazar_drake": __version__, "numpy": np.__version__,
                         "python": sys.version.split()[0]}}


def explore_world(world_path: str | Path, roots: Sequence[str], strategy: str, trials: int,
                  seed: int, out: str | Path, resume: bool = False,
                  settings: CuriositySettings | None = None, progress: bool = True) -> dict:
    """`baltazar explore --world`: explores a world given as a network file.

        baltazar explore --world NET.bif --roots A,B --strategy active --trials N --seed S
            --out T.csv [--resume]

    is `explore_world(NET.bif, ["A", "B"], "active", N, S, T.csv, resume=--resume)`. Rows
    are appended as trials end; a resumed run replays the rows `out` holds (each must be
    the one this run gives: same world, roots, strategy, seed and settings) and goes on,
    so it writes the same file as an uninterrupted one.

    Args:
        world_path: The world's network, BIF or XMLBIF (`model.read_network`).
        roots: The variables the strategy sets.
        strategy: "random" or "active".
        trials: The number of trials, at least 1.
        seed: The run's seed.
        out: The table to write (CSV): the network's variables, state names.
        resume: Continue the trials of an interrupted `out`.
        settings: The active strategy's settings; None: CuriositySettings().
        progress: A progress bar on stderr.

    Returns:
        The summary `--json` prints: the paths, world, roots, strategy, seed, trials,
        the rows resumed and run, the choice times (median and largest, ms) and the
        structure relearning time.

    Raises:
        BaltazarError: An unreadable world, a root not in it, an unknown strategy,
            `trials` < 1, `out` existing without `resume`, or a table that is not this
            run's (its line named).
    """
    from tqdm import tqdm
    from baltazar_drake.affordances.model import read_network
    check_strategy(strategy)
    if int(trials) < 1:
        raise BaltazarError(f"--trials must be >= 1, got {trials}")
    settings = settings or CuriositySettings()
    settings.check()
    world_path, out = Path(world_path), Path(out)
    world = World(read_network(world_path, roots), tuple(roots))
    digest = hashlib.sha256(world_path.read_bytes()).hexdigest()
    provenance = world_provenance(world, str(world_path), digest, strategy, seed, trials,
                                  settings)
    kept = _kept_rows(out, world, provenance, resume, trials)
    names = world.network.names
    states = [v.states for v in world.network.variables]
    appender = RowAppender(out, names)
    times, start = [], time.perf_counter()
    model = explorer_model(world, strategy, seed, settings)
    try:
        for t, row, seconds in tqdm(world_trials(world, strategy, seed, trials, model),
                                    total=trials, desc=f"explore {strategy}",
                                    disable=not progress, leave=False, mininterval=0.5):
            times.append(seconds)
            cells = [states[i][c] for i, c in enumerate(row)]
            if t < len(kept):
                line, record = kept[t]
                if record != cells:
                    column = next(i for i, (a, b) in enumerate(zip(record, cells)) if a != b)
                    raise BaltazarError(
                        f"{out}: cannot resume: the row at line {line} is not trial {t} of "
                        f"this run: its {names[column]} is {record[column]!r}, the run gives "
                        f"{cells[column]!r}")
            else:
                if t == len(kept):       # the rows kept are this run's: its provenance
                    write_json(sidecar_path(out), provenance)
                appender.append(cells)
    finally:
        appender.close()
    if len(kept) == trials:
        write_json(sidecar_path(out), provenance)
    return {"out": str(out), "sidecar": str(sidecar_path(out)), "world": str(world_path),
            "roots": list(world.roots), "strategy": strategy, "seed": int(seed),
            "trials": int(trials), "resumed": len(kept), "ran": int(trials) - len(kept),
            "candidates": int(len(world.candidates())),
            "choice_ms_median": 1e3 * statistics.median(times),
            "choice_ms_max": 1e3 * max(times), "wall_sec": time.perf_counter() - start,
            "relearn_sec": sum(model.relearn_seconds) if model is not None else 0.0}


def format_world_summary(summary: dict) -> str:
    """The text of `baltazar explore --world` (without --json).

    Args:
        summary: What `explore_world` returns.

    Returns:
        A few lines: the table, the run, the choice times.
    """
    lines = [f"{summary['trials']} trials of {summary['world']} in {summary['out']} "
             f"({summary['ran']} run now, {summary['resumed']} kept from before)",
             f"  strategy {summary['strategy']}, seed {summary['seed']}, roots "
             f"{', '.join(summary['roots'])} ({summary['candidates']} settings)",
             f"  choosing a trial: median {summary['choice_ms_median']:.1f} ms, at most "
             f"{summary['choice_ms_max']:.1f} ms; structure relearning "
             f"{summary['relearn_sec']:.1f} s in all; {summary['wall_sec']:.1f} s wall",
             f"  provenance: {summary['sidecar']}"]
    return "\n".join(lines)


def _kept_rows(out: Path, world: World, provenance: dict, resume: bool,
               trials: int) -> list[tuple[int, list[str]]]:
    """The rows of an interrupted table to replay (line, cells), checked against this run's
    provenance and the world's states; a torn last line is dropped (rewritten away)."""
    if not out.exists():
        return []
    if not resume:
        raise BaltazarError(f"{out} exists: pass --resume to continue it, or choose another "
                            "--out")
    sidecar = sidecar_path(out)
    previous = read_json(sidecar, "world exploration provenance") if sidecar.is_file() else {}
    for key in ("kind", "world_sha256", "roots", "strategy", "seed", "curiosity"):
        if key in previous and previous[key] != provenance[key]:
            refuse_resume(out, key, previous[key], provenance[key])
    records, torn = read_records(out)
    names = world.network.names
    if not records:
        if torn:
            replace_table(out, names, [])
        return []
    if records[0][1] != names:
        raise BaltazarError(f"{out}: cannot resume: its columns {records[0][1]} are not the "
                            f"world's variables {names}")
    rows = records[1:]
    if len(rows) > trials:
        raise BaltazarError(f"{out}: cannot resume: it has {len(rows)} trials, more than "
                            f"--trials {trials}")
    for line, cells in rows:
        if len(cells) != len(names):
            raise BaltazarError(f"{out}: cannot resume: the row at line {line} has "
                                f"{len(cells)} fields, the world {len(names)} variables")
    if torn:
        replace_table(out, names, [cells for _, cells in rows])
    return rows


# --------------------------------------------------------------------------- measure

def log_conditional(net: BayesNet, free: Sequence[int], index) -> np.ndarray:
    """The sum over the variables `free` of log P(variable | its parents).

    Args:
        net: The network.
        free: The variables (indices) whose CPTs are summed.
        index: `index(v)` -> the state codes of variable v to look up (arrays that
            broadcast: a table's rows, or axes of a grid of joint states).

    Returns:
        The sum, broadcast over the index arrays (0.0 for no variables)."""
    total = 0.0
    with np.errstate(divide="ignore"):
        for i in free:
            total = total + np.log(net.cpts[i])[tuple(index(v) for v in net.parents[i] + (i,))]
    return total


def kl_to_world(world: World, learned: BayesNet, samples: int = KL_SAMPLES,
                seed: int = 0) -> float:
    """KL(world || learned) of the non-root variables given the roots, averaged uniformly
    over the roots' joint settings (nats).

    Exact (a sum over every joint state) up to KL_DENSE_LIMIT joint states; beyond, the
    average log ratio over `samples` draws (roots uniform, the rest from the world).

    Args:
        world: The world (its network is the truth).
        learned: A network of the same variables and states, in the same order.
        samples: The draws of the estimate for a large network.
        seed: Their seed.

    Returns:
        The divergence, a float >= 0 (the estimate may be a little below 0).

    Raises:
        BaltazarError: `learned` has other variables or states.
    """
    net = world.network
    if [(v.name, v.states) for v in learned.variables] != \
            [(v.name, v.states) for v in net.variables]:
        raise BaltazarError("the learned network must have the world's variables and states")
    roots = world.root_indices
    free = [i for i in range(len(net.names)) if i not in roots]
    cards = [int(c) for c in net.cardinalities]
    if math.prod(cards) <= KL_DENSE_LIMIT:
        n = len(cards)

        def index(v):
            shape = [1] * n
            shape[v] = cards[v]
            return np.arange(cards[v]).reshape(shape)

        log_w = log_conditional(net, free, index)
        log_l = log_conditional(learned, free, index)
        p_w = np.exp(log_w)
        terms = np.where(p_w > 0, p_w * (log_w - log_l), 0.0)
        return float(np.broadcast_to(terms, cards).sum() / math.prod(cards[r] for r in roots))
    rng = np.random.default_rng(seed)
    given = {r: rng.integers(cards[r], size=samples) for r in roots}
    codes = net.sample(samples, rng, given).codes
    column = lambda v: codes[:, v]
    return float(np.mean(log_conditional(net, free, column)
                         - log_conditional(learned, free, column)))
