"""`baltazar reproduce`: the whole chapter on defaults, in one command (§5.4, §5.5).

The stages (STAGES, listed in `reproduce`) run in order; each writes its files into the
report directory and its result, with its settings and wall time, as
`stages/<stage>.json`, so that a rerun reuses every finished stage whose settings, and
the results of the stages it reads (NEEDS), are unchanged (`fresh` redoes them all,
`redo` the named ones and those after them that read them). The exploration appends
trials as they finish and resumes where a killed run stopped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import typing
from pathlib import Path

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.birl import DEFAULT_STEPS as BIRL_STEPS
from baltazar_drake.jsonfile import read_json, write_json

STAGES = ("explore", "discretize", "learn", "controller", "evaluate", "games",
          "demonstrator", "imitation", "fig516", "play", "observe", "active", "curiosity",
          "report")
# What each stage reads from the stages before it.
NEEDS = {"explore": (), "discretize": ("explore",), "learn": ("discretize",),
         "controller": ("discretize",), "evaluate": ("learn",), "games": ("learn",),
         "demonstrator": ("learn",),
         "imitation": ("learn", "controller"), "fig516": ("learn", "controller"),
         "play": ("controller", "imitation"), "observe": ("explore", "discretize"),
         "active": ("learn",), "curiosity": ("discretize", "observe"),
         "report": STAGES[:-1]}
TAP_RIGHT_PROBE = ("big_ball|small_ball", "small_ball|small_ball", "box|small_ball")
DEFAULT_TRIALS = 300
CONTROLLER_TRIALS = 100            # grasps on balls, for Fig. 5.8
DEFAULT_DEMONSTRATIONS = 10        # per action, for the recognition figures
CONVERGENCE_REPEATS = 100          # random subsets per length, for Fig. 5.10
FIG516_TRIALS = 100                # noisy demonstrations per error rate, for Fig. 5.16
# Learning by observation (§5.2.3): own trials, the demonstrator's watched beside them, and
# own trials none of the learners sees.
OBSERVED_OWN = 30
WATCHED = 270
HELD_OUT = 100
ACTIVE_RUNS = 5                    # active learners and random orders per case (issue 21)
# Curious against random exploration (issue 20): runs per strategy (seeds), in each world
# given as a network and in the playground, and each run's trials.
CURIOSITY_SEEDS = 3
CURIOSITY_WORLD_TRIALS = 200
CURIOSITY_TRIALS = 15
CURIOSITY_STEP = 5                 # the playground learners are scored every 5 trials
# The sizes a smaller run may set (a quick check: tests/test_reproduce.py's smoke run);
# a stage's key holds those that differ from the default run's, so that a default run's
# finished stages stay reusable.
SIZES = {"controller": ("controller_trials",), "evaluate": ("convergence_repeats",),
         "games": ("games",), "imitation": ("demo_steps", "birl_steps"),
         "fig516": ("fig516_trials", "birl_steps"), "play": ("play_starts",),
         "observe": ("observed_own", "watched", "held_out"),
         "active": ("active_runs", "birl_steps"),
         "curiosity": ("curiosity_seeds", "curiosity_world_trials", "curiosity_trials")}


@dataclasses.dataclass(frozen=True)
class ReproduceSettings:
    """The settings of a `reproduce` run.

    `out`..`demonstrations` are `baltazar reproduce`'s; the sizes after them default to
    the chapter's run and are made small only for a quick check of every stage.

    Attributes:
        out: The report directory.
        trials: Exploration trials, at least 30 (leave-one-out and X-means need data).
        seed: The random seed of every stage.
        workers: Local processes, at least 1.
        scheduler: A Dask scheduler address to run on; None: local processes.
        demonstrations: Demonstrations per action for the recognition of the
            demonstrator's actions.
        controller_trials: Grasps on balls for the controller optimisation (Fig. 5.8).
        convergence_repeats: Random subsets per length for Fig. 5.10.
        games: The Fig. 5.12 games simulated, by name; None: all four (a-d).
        demo_steps: The steps of each of Demo1 and Demo2 performed; None: all.
        birl_steps: PolicyWalk steps per BIRL chain (Table 5.4, Fig. 5.16).
        fig516_trials: Noisy demonstrations per error rate for Fig. 5.16.
        play_starts: The recycling start states played, by the learned policy and (those
            of TAP_RIGHT_PROBE among them) by the tap-right probe; None: all 15 (and the
            whole probe).
        observed_own: Own trials of the learners by observation (the first of the
            exploration's).
        watched: Demonstrations Baltazar watches (`baltazar watch`) for them.
        held_out: Own trials explored (with seed + 1) for their held-out log-likelihood.
        active_runs: Active learners, and random orders, per case of the active
            demonstration requests.
        curiosity_seeds: Runs of each exploration strategy (curious, random), with seeds
            of their own, in each benchmark world and in the playground.
        curiosity_world_trials: Trials of each run in a benchmark world (a network).
        curiosity_trials: Trials of each run in the simulated playground.

    Raises:
        BaltazarError: `out` exists and is not a directory; `trials` < 30; `workers`,
            `demonstrations` or a size < 1; `games` or `play_starts` not some of their
            choices.
    """

    out: Path
    trials: int = DEFAULT_TRIALS
    seed: int = 0
    workers: int = 2
    scheduler: str | None = None
    demonstrations: int = DEFAULT_DEMONSTRATIONS
    controller_trials: int = CONTROLLER_TRIALS
    convergence_repeats: int = CONVERGENCE_REPEATS
    games: tuple[str, ...] | None = None        # Fig. 5.12 games simulated; None: a-d
    demo_steps: int | None = None               # steps of each of Demo1, Demo2; None: all
    birl_steps: int = BIRL_STEPS                # MCMC steps per BIRL chain (5.4, 5.16)
    fig516_trials: int = FIG516_TRIALS
    # Start states played, by the learned policy and (those of TAP_RIGHT_PROBE among them)
    # by the tap-right probe; None: all 15 (and the whole probe).
    play_starts: tuple[str, ...] | None = None
    observed_own: int = OBSERVED_OWN
    watched: int = WATCHED
    held_out: int = HELD_OUT
    active_runs: int = ACTIVE_RUNS
    curiosity_seeds: int = CURIOSITY_SEEDS
    curiosity_world_trials: int = CURIOSITY_WORLD_TRIALS
    curiosity_trials: int = CURIOSITY_TRIALS

    def __post_init__(self):
        if Path(self.out).exists() and not Path(self.out).is_dir():
            raise BaltazarError(f"--out {self.out}: exists and is not a directory")
        if int(self.trials) < 30:
            raise BaltazarError(f"--trials must be >= 30 (leave-one-out and X-means need "
                                f"data), got {self.trials}")
        if int(self.workers) < 1:
            raise BaltazarError(f"--workers must be >= 1, got {self.workers}")
        if int(self.demonstrations) < 1:
            raise BaltazarError(f"demonstrations must be >= 1 per action, got "
                                f"{self.demonstrations}")
        sizes = ("controller_trials", "convergence_repeats", "birl_steps", "fig516_trials",
                 "observed_own", "watched", "held_out", "active_runs", "curiosity_seeds",
                 "curiosity_trials")
        for name in sizes + (("demo_steps",) if self.demo_steps is not None else ()):
            if int(getattr(self, name)) < 1:
                raise BaltazarError(f"{name} must be >= 1, got {getattr(self, name)}")
        if int(self.curiosity_world_trials) < 10:
            raise BaltazarError(f"curiosity_world_trials must be >= 10 (the world curves' "
                                f"points are every 10 trials), got "
                                f"{self.curiosity_world_trials}")
        if self.games is not None:
            from baltazar_drake.experiments.demonstration import fig_5_12_games
            self._some_of("games", [g.name for g in fig_5_12_games()])
        if self.play_starts is not None:
            from baltazar_drake.experiments.recycling import start_states
            from baltazar_drake.imitation.taskspec import load_task_spec
            self._some_of("play_starts", start_states(load_task_spec("recycling")))

    def _some_of(self, name: str, choices: list[str]) -> None:
        """The setting `name`, a non-empty selection of `choices`, made a tuple."""
        chosen = (getattr(self, name),) if isinstance(getattr(self, name), str) else \
            tuple(getattr(self, name))
        if not chosen or any(x not in choices for x in chosen):
            raise BaltazarError(f"{name} must be some of {choices}, got {list(chosen)}")
        object.__setattr__(self, name, chosen)

    def sizes(self, stage: str) -> dict:
        """The sizes of `stage` (SIZES) this run sets to other than the default run's.

        Args:
            stage: A stage's name (STAGES).

        Returns:
            A dict size name -> value (tuples as lists), empty for a default run.
        """
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        return {name: (list(value) if isinstance(value, tuple) else value)
                for name in SIZES.get(stage, ())
                if (value := getattr(self, name)) != defaults[name]}


class Stages:
    """Runs stages, reusing those already finished with the same settings and inputs."""

    def __init__(self, out: Path, fresh: bool = False, redo: typing.Iterable[str] = (),
                 progress: bool = True):
        self.dir = Path(out) / "stages"
        self.fresh = fresh
        self.redo = set(redo)
        unknown = self.redo - set(STAGES)
        if unknown:
            raise BaltazarError(f"unknown stage(s) {sorted(unknown)}; the stages are "
                                f"{', '.join(STAGES)}")
        self.progress = progress
        self.results: dict[str, dict] = {}
        self.keys: dict[str, str] = {}
        self.walls: dict[str, float] = {}
        self.reused: list[str] = []

    def _key(self, name: str, settings: dict) -> str:
        text = json.dumps({"settings": settings,
                           "inputs": [self.keys[n] for n in NEEDS[name]]}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def restarting(self, name: str, settings: dict) -> bool:
        """Whether the stage will run again from scratch: it finished before, but is to be
        redone or its settings or inputs changed (a stage that never finished resumes)."""
        path = self.dir / f"{name}.json"
        if not path.is_file():
            return False
        return (self.fresh or name in self.redo
                or read_json(path, "stage result").get("key") != self._key(name, settings))

    def run(self, name: str, settings: dict, fn: typing.Callable[[], dict]) -> dict:
        key = self._key(name, settings)
        path = self.dir / f"{name}.json"
        if not self.fresh and name not in self.redo and path.is_file():
            stored = read_json(path, "stage result")
            if stored.get("key") == key:
                self._keep(name, key, stored["result"], stored["wall_sec"])
                self.reused.append(name)
                self._say(f"[{name}] reused ({stored['wall_sec']:.0f} s when it ran)")
                return stored["result"]
        self._say(f"[{name}] running")
        start = time.perf_counter()
        result = fn()
        wall = time.perf_counter() - start
        write_json(path, {"stage": name, "key": key, "settings": settings,
                          "wall_sec": wall, "result": result})
        self._keep(name, key, result, wall)
        self.redo.update(later for later, needs in NEEDS.items() if name in needs)
        self._say(f"[{name}] done in {wall:.0f} s")
        return result

    def _keep(self, name, key, result, wall):
        """The stage's key for those that read it covers its result too, so that a stage
        rerun with another result makes every stage after it stale."""
        content = json.dumps([key, result], sort_keys=True, default=str)
        self.keys[name] = hashlib.sha256(content.encode()).hexdigest()[:16]
        self.results[name], self.walls[name] = result, wall

    def _say(self, text: str) -> None:
        if self.progress:
            import sys
            print(text, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- stages
def _start_table(path: Path, restart: bool) -> Path:
    """A trial table to resume, or to start again when its stage restarts."""
    from baltazar_drake.trials import sidecar_path
    if restart:
        path.unlink(missing_ok=True)
        sidecar_path(path).unlink(missing_ok=True)
    return path


def _explore(s: ReproduceSettings, progress: bool, restart: bool) -> dict:
    from baltazar_drake.experiments.exploration import explore
    raw = _start_table(s.out / "raw.csv", restart)
    summary = explore(s.trials, s.seed, s.workers, raw, resume=True,
                      scheduler=s.scheduler, record_html=s.out / "exploration.html",
                      progress=progress)
    return _relative(s.out, summary)


def _discretize(s: ReproduceSettings) -> dict:
    import pandas as pd
    from baltazar_drake.affordances.discretize import Discretizer, discretize_file
    from baltazar_drake.experiments.figures import plot_clusters
    discretize_file(s.out / "raw.csv", s.out / "discrete.csv", s.out / "discretizer.json",
                    seed=s.seed)
    discretizer = Discretizer.load(s.out / "discretizer.json")
    raw = pd.read_csv(s.out / "raw.csv")
    plot_clusters(raw, discretizer, s.out / "fig-5-7.png", "raw.csv")
    discrete = pd.read_csv(s.out / "discrete.csv")
    states = {v.name: list(v.states) for v in discretizer.variables}
    described = {g.variable.name: g.describe() for g in discretizer.groups}
    return {"states": states,
            "bic": {name: {"visited": d["bic"], "refused": d["bic_refused"]}
                    for name, d in described.items() if d.get("method") == "xmeans"},
            "truth": {"Shape": state_counts(discrete, raw, "Shape", "true_shape"),
                      "Color": state_counts(discrete, raw, "Color", "true_color"),
                      "Size": state_counts(discrete, raw, "Size", "true_size_m")},
            "by_action": {v: state_counts(discrete, raw, v, "action")
                          for v in ("ObjVel", "HandVel", "ObjHandVel", "Contact")}}


def state_counts(discrete, raw, variable: str, column: str) -> dict:
    """{state of `variable` in the discrete table: {value of `column` in the raw table: how
    many trials}} (Fig. 5.7, Table 5.2); the discrete table's rows are the raw table's ok
    trials, in order."""
    import pandas as pd
    ok = raw[raw["status"] == "ok"].reset_index(drop=True)
    table = pd.crosstab(discrete[variable], ok[column])
    return {str(r): {str(c): int(table.loc[r, c]) for c in table.columns}
            for r in table.index}


def _load_model(s: ReproduceSettings):
    from baltazar_drake.affordances.discretize import Discretizer
    from baltazar_drake.affordances.model import AffordanceModel
    return (AffordanceModel.load(s.out / "model.json"),
            Discretizer.load(s.out / "discretizer.json"))


def _learn(s: ReproduceSettings) -> dict:
    from baltazar_drake.affordances.exploration_model import learn_exploration_model
    from baltazar_drake.affordances.inference import InferenceEngine
    from baltazar_drake.experiments.figures import (conditional_table, plot_cpds,
                                                    plot_edge_probabilities, plot_structures)
    model = learn_exploration_model(s.out / "discrete.csv", s.out / "discretizer.json", s.seed)
    model.save(s.out / "model.json")
    model.export(s.out / "model.bif")
    plot_structures(model, s.out / "fig-5-9.png")
    plot_edge_probabilities(model, s.out / "fig-5-9-edges.png")
    engine = InferenceEngine(model.network)
    contact = conditional_table(engine, "Contact", "Size", {"Action": "grasp", "Shape": "box"})
    size = conditional_table(engine, "Size", "ObjVel", {"Action": "tap", "Shape": "ball"})
    plot_cpds([("P(Ct | S, A = grasp, Sh = box)", "contact", "S", contact),
               ("P(S | V, A = tap, Sh = ball)", "size", "V", size)], s.out / "fig-5-11.png")
    return {"edges": model.edge_list(), "structure": model.structure_edges(),
            "method": model.posterior.method,
            "color_edge_probability": model.variable_edge_probability("Color"),
            "fig_5_11a": contact, "fig_5_11b": size}


def _controller(s: ReproduceSettings, progress: bool, restart: bool) -> dict:
    """§5.5.1.1: the action (grasp) and the shape (ball) fixed, the height λ free; the
    network learned from those trials says which heights give a long contact per size."""
    from baltazar_drake.affordances.discretize import Discretizer, read_raw_table
    from baltazar_drake.affordances.exploration_model import with_catalogue_roots
    from baltazar_drake.affordances.inference import InferenceEngine
    from baltazar_drake.affordances.model import learn
    from baltazar_drake.experiments.exploration import explore, make_config
    from baltazar_drake.experiments.figures import (conditional_table,
                                                    plot_controller_optimisation)
    from systems.scenario import DEFAULT_SCENARIO, expand_objects, load_scenario
    balls = [o.resolved_name() for o in expand_objects(load_scenario(DEFAULT_SCENARIO))
             if o.shape == "ball"]
    raw = _start_table(s.out / "controller" / "raw.csv", restart)
    summary = explore(s.controller_trials, s.seed, s.workers, raw, resume=True,
                      scheduler=s.scheduler, progress=progress,
                      config=make_config(objects=balls, actions=("grasp",),
                                         action_lambda_ranges=()))
    discretizer = Discretizer.load(s.out / "discretizer.json")
    data = discretizer.transform(read_raw_table(raw), str(raw))
    data, settings = with_catalogue_roots(
        data.select([n for n in data.names if n not in ("Action", "Shape")]), s.seed)
    model = learn(data, settings, discretizer.to_json())
    model.save(s.out / "controller" / "model.json")
    # A size none of these balls had (Size big: only the big boxes look that big) would
    # show the Dirichlet prior alone; it is left out.
    seen = set(data.to_frame()["Size"])
    heights = {size: table for size, table in conditional_table(
        InferenceEngine(model.network), "Height", "Size", {"Contact": "long"}).items()
        if size in seen}
    plot_controller_optimisation(heights, s.out / "fig-5-8b.png",
                                 f"P(Height | Size, Ct = long): {summary['ok']} grasps on balls")
    return {"trials": summary["ok"], "wall_sec": summary["wall_sec"],
            "edges": model.edge_list(), "structure": model.structure_edges(),
            "height_contact_probability": model.edge_probability("Height", "Contact"),
            "fig_5_8b": heights}


def _evaluate(s: ReproduceSettings, progress: bool) -> dict:
    from baltazar_drake.affordances.evaluation import convergence, leave_one_out_each
    from baltazar_drake.affordances.exploration_model import exploration_dataset
    from baltazar_drake.experiments.figures import plot_convergence
    data, settings = exploration_dataset(s.out / "discrete.csv",
                                         s.out / "discretizer.json", s.seed)
    common = dict(settings=settings, workers=s.workers, scheduler=s.scheduler,
                  progress=progress)
    with_contact, without_contact = leave_one_out_each(data, [(), ("Contact",)], "Action",
                                                       **common)
    curve = convergence(data, repeats=s.convergence_repeats, seed=s.seed, **common)
    plot_convergence(curve, s.out / "fig-5-10.png")
    return {"loo_with_contact": with_contact, "loo_without_contact": without_contact,
            "convergence": curve}


def _games(s: ReproduceSettings, progress: bool) -> dict:
    from baltazar_drake.experiments.demonstration import (fig_5_12_games,
                                                          interaction_games_in_simulation)
    from baltazar_drake.imitation.games import interaction_games
    model, discretizer = _load_model(s)
    games = [g for g in fig_5_12_games() if s.games is None or g.name in s.games]
    return {"network": interaction_games(model.network),
            "simulation": interaction_games_in_simulation(
                model, discretizer, games=games, workers=s.workers, scheduler=s.scheduler,
                progress=progress)}


def _demonstrator(s: ReproduceSettings, progress: bool) -> dict:
    from baltazar_drake.experiments.demonstration import demonstrator_recognition
    model, discretizer = _load_model(s)
    result = demonstrator_recognition(model, discretizer, s.demonstrations, seed=s.seed,
                                      workers=s.workers, scheduler=s.scheduler,
                                      progress=progress)
    return result


def task_mdp(s: ReproduceSettings, controller: dict):
    """The recycling game's MDP, each action conditioned on the height λ the game performs
    it with: the grasp at the controller optimisation's height (Fig. 5.8b), tap and touch at
    PolicySystem's. A network where Height has an edge then models the grasp the robot
    makes, not one averaged over the heights the exploration drew."""
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    from baltazar_drake.imitation.policy_execution import height_parameters
    model, discretizer = _load_model(s)
    spec = load_task_spec("recycling")
    return build_task_mdp(spec, model.network, height_parameters(
        spec, grasp_heights(controller, discretizer), discretizer))


def _imitation(s: ReproduceSettings, controller: dict, progress: bool) -> dict:
    from baltazar_drake.experiments.recycling_demos import recycling_demonstrations
    model, discretizer = _load_model(s)
    return _relative(s.out, recycling_demonstrations(
        model, discretizer, s.out / "demos", seed=s.seed, workers=s.workers,
        scheduler=s.scheduler, limit=s.demo_steps, birl_steps=s.birl_steps,
        progress=progress, mdp=task_mdp(s, controller)))


def _fig516(s: ReproduceSettings, controller: dict) -> dict:
    from baltazar_drake.experiments.figures import plot_figure_5_16
    from baltazar_drake.imitation.chapter import figure_5_16
    figure = figure_5_16(task_mdp(s, controller), trials=s.fig516_trials, seed=s.seed,
                         steps=s.birl_steps, workers=s.workers, scheduler=s.scheduler)
    plot_figure_5_16(figure, s.out / "fig-5-16.png")
    figure["figure"] = str(s.out / "fig-5-16.png")
    return _relative(s.out, figure)


def learned_policies(imitation: dict) -> tuple[dict, dict]:
    """Demo1's and Demo2's policies BIRL learned from the recognised demonstrations."""
    rows = imitation["table54"]["rows"]
    return ({r["state"]: r["learned1"] for r in rows},
            {r["state"]: r["learned2"] for r in rows})


def grasp_heights(controller: dict, discretizer) -> dict:
    """(grasp, kind) -> λ: the most probable height given a long contact for the kind's
    size (Fig. 5.8b, the controller optimisation), the centre of its bin."""
    from baltazar_drake.imitation.taskspec import load_task_spec
    spec = load_task_spec("recycling")
    grid = discretizer.group("Height")
    heights = {}
    for kind, features in spec.objects.items():
        table = controller["fig_5_8b"].get(features.get("Size"))
        if table:
            k = grid.variable.code(max(table, key=table.get))
            heights[("grasp", kind)] = float((grid.edges[k] + grid.edges[k + 1]) / 2)
    return heights


def _observe(s: ReproduceSettings, progress: bool, restart: bool) -> dict:
    from baltazar_drake.affordances.discretize import Discretizer, read_raw_table
    from baltazar_drake.affordances.exploration_model import exploration_dataset
    from baltazar_drake.experiments.exploration import explore
    from baltazar_drake.experiments.figures import plot_watching
    from baltazar_drake.experiments.watching import (learning_by_observation, watch,
                                                     watched_actions)
    common = dict(resume=True, scheduler=s.scheduler, progress=progress)
    watched_csv = _start_table(s.out / "watched.csv", restart)
    held_out_csv = _start_table(s.out / "held-out.csv", restart)
    watching = watch(s.watched, s.seed, s.workers, watched_csv, **common)
    held = explore(s.held_out, s.seed + 1, s.workers, held_out_csv, **common)
    discretizer = Discretizer.load(s.out / "discretizer.json")
    own, settings = exploration_dataset(s.out / "discrete.csv", discretizer, s.seed)
    watched = discretizer.transform(read_raw_table(watched_csv), "watched.csv",
                                    allow_missing=True)
    held_out = discretizer.transform(read_raw_table(held_out_csv), "held-out.csv")
    result = learning_by_observation(own, watched, held_out, settings, s.observed_own,
                                     watched_actions(watched_csv, s.seed), s.workers,
                                     s.scheduler, progress)
    plot_watching(result, s.out / "fig-observation.png")
    return {**result, "watch": _relative(s.out, watching),
            "held_out_table": _relative(s.out, held)}


def _active(s: ReproduceSettings) -> dict:
    from baltazar_drake.experiments.figures import plot_active_learning
    from baltazar_drake.imitation.active import active_learning_experiments
    model, _ = _load_model(s)
    result = active_learning_experiments(model.network, runs=s.active_runs,
                                         random_orders=s.active_runs, seed=s.seed,
                                         steps=s.birl_steps)
    plot_active_learning(result, s.out / "fig-active.png")
    return result


def curiosity_seeds(s: ReproduceSettings) -> tuple[range, range]:
    """The seeds of the curiosity stage's runs: in the worlds the run's seed and those
    after it; in the playground from seed + 2 on, since seed + 1 is the held-out table's
    exploration (a random run with its seed would learn from the held-out trials)."""
    n = int(s.curiosity_seeds)
    return range(s.seed, s.seed + n), range(s.seed + 2, s.seed + 2 + n)


def curve_points(trials: int, step: int = CURIOSITY_STEP) -> list[int]:
    """The lengths a playground run's learners are scored at: every `step` trials, and the
    last."""
    return sorted(set(range(step, trials, step)) | {int(trials)})


def _curiosity(s: ReproduceSettings, progress: bool, restart: bool) -> dict:
    from baltazar_drake.affordances.curiosity import STRATEGIES
    from baltazar_drake.experiments.curiosity import curiosity_curves
    from baltazar_drake.experiments.figures import plot_curiosity
    worlds, playground = curiosity_seeds(s)
    tables = s.out / "curiosity"
    for strategy in STRATEGIES:       # the playground runs resume unless the stage restarts
        for seed in playground:
            _start_table(tables / f"{strategy}-{seed}.csv", restart)
    result = curiosity_curves(tables, s.out / "held-out.csv", s.out / "discretizer.json",
                              seeds=worlds, world_trials=s.curiosity_world_trials,
                              playground_trials=s.curiosity_trials,
                              playground_seeds=playground,
                              playground_points=curve_points(s.curiosity_trials),
                              workers=s.workers, progress=progress)
    plot_curiosity(result, s.out / "fig-curiosity.png")
    return _relative(s.out, result)


def _play(s: ReproduceSettings, imitation: dict, controller: dict, progress: bool) -> dict:
    from baltazar_drake.experiments.recycling import play_recycling
    model, discretizer = _load_model(s)
    policy, _ = learned_policies(imitation)
    heights = grasp_heights(controller, discretizer)
    common = dict(discretizer=discretizer, model=model, seed=s.seed, workers=s.workers,
                  scheduler=s.scheduler, progress=progress, heights=heights)
    result = play_recycling(policy, starts=s.play_starts,
                            record_html=s.out / "recycling.html", **common)
    # The chapter's caveat: a ball tapped on the right while an object lies on the left.
    probe = {**policy, **{start: "TpR" for start in TAP_RIGHT_PROBE}}
    probed = [x for x in TAP_RIGHT_PROBE if s.play_starts is None or x in s.play_starts]
    result["tap_right_probe"] = play_recycling(probe, starts=probed, **common)
    return _relative(s.out, result)


def _relative(out: Path, value):
    """Paths under `out` written relative to it (the report directory moves as a whole)."""
    if isinstance(value, dict):
        return {k: _relative(out, v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_relative(out, v) for v in value]
    if isinstance(value, Path) or (isinstance(value, str) and value.startswith(str(out))):
        try:
            return str(Path(value).relative_to(out))
        except ValueError:
            return str(value)
    return value


# --------------------------------------------------------------------------- headline
def headline(results: dict[str, dict], walls: dict[str, float], trials: int) -> dict:
    """results.json: the headline figures under the keys the issue names."""
    demo1, demo2 = learned_policies(results["imitation"])
    fig516 = results["fig516"]
    return {
        "loo_accuracy_with_contact": results["evaluate"]["loo_with_contact"]["accuracy"],
        "loo_accuracy_without_contact":
            results["evaluate"]["loo_without_contact"]["accuracy"],
        "color_edge_probability": results["learn"]["color_edge_probability"],
        "table54_demo1_policy": demo1,
        "table54_demo2_policy": demo2,
        "fig516": {f"{rate:g}": wrong for rate, wrong in
                   zip(fig516["error_rates"], fig516["wrong_percent"])},
        "recycling_cleared": results["play"]["recycling_cleared"],
        "demonstrator_recognition": results["demonstrator"]["demonstrator_recognition"],
        "trials": trials,
        "wall_seconds": sum(walls.values()),
    }


def reproduce(settings: ReproduceSettings, fresh: bool = False, redo=(),
              progress: bool = True) -> dict:
    """`baltazar reproduce`: every stage, in order; returns the headline (results.json).

    The stages write into `settings.out`:

    - explore: exploration in simulation (Fig. 5.6): raw.csv, exploration.html, eye views
    - discretize: X-means categories (Fig. 5.7, Table 5.2): discrete.csv, discretizer.json
    - learn: the affordance network (Fig. 5.9, Fig. 5.11): model.json
    - controller: grasps on balls over the whole λ range, P(Height | long contact, Size)
      (§5.5.1.1, Fig. 5.8)
    - evaluate: leave-one-out recognition with and without contact; Fig. 5.10
    - games: the interaction games (Table 5.3, Fig. 5.12), from the network and played in
      simulation against the demonstrator
    - demonstrator: recognition of the demonstrator's actions (§5.3.3)
    - imitation: Table 5.4: Demo1 and Demo2 by the demonstrator, recognised, learned by
      BIRL on `task_mdp` (each action at the game's height)
    - fig516: Fig. 5.16: wrong actions vs recognition errors, on the same MDP
    - play: the recycling game from the 15 start states with Demo1's policy (Fig. 5.15),
      grasping at the controller stage's best height
    - observe: learning by observation (§5.2.3): Baltazar watches the demonstrator
      (watched.csv: no action, no contact), and learners from its own first trials, those
      and the watched ones, and as many own trials are compared (held-out.csv: own trials
      none of them sees): fig-observation.png
    - active: demonstrations asked where BIRL expects the most, against random orders, on
      the recycling game of this run's network and a small grid, with and without 15%
      recognition errors: fig-active.png
    - curiosity: curious against random exploration (issue 20): the learning curves of
      each over `curiosity_seeds` runs, in the benchmark worlds (KL to the world) and in
      the playground (curiosity/*.csv: recognition, and the log-likelihood of the observe
      stage's held-out.csv): fig-curiosity.png
    - report: index.html and results.json (the headline figures)

    Args:
        settings: The run's settings.
        fresh: Redo every stage, reusing none.
        redo: Stages (names of STAGES) to redo, with those after them that read them.
        progress: Progress bars and stage messages on stderr.

    Returns:
        The headline figures, a dict as written to results.json: leave-one-out accuracy
        with and without contact, the Color edge probability, the Table 5.4 policies, the
        Fig. 5.16 errors per rate, the recycling start states cleared, the demonstrator
        recognition, the number of trials and the wall time.

    Raises:
        BaltazarError: An unknown stage in `redo`, or a stage's own error.
    """
    from baltazar_drake.executor import shared_processes
    s = settings
    s.out.mkdir(parents=True, exist_ok=True)
    stages = Stages(s.out, fresh, redo, progress)
    # One pool of local processes for every stage: each worker starts (imports) once and
    # keeps the scenes it built for the later stages on the same scene.
    with shared_processes(s.workers):
        return _run_stages(s, stages, progress)


def _run_stages(s: ReproduceSettings, stages: Stages, progress: bool) -> dict:
    """`reproduce`'s stages, in order, on `stages`; returns the headline."""
    from baltazar_drake.experiments.report import write_report
    common = {"seed": s.seed}
    explore_settings = {**common, "trials": s.trials}
    restart = stages.restarting("explore", explore_settings)
    stages.run("explore", explore_settings, lambda: _explore(s, progress, restart))
    stages.run("discretize", common, lambda: _discretize(s))
    stages.run("learn", common, lambda: _learn(s))
    controller_settings = {**common, **s.sizes("controller")}
    restart = stages.restarting("controller", controller_settings)
    controller = stages.run("controller", controller_settings,
                            lambda: _controller(s, progress, restart))
    stages.run("evaluate", {**common, **s.sizes("evaluate")}, lambda: _evaluate(s, progress))
    stages.run("games", {**common, **s.sizes("games")}, lambda: _games(s, progress))
    stages.run("demonstrator", {**common, "per_action": s.demonstrations},
               lambda: _demonstrator(s, progress))
    imitation = stages.run("imitation", {**common, **s.sizes("imitation")},
                           lambda: _imitation(s, controller, progress))
    stages.run("fig516", {**common, **s.sizes("fig516")}, lambda: _fig516(s, controller))
    stages.run("play", {**common, **s.sizes("play")},
               lambda: _play(s, imitation, controller, progress))
    # The chapter's figures are written now, so that they stand should a later stage
    # (beyond the chapter) not finish; the report stage rewrites them with the wall time.
    write_json(s.out / "results.json", headline(stages.results, stages.walls, s.trials))
    observe_settings = {**common, **explore_settings, **s.sizes("observe")}
    restart = stages.restarting("observe", observe_settings)
    stages.run("observe", observe_settings, lambda: _observe(s, progress, restart))
    stages.run("active", {**common, **s.sizes("active")}, lambda: _active(s))
    curiosity_settings = {**common, **s.sizes("curiosity")}
    restart = stages.restarting("curiosity", curiosity_settings)
    stages.run("curiosity", curiosity_settings, lambda: _curiosity(s, progress, restart))

    def report():
        walls = {k: v for k, v in stages.walls.items() if k != "report"}
        result = headline(stages.results, walls, s.trials)
        write_json(s.out / "results.json", result)
        write_report(s.out, stages.results, result, walls)
        return result

    # The report is cheap and always rewritten, so that it shows the stages' latest.
    stages.redo.add("report")
    return stages.run("report", common, report)
