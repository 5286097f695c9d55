"""The `baltazar` command. Every subcommand takes --json (one JSON object on stdout) and
--seed; heavy modules are imported inside the subcommands so that `--help` is instant."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Callable

from baltazar_drake.arguments import (input_file, integers, names, names_among,
                                      nonnegative_int, output_file, output_folder,
                                      positive_float, positive_int, scheduler_address,
                                      share)
from baltazar_drake.errors import BaltazarError, repeated


# --------------------------------------------------------------------------- helpers

def _emit(args, result: dict, text: Callable[[dict], str]) -> None:
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(text(result))


def _roots(args, names) -> list[str]:
    from baltazar_drake.affordances.variables import default_roots, parse_names
    return parse_names(args.roots) if args.roots is not None else default_roots(names)


def _load_discrete(args, missing: bool = False):
    """The discrete table; with --discretizer its states are the discretizer's (so a state
    that no row shows still exists) and the discretizer goes into the model file; with
    --states, the states a network file or the catalogue declares."""
    from baltazar_drake.affordances.variables import load_table
    discretizer = getattr(args, "discretizer", None)
    if discretizer and args.states:
        raise BaltazarError("--discretizer fixes every variable's states: drop --states")
    if discretizer:
        from baltazar_drake.affordances.discretize import Discretizer
        disc = Discretizer.load(discretizer)
        data = load_table(args.table, variables=disc.variables, allow_missing=missing)
        args.discretizer_json = disc.to_json()
    else:
        states = None
        if args.states:
            from baltazar_drake.affordances.model import declared_states
            states = declared_states(args.states)
        data = load_table(args.table, allow_missing=missing, states=states)
    return data.with_roles(_roots(args, data.names))


def _settings(args, data):
    from baltazar_drake.affordances.model import LearnSettings, parse_edges
    return LearnSettings(method=args.method, samples=args.samples, burn_in=args.burn_in,
                         chains=args.chains, seconds=args.seconds,
                         candidates=args.candidates or LearnSettings.candidates,
                         ess=args.ess, seed=args.seed, choose=args.choose,
                         roots=tuple(v.name for v in data.variables if v.role.interventional),
                         forbidden=parse_edges(args.forbid), required=parse_edges(args.require),
                         max_indegree=args.max_indegree)


def _format_table(rows: list[list], header: list[str]) -> str:
    cells = [header] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in cells)


# --------------------------------------------------------------------------- subcommands

def cmd_learn(args) -> None:
    from baltazar_drake.affordances.model import learn
    data = _load_discrete(args, missing=True)
    model = learn(data, _settings(args, data), getattr(args, "discretizer_json", None),
                  workers=args.workers)
    if args.out:
        model.save(args.out)
    for path in args.export or []:
        model.export(path)
    if args.plot:
        from baltazar_drake.experiments.figures import plot_structures
        plot_structures(model, args.plot)
    result = {"edges": model.edge_list(), "structure": model.structure_edges(),
              "method": model.posterior.method, "roots": list(model.settings.roots or ()),
              "top_structures": model.top_structures(3),
              "diagnostics": model.posterior.diagnostics, "rows": data.n_rows,
              "model": args.out, "plot": args.plot}

    warning = _convergence_warning(result["diagnostics"])
    if warning:
        print(f"baltazar learn: warning: {warning}", file=sys.stderr)

    def text(r):
        lines = [f"learned from {data.n_rows} trials of {args.table} ({r['method']}; roots "
                 f"{', '.join(r['roots']) or 'none'})", "", "chosen structure:"]
        lines += [f"  {a} -> {b}" for a, b in r["structure"]]
        lines += ["", "edge posterior probabilities:"]
        lines += [f"  {e['from']:>12} -> {e['to']:<12} {e['probability']:.3f}"
                  for e in r["edges"] if e["probability"] >= 0.01]
        unlinked = [n for n in data.names if model.variable_edge_probability(n) < 0.05]
        if unlinked:
            lines += ["", "no edge (P < 0.05): " + ", ".join(unlinked)]
        if args.out:
            lines += ["", f"model written to {args.out}"]
        return "\n".join(lines)
    _emit(args, result, text)


def _convergence_warning(diagnostics: dict) -> str | None:
    """What is wrong with an MCMC run that has not converged (None if it has, or exact)."""
    if diagnostics.get("converged", True):
        return None
    rhat, ess = diagnostics["max_edge_rhat"], diagnostics["min_edge_ess"]
    return (f"the MCMC chains have not converged (largest edge R-hat "
            f"{'infinite' if rhat is None else f'{rhat:.2f}'}, want <= 1.1; smallest "
            f"effective sample size {ess:.0f}, want >= 100; chains disagree on an edge by "
            f"{diagnostics['max_edge_disagreement_between_chains']:.2f}): run more --samples "
            "or --seconds, or --method exact when the roots leave few free variables")


def _parse_assignments(text: str | None, what: str) -> dict[str, str]:
    from baltazar_drake.affordances.variables import parse_pairs
    pairs = parse_pairs(text, "=", what, "VARIABLE=state")
    twice = repeated(name for name, _ in pairs)
    if twice:
        raise BaltazarError(f"{what} gives {', '.join(twice)} more than once: "
                            f"{text!r}")
    return dict(pairs)


def _parse_soft(text: str | None) -> dict[str, list[float]]:
    """`V=0.2:0.8,W=...` -> likelihood vectors."""
    out = {}
    for name, values in _parse_assignments(text, "soft evidence").items():
        try:
            out[name] = [float(x) for x in values.split(":")]
        except ValueError:
            raise BaltazarError(f"soft evidence {name}={values!r}: use numbers joined by ':' "
                                "(one per state)") from None
    return out


def cmd_query(args) -> None:
    from baltazar_drake.affordances.inference import InferenceEngine
    from baltazar_drake.affordances.model import AffordanceModel
    from baltazar_drake.affordances.variables import parse_names
    model = AffordanceModel.load(args.model)
    targets = parse_names(args.target)
    if not targets:
        raise BaltazarError("--target names at least one variable")
    if args.table:
        if args.evidence or args.soft:
            raise BaltazarError("--table gives the evidence row by row: drop --evidence "
                                "and --soft")
        from baltazar_drake.affordances.queries import query_table
        from baltazar_drake.affordances.variables import read_frame
        answers = query_table(model.network, targets, read_frame(args.table), args.table)
        result = {"target": ",".join(targets),
                  "rows": [{"distribution": d.to_dict()} for d in answers]}
        _emit(args, result, lambda r: "\n".join(
            f"row {k + 1}: " + ", ".join(f"{s} {p:.3f}" for s, p in row["distribution"].items())
            for k, row in enumerate(r["rows"])))
        return
    evidence = _parse_assignments(args.evidence, "evidence")
    dist = InferenceEngine(model.network).query(targets, evidence, _parse_soft(args.soft))
    result = {"targets": targets, "evidence": evidence, "distribution": dist.to_dict()}
    _emit(args, result, lambda r: "P(" + ",".join(targets) + (" | " + ", ".join(
        f"{k}={v}" for k, v in evidence.items()) if evidence else "") + ")\n" + "\n".join(
        f"  {s:<24} {p:.4f}" for s, p in r["distribution"].items()))


def cmd_evaluate(args) -> None:
    from baltazar_drake.affordances.evaluation import convergence, leave_one_out
    from baltazar_drake.affordances.variables import parse_names
    data = _load_discrete(args)
    settings = _settings(args, data)
    if args.kind == "loo":
        r = leave_one_out(data, args.target, parse_names(args.hide), settings, args.workers,
                          args.scheduler)
        _emit(args, r, lambda r: (
            f"leave-one-out recognition of {r['target']} ({r['n']} folds, hidden: "
            f"{', '.join(r['hidden']) or 'none'}): accuracy {100 * r['accuracy']:.1f}%\n" +
            _format_table([[s] + row for s, row in zip(r["states"], r["confusion"])],
                          ["true \\ predicted"] + r["states"])))
    else:
        lengths = [int(x) for x in parse_names(args.lengths)] if args.lengths else None
        r = convergence(data, lengths, args.repeats, settings, args.seed, args.workers,
                        args.scheduler)
        if args.plot:
            from baltazar_drake.experiments.figures import plot_convergence
            plot_convergence(r, args.plot)
            r["plot"] = args.plot
        r_out = {k: v for k, v in r.items() if k != "log_likelihoods"} if not args.json else r
        _emit(args, r_out, lambda r: _format_table(
            [[L, f"{m:.2f}", f"{v:.2f}"] for L, m, v in zip(
                r["lengths"], r["mean_log_likelihood"], r["variance_log_likelihood"])],
            ["trials", "mean log P(D|G)", "variance"]))


def cmd_discretize(args) -> None:
    from baltazar_drake.affordances.discretize import discretize_file
    r = discretize_file(args.raw, args.out, args.model, seed=args.seed,
                        allow_missing=args.allow_missing)

    def text(r):
        lines = [f"{r['ok_rows']} of the {r['rows']} trials of {r['raw']} discretized "
                 f"(seed {r['seed']}):"]
        lines += [f"  {name:<11} {v['method']:<12} " + ", ".join(
            f"{state} {n}" for state, n in v["counts"].items())
            for name, v in r["variables"].items()]
        lines += [f"discrete table written to {r['out']}, discretizer to {r['model']}"]
        return "\n".join(lines)
    _emit(args, r, text)


def _network(path):
    from baltazar_drake.affordances.model import AffordanceModel
    return AffordanceModel.load(path).network


def cmd_task(args) -> None:
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    spec = load_task_spec(args.spec or args.name)
    mdp = build_task_mdp(spec, _network(args.model))
    mdp.save(args.out)
    result = {"task": args.name, "out": args.out, "states": list(mdp.states),
              "actions": list(mdp.actions), "gamma": mdp.gamma}
    _emit(args, result, lambda r: f"{r['task']}: {len(r['states'])} states, actions "
          f"{' '.join(r['actions'])}, gamma {r['gamma']}; MDP written to {r['out']}")


def cmd_imitate(args) -> None:
    from baltazar_drake.imitation.birl import birl
    from baltazar_drake.imitation.mdp import MDP, load_demonstration
    mdp = MDP.load(args.mdp)
    demo = load_demonstration(args.demo, mdp)
    if args.ask is not None:
        from baltazar_drake.imitation.active import (Belief, action_entropy, ask_states,
                                                     check_ask_count)
        check_ask_count(args.ask, mdp.n_states, "--ask")       # before BIRL's work
    result = birl(mdp, demo, eta=args.eta, steps=args.steps, seed=args.seed,
                  chains=args.chains)
    out = result.to_json(mdp)
    if args.ask is not None:
        value = Belief.posterior(mdp, result).informativeness(
            args.ask_measure, range(mdp.n_states), args.eta)
        out["ask"] = [mdp.states[x] for x in ask_states(value, demo.states, args.ask,
                                                        args.seed)]
        out["ask_measure"] = args.ask_measure
        out["ask_value"] = dict(zip(mdp.states, value.tolist()))
        out["entropy"] = dict(zip(mdp.states, action_entropy(result.action_frequency).tolist()))
    if args.out:
        from baltazar_drake.jsonfile import write_json
        write_json(args.out, out)

    def text(r):
        lines = [result.format(mdp)]
        if "ask" in r:
            what = {"loss": "expected fewer wrong states",
                    "entropy": "entropy of the optimal action"}[r["ask_measure"]]
            lines.append(f"ask next ({len(r['ask'])}, most informative first; {what}): "
                         + (", ".join(f"{s} {r['ask_value'][s]:.2f}" for s in r["ask"])
                            or "none"))
        return "\n".join(lines)
    _emit(args, out, text)


def cmd_games(args) -> None:
    from baltazar_drake.imitation.games import format_games, interaction_games, load_games_spec
    spec = load_games_spec(args.spec) if args.spec else None
    results = interaction_games(_network(args.model), spec)
    _emit(args, {"games": results}, lambda r: format_games(r["games"]))


def cmd_imitation_experiments(args) -> None:
    from baltazar_drake.imitation.chapter import (
        figure_5_16, format_figure_5_16, format_table_5_4, table_5_4)
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    mdp = build_task_mdp(load_task_spec("recycling"), _network(args.model))
    table = table_5_4(mdp, seed=args.seed)
    figure = figure_5_16(mdp, trials=args.trials, seed=args.seed, workers=args.workers,
                         scheduler=args.scheduler)
    if args.plot:
        from baltazar_drake.experiments.figures import plot_figure_5_16
        plot_figure_5_16(figure, args.plot)
        figure["figure"] = str(args.plot)
    _emit(args, {"table54": table, "fig516": figure},
          lambda r: format_table_5_4(r["table54"]) + "\n\n" + format_figure_5_16(r["fig516"]))


def cmd_imitate_demos(args) -> None:
    from baltazar_drake.affordances.discretize import Discretizer
    from baltazar_drake.affordances.model import AffordanceModel
    from baltazar_drake.experiments.recycling_demos import (
        format_recycling_demonstrations, recycling_demonstrations)
    from baltazar_drake.jsonfile import write_json
    model = AffordanceModel.load(args.model)
    discretizer = Discretizer.load(args.discretizer) if args.discretizer else None
    result = recycling_demonstrations(
        model, discretizer, args.out, seed=args.seed, workers=args.workers,
        scheduler=args.scheduler, limit=args.limit, eta=args.eta, birl_steps=args.steps,
        chains=args.chains)
    result["out"] = str(Path(args.out) / "recycling-demos.json")
    write_json(result["out"], result)
    _emit(args, result, lambda r: format_recycling_demonstrations(r)
          + f"\nresult written to {r['out']}")


def cmd_teach(args) -> None:
    from baltazar_drake.affordances.model import AffordanceModel
    from baltazar_drake.experiments.recycling import load_policy
    from baltazar_drake.experiments.teaching import format_teach, teach
    from baltazar_drake.imitation.taskspec import load_task_spec
    model = AffordanceModel.load(args.model)
    teacher = load_policy(args.teacher, load_task_spec("recycling"))
    discretizer = None
    if args.discretizer:
        from baltazar_drake.affordances.discretize import Discretizer
        discretizer = Discretizer.load(args.discretizer)
    meshcat = _meshcat(args)
    result = teach(model, teacher, args.out, budget=args.budget, strategy=args.strategy,
                   seed=args.seed, confidence=args.confidence, measure=args.measure,
                   discretizer=discretizer,
                   workers=args.workers, eta=args.eta, birl_steps=args.steps,
                   chains=args.chains, record_html=args.record, meshcat=meshcat)
    _emit(args, result, format_teach)
    _keep_open(args, meshcat)


def _add_ask_measure(p, flag: str) -> None:
    """The option naming what makes a state worth asking (ASK_MEASURES, the first the
    default)."""
    from baltazar_drake.imitation.active import ASK_MEASURES
    p.add_argument(flag, default=ASK_MEASURES[0], choices=list(ASK_MEASURES),
                   help="loss: the expected reduction of the learned policy's wrong states "
                   "after a demonstration there (each answer's posterior from BIRL's draws); "
                   "entropy: the entropy of the optimal action under the posterior")


def _meshcat(args):
    """The live Meshcat of --meshcat (None without), its URL said on stderr with how long
    it stays up."""
    if not args.meshcat:
        return None
    from systems.station import StartMeshcat
    meshcat = StartMeshcat(args.meshcat_host)
    lasts = ("after the run too, until Ctrl-C" if args.keep_open else
             "while the run lasts (--keep-open keeps it up after)")
    print(f"baltazar {args.command}: watch live at {meshcat.web_url()}, up {lasts}",
          file=sys.stderr, flush=True)
    return meshcat


def _keep_open(args, meshcat) -> None:
    """--keep-open: the Meshcat server stays up after the run, until Ctrl-C."""
    if meshcat is None or not args.keep_open:
        return
    print(f"baltazar {args.command}: done; Meshcat stays up at {meshcat.web_url()}: press "
          "Ctrl-C to stop it", file=sys.stderr, flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print(f"baltazar {args.command}: Meshcat stopped", file=sys.stderr)


def _curiosity_settings(args):
    """The active strategy's settings of the command line (CuriositySettings)."""
    from baltazar_drake.affordances.curiosity import CuriositySettings
    return CuriositySettings(measure=args.measure, relearn_every=args.relearn_every)


def cmd_explore(args) -> None:
    from baltazar_drake.experiments.exploration import explore, format_summary
    if args.world:
        _explore_world(args)
        return
    if args.roots is not None:
        raise BaltazarError("--roots names the variables a --world's strategy sets; the "
                            "playground's are the catalogue's")
    if args.strategy == "random" and args.discretizer:
        raise BaltazarError("--discretizer gives --strategy active its states: a random "
                            "exploration needs none")
    meshcat = _meshcat(args)
    r = explore(args.trials, args.seed, args.workers, args.out, resume=args.resume,
                meshcat=meshcat, scheduler=args.scheduler,
                scenario_path=args.scenario, record_html=args.record,
                strategy=args.strategy, discretizer=args.discretizer,
                curiosity=_curiosity_settings(args))
    _emit(args, r, format_summary)
    _keep_open(args, meshcat)


def _explore_world(args) -> None:
    """`baltazar explore --world NET.bif --roots A,B --strategy S ...`: no simulation."""
    from baltazar_drake.affordances.variables import parse_names
    from baltazar_drake.affordances.world import explore_world, format_world_summary
    for option in ("meshcat", "record", "scenario", "scheduler", "discretizer"):
        if getattr(args, option):
            raise BaltazarError(f"--{option} is for the simulated playground; --world "
                                "explores a network without it")
    if not args.roots:
        raise BaltazarError("--world needs --roots: the variables the strategy sets, "
                            "e.g. --roots Action,Shape")
    r = explore_world(args.world, parse_names(args.roots), args.strategy, args.trials,
                      args.seed, args.out, resume=args.resume,
                      settings=_curiosity_settings(args))
    _emit(args, r, format_world_summary)


def cmd_watch(args) -> None:
    from baltazar_drake.experiments.exploration import format_summary
    from baltazar_drake.experiments.watching import watch
    r = watch(args.trials, args.seed, args.workers, args.out, resume=args.resume,
              scheduler=args.scheduler, scenario_path=args.scenario)
    _emit(args, r, format_summary)


def cmd_play(args) -> None:
    from baltazar_drake.experiments.recycling import load_policy, make_config, play_recycling
    from baltazar_drake.imitation.taskspec import load_task_spec
    policy = load_policy(args.policy, load_task_spec("recycling"))
    model = discretizer = None
    if args.model:
        from baltazar_drake.affordances.model import AffordanceModel
        model = AffordanceModel.load(args.model)
    if args.discretizer:
        from baltazar_drake.affordances.discretize import Discretizer
        discretizer = Discretizer.load(args.discretizer)
    if discretizer is None and (model is None or model.discretizer is None):
        raise BaltazarError("Baltazar names the objects with the discretizer of its "
                            "exploration: give --discretizer D.json, or --model MODEL.json "
                            "that carries one")
    meshcat = _meshcat(args)
    result = play_recycling(policy, discretizer, model, seed=args.seed, workers=args.workers,
                            starts=args.starts, record_html=args.record, meshcat=meshcat,
                            config=make_config(policy, discretizer, model))
    _emit(args, result, _format_play)
    _keep_open(args, meshcat)


def _recycling_starts() -> list[str]:
    """The recycling game's start states, the names --starts takes."""
    from baltazar_drake.experiments.recycling import start_states
    from baltazar_drake.imitation.taskspec import load_task_spec
    return start_states(load_task_spec("recycling"))


def _format_play(summary: dict) -> str:
    """`baltazar play` as text: one row per start state, then the departures from the task
    model and the totals."""
    rows = []
    for g in summary["games"]:
        path = " ".join(f"{s['state']} -{s['action']}->" for s in g["trace"]
                        if s["action"] is not None) + f" {g['end_state'] or '?'}"
        objects = ", ".join(f"{n} {'>'.join(o['places'])}" for n, o in g["objects"].items())
        rows.append([g["start"], "yes" if g["cleared"] else "no", g["steps"], g["status"],
                     f"{g['sim_time']:.1f}", f"{g['wall_time']:.1f}", path, objects])
    lines = [_format_table(rows, ["start", "cleared", "steps", "status", "sim s", "wall s",
                                  "perceived states and actions", "objects (ground truth)"])]
    departures = [(g["start"], d) for g in summary["games"] for d in g["departures"]]
    if departures:
        lines.append("\ndepartures from the task model:")
        for start, d in departures:
            p = d["model_probability"]
            why = "the other slot changed" if d["other_slot_changed"] else "unlikely"
            lines.append(f"  {start}: {d['state']} -{d['action']}-> {d['next_state']} ({why}"
                         + ("" if p is None else f"; model P = {p:.3f}") + ")")
    lines.append(f"\ncleared {summary['recycling_cleared']} of {summary['n']} start states in "
                 f"{summary['wall_time_sec']:.0f} s wall ({summary['workers']} workers, "
                 f"{summary['sim_time_sec']:.0f} s simulated)")
    lines += [f"note: {n}" for n in summary.get("notes", [])]
    if summary.get("recording"):
        lines.append(f"recording: {summary['recording']['html']}")
    return "\n".join(lines)


def cmd_synthetic(args) -> None:
    from baltazar_drake.affordances.synthetic import playground_trials
    data = playground_trials(args.trials, args.seed)
    data.save(args.out)
    _emit(args, {"out": args.out, "trials": data.n_rows, "variables": data.names},
          lambda r: f"{r['trials']} trials of the known playground network written to {r['out']}")


# --------------------------------------------------------------------------- parser

def _states_source(text: str) -> str:
    """--states: "catalogue", or a readable network file."""
    return text if text == "catalogue" else input_file(text)


def _add_learning_options(p) -> None:
    p.add_argument("--states", type=_states_source,
                   help="declared states, seen or not (a column constant so far is then a "
                   "variable): NET.bif / NET.xmlbif (its variables' states, e.g. the world "
                   "of `explore --world`) or 'catalogue' (Action's and Height's)")
    p.add_argument("--roots", type=names,
                   help="interventional variables (no parents), comma separated; "
                   "default: the catalogue's Action, Height, Color, Shape, Size present; '' for none")
    p.add_argument("--method", default="auto", choices=["auto", "mcmc", "order", "exact"],
                   help="auto: the exact posterior where enumeration is cheap, else MCMC; "
                   "mcmc: partition MCMC (uniform prior over DAGs); order: order MCMC "
                   "(mixes faster on large networks; order-modular prior)")
    p.add_argument("--samples", type=positive_int, default=5000,
                   help="MCMC samples per chain (exact: structures drawn)")
    p.add_argument("--burn-in", type=nonnegative_int, default=500)
    p.add_argument("--chains", type=positive_int, default=2)
    p.add_argument("--seconds", type=positive_float,
                   help="MCMC: sample for this wall time instead of --samples")
    p.add_argument("--candidates", type=positive_int,
                   help="MCMC: the most candidate parents per variable (default: "
                   "LearnSettings.candidates)")
    p.add_argument("--ess", type=positive_float, default=1.0, help="BDeu equivalent sample size")
    p.add_argument("--choose", default="map", choices=["map", "average"],
                   help="chosen structure: MAP, or model averaging (edges with P >= 0.5)")
    p.add_argument("--forbid", help="forbidden edges, e.g. Color->Contact,Size->HandVel")
    p.add_argument("--require", help="required edges, e.g. Action->Contact")
    p.add_argument("--max-indegree", type=nonnegative_int)


def cmd_reproduce(args) -> None:
    from baltazar_drake.affordances.variables import parse_names
    from baltazar_drake.experiments.reproduce import ReproduceSettings, reproduce
    settings = ReproduceSettings(Path(args.out), args.trials, args.seed, args.workers,
                                 args.scheduler, watched=args.watched, held_out=args.held_out,
                                 curiosity_trials=args.curiosity_trials)
    r = reproduce(settings, fresh=args.fresh,
                  redo=parse_names(args.redo) if args.redo else ())

    def text(r):
        lines = [f"report: {Path(args.out) / 'index.html'}",
                 f"  LOO recognition: {100 * r['loo_accuracy_with_contact']:.1f}% with contact,"
                 f" {100 * r['loo_accuracy_without_contact']:.1f}% without",
                 f"  largest Color edge probability: {r['color_edge_probability']:.3f}",
                 f"  recycling game cleared from {r['recycling_cleared']} of 15 start states",
                 "  demonstrator recognition: " + ", ".join(
                     f"{a} {100 * v:.0f}%" for a, v in r["demonstrator_recognition"].items()),
                 "  Fig. 5.16 (% wrong): " + ", ".join(
                     f"{100 * float(k):g}%: {v:.1f}" for k, v in r["fig516"].items()),
                 f"  {r['trials']} trials, {r['wall_seconds'] / 60:.1f} min of computation"]
        return "\n".join(lines)
    _emit(args, r, text)


def _add_birl_options(p) -> None:
    p.add_argument("--eta", type=positive_float, default=5.0,
                   help="BIRL's confidence in the demonstrator")
    p.add_argument("--steps", type=positive_int, default=5000, help="PolicyWalk steps per chain")
    p.add_argument("--chains", type=positive_int, default=2)


def _add_scheduler(p) -> None:
    p.add_argument("--scheduler", type=scheduler_address,
                   help="Dask scheduler address, tcp://HOST:PORT or tls://HOST:PORT with Dask's "
                   "TLS settings (optional [cluster] extra); Dask's protocol carries pickles: "
                   "name only a scheduler you trust")


def _add_meshcat(p, what: str) -> None:
    p.add_argument("--meshcat", action="store_true", help="watch live in Meshcat")
    p.add_argument("--meshcat-host", default="localhost", help="the interface Meshcat listens "
                   "on: localhost (the default) or, to open it to other machines, 0.0.0.0")
    p.add_argument("--keep-open", action="store_true", help="with --meshcat: keep the "
                   "Meshcat server up after the run, until Ctrl-C")
    p.add_argument("--record", type=output_file, help=f"save a Meshcat recording of a few "
                   f"{what}, simulated again (HTML); on the --meshcat server when given")


def _add_common(p) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--seed", type=nonnegative_int, default=0)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="baltazar", description="Object affordances and affordance-based imitation on a "
        "simulated Baltazar humanoid (Drake).")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("explore", help="Baltazar explores the playground in simulation: one "
                       "row of the raw trial table per trial (Fig. 5.6); or, with --world, "
                       "a world given as a network")
    p.add_argument("--trials", type=positive_int, default=300)
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--out", required=True, type=output_file,
                   help="raw trial table (CSV), appended as trials end (with --world: the "
                   "network's variables)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted --out")
    p.add_argument("--strategy", default="random", choices=["random", "active"],
                   help="random: every choice drawn from the trial's seed; active: the "
                   "choice of largest expected information gain (curiosity)")
    p.add_argument("--measure", default="predictive", choices=["predictive", "parameters"],
                   help="active: the information gain about the network's predictions at "
                   "every root setting, or about its parameters")
    p.add_argument("--relearn-every", type=positive_int, default=10, metavar="K",
                   help="active: relearn the structure posterior after every K trials")
    p.add_argument("--world", type=input_file,
                   help="explore this network (BIF, XMLBIF) instead of the playground: "
                   "the strategy sets --roots, the network samples the other variables")
    p.add_argument("--roots", type=names, help="with --world: the variables the strategy "
                   "sets, e.g. Action,Shape,Size")
    p.add_argument("--discretizer", type=input_file,
                   help="active in the playground: the discretizer JSON whose states the "
                   "strategy reasons in (`baltazar discretize --model` of an exploration)")
    _add_meshcat(p, "trials")
    p.add_argument("--scenario", type=input_file,
                   help="scenario YAML (default: models/scenarios/playground.yaml)")
    _add_scheduler(p)
    _add_common(p)
    p.set_defaults(func=cmd_explore)

    p = sub.add_parser("watch", help="the demonstrator acts on random objects while Baltazar "
                       "watches: exploration's rows, with the action and the contact empty "
                       "(learning by observation, §5.2.3)")
    p.add_argument("--trials", type=positive_int, default=270)
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--out", required=True, type=output_file,
                   help="raw trial table (CSV), appended as demonstrations end")
    p.add_argument("--resume", action="store_true", help="continue an interrupted --out")
    p.add_argument("--scenario", type=input_file,
                   help="scenario YAML (default: models/scenarios/demonstration.yaml)")
    _add_scheduler(p)
    _add_common(p)
    p.set_defaults(func=cmd_watch)

    p = sub.add_parser("play", help="Baltazar plays the recycling game (§5.5.3) with a policy "
                       "in simulation, from each of the 15 start states with an object")
    p.add_argument("--policy", required=True, type=input_file,
                   help="POLICY.json: what `baltazar imitate "
                   "--json` prints (its \"policy\"), or a plain {state: action} mapping")
    p.add_argument("--model", type=input_file,
                   help="affordance model (JSON): the λ it prefers per action and "
                   "object, its discretizer, and the task model the outcomes are compared with")
    p.add_argument("--discretizer", type=input_file,
                   help="the discretizer JSON of the exploration (when the "
                   "model carries none, or without --model)")
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--starts", type=names_among(_recycling_starts, "start state"),
                   help="play only from these start states, e.g. box|small_ball,empty|box "
                   "(default: all 15 with an object)")
    _add_meshcat(p, "games")
    _add_common(p)
    p.set_defaults(func=cmd_play)

    p = sub.add_parser("learn", help="learn the affordance network from a discrete table")
    p.add_argument("table", type=input_file,
                   help="discrete table (CSV/TSV/Parquet), one column per variable")
    p.add_argument("--out", type=output_file, help="model file (JSON)")
    p.add_argument("--discretizer", type=input_file,
                   help="the discretizer JSON that made the table (from "
                   "`baltazar discretize`): fixes the states and is kept in the model file")
    p.add_argument("--export", action="append", type=output_file,
                   help="also write the network as BIF (.bif) or XMLBIF (.xmlbif)")
    p.add_argument("--plot", type=output_file,
                   help="write the top structures and the posterior (Fig. 5.9) here")
    _add_learning_options(p)
    p.add_argument("--workers", type=positive_int, default=1,
                   help="processes for the MCMC chains (the result is the same)")
    _add_common(p)
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser("query", help="P(targets | evidence) from a model file")
    p.add_argument("model", type=input_file)
    p.add_argument("--target", required=True, type=names, help="X or X,Y (joint)")
    p.add_argument("--evidence", help="V=v,W=w")
    p.add_argument("--soft", help="soft evidence: V=l1:l2:..,W=.. (a likelihood per state)")
    p.add_argument("--table", type=input_file,
                   help="one query per row of this table (CSV/TSV/Parquet): its non-empty "
                   "cells are the row's evidence, empty or '?' cells unobserved")
    _add_common(p)
    p.set_defaults(func=cmd_query)

    p = sub.add_parser("evaluate", help="leave-one-out recognition, or convergence (Fig. 5.10)")
    p.add_argument("kind", choices=["loo", "convergence"])
    p.add_argument("table", type=input_file)
    p.add_argument("--target", default="Action", type=names)
    p.add_argument("--hide", type=names,
                   help="variables not given as evidence, e.g. Contact,HandVel")
    p.add_argument("--lengths", type=integers, help="subset lengths, e.g. 10,20,50,100")
    p.add_argument("--repeats", type=positive_int, default=100)
    p.add_argument("--plot", type=output_file, help="convergence: write the figure to this PNG")
    p.add_argument("--workers", type=positive_int, default=1)
    _add_scheduler(p)
    _add_learning_options(p)
    _add_common(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("discretize", help="X-means categories from a raw trial table")
    p.add_argument("raw", type=input_file,
                   help="raw trial table (CSV/Parquet) from `baltazar explore`")
    p.add_argument("--out", required=True, type=output_file, help="discrete table to write (CSV)")
    p.add_argument("--model", required=True, type=output_file,
                   help="discretizer file to write (JSON)")
    p.add_argument("--allow-missing", action="store_true",
                   help="a row's empty cells are unobserved (the action and contact of "
                   "`baltazar watch`): left empty in --out, for `baltazar learn`")
    _add_common(p)
    p.set_defaults(func=cmd_discretize)

    p = sub.add_parser("task", help="build a task's MDP from an affordance model (§5.5.3)")
    p.add_argument("name", help="a packaged task spec (recycling) or a YAML file")
    p.add_argument("--model", required=True, type=input_file, help="affordance model file (JSON)")
    p.add_argument("--out", required=True, type=output_file, help="MDP file to write (JSON)")
    p.add_argument("--spec", type=input_file,
                   help="a task spec YAML to use instead of the packaged one")
    _add_common(p)
    p.set_defaults(func=cmd_task)

    p = sub.add_parser("imitate", help="learn a task from a demonstration by BIRL (§5.3.2)")
    p.add_argument("--mdp", required=True, type=input_file, help="MDP file (JSON)")
    p.add_argument("--demo", required=True, type=input_file,
                   help="demonstration CSV with columns state,action")
    _add_birl_options(p)
    p.add_argument("--out", type=output_file,
                   help="write the result (policy, reward, confidence) as JSON")
    p.add_argument("--ask", type=nonnegative_int, metavar="K",
                   help="also the K states whose demonstration would tell the most, by "
                   "--ask-measure (demonstrated states last): \"ask\"")
    _add_ask_measure(p, "--ask-measure")
    _add_common(p)
    p.set_defaults(func=cmd_imitate)

    p = sub.add_parser("games", help="the interaction games of §5.5.2 (Fig. 5.12, Table 5.3)")
    p.add_argument("--model", required=True, type=input_file)
    p.add_argument("--spec", type=input_file,
                   help="a games spec YAML to use instead of the packaged one")
    _add_common(p)
    p.set_defaults(func=cmd_games)

    p = sub.add_parser("imitation-experiments",
                       help="Table 5.4 and Fig. 5.16 on the recycling game of a model")
    p.add_argument("--model", required=True, type=input_file)
    p.add_argument("--trials", type=positive_int, default=100,
                   help="Fig. 5.16 trials per error rate")
    p.add_argument("--plot", type=output_file, help="write Fig. 5.16 to this PNG")
    p.add_argument("--workers", type=positive_int, default=2)
    _add_scheduler(p)
    _add_common(p)
    p.set_defaults(func=cmd_imitation_experiments)

    p = sub.add_parser(
        "imitate-demos", help="Table 5.4's Demo1 and Demo2 performed by the demonstrator in "
        "simulation, recognised by Baltazar through its affordances, learned by BIRL",
        description="Each (state, action) pair of the chapter's Demo1 and Demo2 is staged on "
        "the recycling slots and performed by the demonstrator's hand; Baltazar names the state "
        "from its own perception and recognises the action from the effects it sees (no "
        "contact). Writes OUT/demo1.csv and OUT/demo2.csv (the recognised demonstrations, "
        "state,action) and OUT/recycling-demos.json (per step: true and perceived state, true "
        "and recognised action, posterior; the learned policies against Table 5.4).")
    p.add_argument("--model", required=True, type=input_file,
                   help="affordance model file (JSON) learned from "
                   "Baltazar's exploration")
    p.add_argument("--discretizer", type=input_file,
                   help="the discretizer JSON the model's table was made with "
                   "(needed when the model file carries none)")
    p.add_argument("--out", required=True, type=output_folder, help="output folder")
    p.add_argument("--workers", type=positive_int, default=2)
    _add_scheduler(p)
    p.add_argument("--limit", type=positive_int,
                   help="only the first N steps of each demonstration "
                   "(a quick check)")
    _add_birl_options(p)
    _add_common(p)
    p.set_defaults(func=cmd_imitate_demos)

    p = sub.add_parser(
        "teach", help="Baltazar asks the demonstrator for the recycling states that "
        "would tell it the most (active BIRL) in simulation, recognises the actions "
        "through its affordances and learns the task",
        description="Baltazar asks for a start state; the scene is set to it and the "
        "demonstrator performs the teacher's action there; Baltazar perceives the state and "
        "recognises the action (no contact); BIRL learns from the pairs so far, and Baltazar "
        "asks again until every start state's learned action has posterior share >= "
        "--confidence or the budget is spent. Writes OUT/teach.json (per step: the state "
        "asked, the action shown and recognised, the policy and per-state entropy after it) "
        "and OUT/policy.json (the learned policy, as `baltazar imitate --out` writes it).")
    p.add_argument("--model", required=True, type=input_file,
                   help="affordance model file (JSON) learned from Baltazar's exploration")
    p.add_argument("--teacher", required=True, type=input_file,
                   help="POLICY.json: the demonstrator's policy, {state: action} or what "
                   "`baltazar imitate --json` prints")
    p.add_argument("--out", required=True, type=output_folder, help="output folder")
    p.add_argument("--budget", type=positive_int, default=20,
                   help="the most demonstrations")
    p.add_argument("--strategy", default="active", choices=["active", "random"],
                   help="active: the most informative state by --measure; random: the start "
                   "states in a random order")
    _add_ask_measure(p, "--measure")
    p.add_argument("--confidence", type=share, default=0.9,
                   help="stop when every start state's learned action has at least this "
                   "posterior share")
    p.add_argument("--discretizer", type=input_file,
                   help="the discretizer JSON the model's table was made with "
                   "(needed when the model file carries none)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="processes simulating a random learner's next steps (an active "
                   "learner asks one at a time)")
    _add_birl_options(p)
    _add_meshcat(p, "demonstrations")
    _add_common(p)
    p.set_defaults(func=cmd_teach)

    p = sub.add_parser("synthetic", help="sample a discrete trial table from the known "
                       "playground network (a data set for users without a robot)")
    p.add_argument("--out", required=True, type=output_file)
    p.add_argument("--trials", type=positive_int, default=300)
    _add_common(p)
    p.set_defaults(func=cmd_synthetic)
    p = sub.add_parser("reproduce", help="the whole chapter on defaults: explore, discretize, "
                       "learn, every experiment of §5.5, into REPORT_DIR/index.html and "
                       "results.json (finished stages are reused)")
    p.add_argument("--out", required=True, type=output_folder, help="the report directory")
    p.add_argument("--trials", type=positive_int, default=300)
    p.add_argument("--workers", type=positive_int, default=2)
    _add_scheduler(p)
    p.add_argument("--watched", type=positive_int, default=270,
                   help="demonstrations watched for learning by observation (stage observe)")
    p.add_argument("--held-out", type=positive_int, default=100,
                   help="own trials held out from its learners, for their log-likelihood")
    p.add_argument("--curiosity-trials", type=positive_int, default=15,
                   help="trials of each curious and each random run in the playground "
                   "(stage curiosity)")
    p.add_argument("--fresh", action="store_true", help="redo every stage")
    p.add_argument("--redo", type=names,
                   help="redo these stages (comma-separated) and those after them "
                   "that read them")
    _add_common(p)
    p.set_defaults(func=cmd_reproduce)

    return parser


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line (the option and its value), exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:     # --help, or a usage error already printed in one line
        return e.code
    try:
        if getattr(args, "keep_open", False) and not args.meshcat:
            raise BaltazarError("--keep-open keeps the --meshcat server up: give --meshcat too")
        if getattr(args, "scheduler", None):
            from baltazar_drake.executor import check_scheduler
            check_scheduler(args.scheduler)
        args.func(args)
    except BaltazarError as e:
        message = " ".join(str(e).split())      # one line, whatever a library wrote
        print(f"baltazar {args.command}: error: {message}", file=sys.stderr)
        return 2
    except OSError as e:     # permissions, a full disk, a path under a file: one line too
        where = f"{e.filename}: " if e.filename else ""
        print(f"baltazar {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
