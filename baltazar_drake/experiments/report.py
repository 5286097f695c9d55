"""The report of `baltazar reproduce`: one self-contained HTML page (index.html, figures as
PNG files beside it) with every experiment of §5.4-§5.5 next to the chapter's own figure or
number. Plain HTML and inline CSS: it opens from the directory, no server, no scripts."""

from __future__ import annotations

import html
import json
from pathlib import Path

# The chapter's numbers and findings, quoted beside ours.
CHAPTER = {
    "table_5_2": {"Action": "Grasp, Tap, Touch", "Height": "ten values",
                  "Color": "Green1, Green2, Yellow, Blue", "Shape": "Ball, Box",
                  "Size": "Small, Medium, Big", "ObjVel": "Small, Medium, Big",
                  "HandVel": "Small, Medium, Big", "ObjHandVel": "Small, Medium, Big",
                  "Contact": "None, Short, Long"},
    "fig_5_7": "Shape: two clusters (balls, boxes); Color: four; Size: three for five sizes. "
               "A grasp gives medium velocity, a tap velocities that depend on shape and "
               "size, a touch small ones; contact is more pronounced for grasp and touch.",
    "fig_5_8b": "P(Height | long contact): the heights that grasp small and medium objects; "
                "big objects cannot be grasped (zero probability).",
    "fig_5_9": "The three most likely networks by MCMC and the posterior over sampled "
               "graphs; Color is not connected to any effect.",
    "fig_5_10": "The marginal likelihood converges: after ~100 trials more data improves it "
                "very little.",
    "fig_5_11": "(a) Longer contacts (successful grasps) for smaller objects. (b) Small "
                "balls move faster than big ones when tapped.",
    "loo": "More than 85% without contact; 98% with contact.",
    "table_5_3": {"Blue big ball": {"grasp": 0.00, "tap": 0.20, "touch": 0.00},
                  "Yellow small box": {"grasp": 0.00, "tap": 0.06, "touch": 0.00}},
    "fig_5_12": "(a) tap the only object; (b) tap the ball; (c) grasp the small yellow ball "
                "(p 0.88, 0.92, 0.52 for big ball, small ball, box); (d) grasp the box when "
                "the shape must match too.",
    "demonstrator": "Recognition of the demonstrator's actions with an error rate between "
                    "10% and 15% for every action.",
    "fig_5_16": "Around 1% wrong actions for recognition error rates up to 15%.",
    "fig_5_15": "The optimal learned policy executed from (Box, ball): the box into the "
                "bin, the ball tapped off the table.",
}

_STYLE = """
body { font-family: sans-serif; max-width: 1150px; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #aaa; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
td, th { border: 1px solid #bbb; padding: 3px 7px; text-align: left; }
th { background: #eef; } .ok { color: #075; font-weight: bold; }
.bad { color: #a00; font-weight: bold; } .chapter { background: #f7f3e8; padding: 0.5em 1em;
border-left: 4px solid #c9b37e; margin: 0.6em 0; } img { max-width: 100%; border: 1px solid #ddd; }
.pair { display: flex; gap: 1em; align-items: flex-start; } .pair > div { flex: 1; }
.views { display: flex; gap: 0.5em; } .views figure { margin: 0; flex: 1; }
"""


def _e(value) -> str:
    return html.escape(str(value))


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, (list, tuple)):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def _table(header, rows) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _nested_table(table: dict, corner: str = "") -> str:
    """{row: {column: value}} as an HTML table."""
    columns = list(dict.fromkeys(c for row in table.values() for c in row))
    return _table([corner] + columns,
                  [[_e(r)] + [_e(_fmt(table[r].get(c, ""))) for c in columns] for r in table])


def _mark(good: bool) -> str:
    return '<span class="ok">✓</span>' if good else '<span class="bad">✗</span>'


def _chapter(text: str) -> str:
    return f'<div class="chapter"><b>Chapter:</b> {_e(text)}</div>'


def _figure(out: Path, name: str, caption: str) -> str:
    """The image `name` (beside index.html) with its caption, a link to it at full size
    (the page shows it scaled down to its column)."""
    if not (out / name).is_file():
        return f"<p><i>{_e(caption)}: {_e(name)} was not made.</i></p>"
    return f'<figure><a href="{_e(name)}"><img src="{_e(name)}" alt="{_e(caption)}"></a>' \
           f"<figcaption>{_e(caption)}</figcaption></figure>"


def _percent(x) -> str:
    return f"{100 * x:.1f}%"


def _section(title: str, *parts: str) -> str:
    return f"<h2>{_e(title)}</h2>" + "".join(parts)


# --------------------------------------------------------------------------- sections
def _exploration(out, r) -> str:
    s = r["explore"]
    rows = [["trials (ok / failed)", f"{s['ok']} / {s['failed']}"],
            ["by action (ok)", _e(json.dumps(s.get("ok_by_action", {})))],
            ["wall time", f"{s['wall_sec']:.0f} s on {s['workers']} workers"
                          + (f" ({s['resumed']} trials resumed)" if s.get("resumed") else "")],
            ["simulated time / realtime rate", f"{s['sim_sec']:.0f} s / "
                                               f"{_fmt(s.get('realtime_rate'))}x per worker"],
            ["median wall time per trial", f"{s['median_trial_wall_sec']:.2f} s"]]
    images = [v for v in _walk(s.get("recording", {}))
              if isinstance(v, str) and v.endswith(".png")]
    return _section(
        "Exploration in simulation (§5.4, Fig. 5.6)",
        "<p>Baltazar puts a random object on the table, chooses a random action and height "
        "λ, and records the object's descriptors (Init→Approach) and the effects (Act).</p>",
        _table(["", ""], rows),
        '<p><a href="exploration.html">Meshcat recording of one trial per action</a> '
        "(self-contained page).</p>",
        '<div class="views">' + "".join(_figure(out, name, name) for name in images)
        + "</div>")


def _walk(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _walk(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _walk(v)
    else:
        yield value


def _bic_by_k(bic) -> str:
    """"k: BIC" of the models X-means visited, then the one-more-cluster model it refused."""
    if not bic:
        return ""
    visited = [f"{k}: {float(v):.1f}" for k, v in bic["visited"].items()]
    refused = [f"{k}: {float(v):.1f} (refused)" for k, v in bic["refused"].items()]
    return " · ".join(visited + refused)


def _discretization(out, r) -> str:
    d = r["discretize"]
    rows = [[_e(name), _e(", ".join(states)), _e(_bic_by_k(d.get("bic", {}).get(name))),
             _e(CHAPTER["table_5_2"].get(name, ""))]
            for name, states in d["states"].items()]
    truth = "".join(f"<h4>{_e(v)} against the truth</h4>" + _nested_table(t, v)
                    for v, t in d["truth"].items())
    effects = "".join(f"<h4>{_e(v)} by action</h4>" + _nested_table(t, v)
                      for v, t in d["by_action"].items())
    return _section(
        "Categories by X-means (§5.4.4, Fig. 5.7, Table 5.2)",
        _table(["variable", "our states", "BIC by k (X-means)", "Table 5.2"], rows),
        _figure(out, "fig-5-7.png", "Fig. 5.7: shape, colour, object velocity and contact, "
                                    "size, and (e) hand and object-hand velocity, with the "
                                    "cluster boundaries"),
        _chapter(CHAPTER["fig_5_7"]), f'<div class="pair"><div>{truth}</div>'
                                      f"<div>{effects}</div></div>")


def _network(out, r) -> str:
    learn = r["learn"]
    edges = sorted((e for e in learn["edges"] if e["probability"] >= 0.05),
                   key=lambda e: -e["probability"])
    color = learn["color_edge_probability"]
    return _section(
        "The affordance network (§5.5.1, Fig. 5.9, Fig. 5.11)",
        _figure(out, "fig-5-9.png", f"Fig. 5.9 (a-c) the most probable structures, (d) the "
                                    f"posterior over structures ({learn['method']})"),
        _chapter(CHAPTER["fig_5_9"]),
        f"<p>Largest edge probability touching Color: <b>{color:.3f}</b> "
        f"{_mark(color < 0.5)}</p>",
        _table(["from", "to", "P(edge | data)"],
               [[_e(e["from"]), _e(e["to"]), f"{e['probability']:.3f}"] for e in edges]),
        _figure(out, "fig-5-9-edges.png", "Edge posterior probabilities"),
        _figure(out, "fig-5-11.png", "Fig. 5.11: (a) P(Ct | S, grasp, box), "
                                     "(b) P(S | V, tap, ball)"),
        _chapter(CHAPTER["fig_5_11"]))


def _controller(out, r) -> str:
    c = r["controller"]
    edges = sorted((e for e in c["edges"] if e["probability"] >= 0.05),
                   key=lambda e: -e["probability"])
    return _section(
        "Controller optimisation (§5.5.1.1, Fig. 5.8)",
        f"<p>{c['trials']} grasps on balls at random heights λ (action and shape fixed); "
        f"the network learned from them (P(Height → Contact) = "
        f"{c['height_contact_probability']:.2f}):</p>",
        _table(["from", "to", "P(edge | data)"],
               [[_e(e["from"]), _e(e["to"]), f"{e['probability']:.3f}"] for e in edges]),
        _figure(out, "fig-5-8b.png", "Fig. 5.8b: P(Height | Size, a long contact)"),
        _nested_table(c["fig_5_8b"], "Size \\ Height"), _chapter(CHAPTER["fig_5_8b"]))


def _evaluation(out, r) -> str:
    ev = r["evaluate"]
    w, wo = ev["loo_with_contact"], ev["loo_without_contact"]
    rows = [["with contact", _percent(w["accuracy"]), "98%", _mark(w["accuracy"] >= 0.98)],
            ["without contact", _percent(wo["accuracy"]), "> 85%",
             _mark(wo["accuracy"] >= 0.85)]]
    confusion = "".join(f"<h4>{_e(name)}: confusion (rows true, columns recognised)</h4>"
                        + _nested_table({a: dict(zip(res["states"], row)) for a, row in
                                         zip(res["states"], res["confusion"])}, "true")
                        for name, res in (("with contact", w), ("without contact", wo)))
    return _section(
        "Recognition and convergence (§5.5.1.2, Fig. 5.10)",
        f"<p>Leave-one-out over {w['n']} trials: each trial's action recognised from the "
        "others' network (structure relearned per fold).</p>",
        _table(["evidence", "ours", "chapter", ""], rows), _chapter(CHAPTER["loo"]),
        f'<div class="pair"><div>{confusion}</div><div>'
        + _figure(out, "fig-5-10.png", "Fig. 5.10: likelihood of the data vs trials")
        + _chapter(CHAPTER["fig_5_10"]) + "</div></div>")


def _games(out, r) -> str:
    g = r["games"]
    parts = []
    for game in g["network"]:
        c = game["choice"]
        parts.append(f"<h4>{_e(game['name'])}: {_e(game['description'])}</h4>"
                     f"<p>seen: {_e(game['effects'])}; choice: <b>{_e(c['action'])} the "
                     f"{_e(c['object'])}</b> (p = {c['probability']:.2f})</p>"
                     + _nested_table(game["table"], "object"))
    sim = []
    for game in g["simulation"]["games"]:
        choice = game.get("choice") or {}
        demo = game.get("demonstration", {})
        sim.append([_e(game["game"]), _e(f"{demo.get('action', '')} on {demo.get('object', '')}"),
                    _e(f"{choice.get('action', '—')} the {choice.get('object', '—')}"),
                    _e(game["status"]), _mark(game.get("reproduced", False))])
    return _section(
        "Interaction games (§5.5.2, Table 5.3, Fig. 5.12)",
        "<p>From the network (P(goal effects | action, object)):</p>", "".join(parts),
        _chapter(CHAPTER["fig_5_12"]),
        "<p>Table 5.3 in the chapter:</p>", _nested_table(CHAPTER["table_5_3"], "object"),
        "<p>Played in simulation (the demonstrator acts, Baltazar watches, chooses and "
        "acts):</p>", _table(["game", "demonstration", "Baltazar's choice", "status",
                "effects reproduced"], sim))


def _demonstrator(out, r) -> str:
    d = r["demonstrator"]
    rows = [[_e(a), _percent(acc), f"{_percent(1 - acc)}", "10-15%"]
            for a, acc in d["demonstrator_recognition"].items()]
    return _section(
        "Recognising the demonstrator's actions (§5.3.3)",
        f"<p>{d['n']} demonstrations ({d['n_ok']} watched to the end), seen from Baltazar's "
        "eyes without contact, recognised with the network.</p>",
        _table(["action", "recognised", "error", "chapter's error"], rows),
        _nested_table(d["confusion"], "true \\ recognised"), _chapter(CHAPTER["demonstrator"]))


def _table54(out, r, headline) -> str:
    im = r["imitation"]
    t, labels = im["table54"], im["table54_labels"]
    rows = []
    for row in t["rows"]:
        rows.append([_e(row["state"]), _e(_fmt(row["demo1"])), _e(row["learned1"]),
                     _e(_fmt(row["chapter_learned1"])),
                     _mark(row["learned1"] in row["demo1"]),
                     _e(_fmt(row["demo2"] or "—")), _e(row["learned2"]),
                     _e(row["chapter_learned2"]),
                     _mark(row["learned2"] == row["chapter_learned2"])])
    accuracy = [[_e(k), _percent(im[k]["state_accuracy"]), _percent(im[k]["action_accuracy"]),
                 f"{im[k]['n_pairs']} / {im[k]['n_steps']}"] for k in ("demo1", "demo2")]
    return _section(
        "Imitation: the recycling game learned by BIRL (§5.5.3, Table 5.4)",
        "<p>The demonstrator performs Demo1 and Demo2 in simulation; Baltazar names each "
        "state from its perception and recognises each action through the affordances; "
        "BIRL learns the task from what it recognised.</p>",
        _table(["demo", "states perceived right", "actions recognised right",
                "pairs / steps"], accuracy),
        _table(["state", "Demo1 (chapter)", "learned", "chapter's learned", "demonstrated",
                "Demo2 (chapter)", "learned", "chapter's learned", "as chapter"], rows),
        f"<p>Demo1: the learned action is a demonstrated one in every state "
        f"{_mark(t['demo1_takes_demonstrated_action'])}; Demo2 matches the chapter's learned "
        f"column {_mark(t['demo2_matches_chapter'])}. On the chapter's own pairs "
        f"(labels, not recognised): Demo1 {_mark(labels['demo1_takes_demonstrated_action'])}, "
        f"Demo2 {_mark(labels['demo2_matches_chapter'])}.</p>")


def _fig516(out, r) -> str:
    f = r["fig516"]
    rows = [[f"{100 * rate:g}%", f"{wrong:.2f}%", _mark(wrong <= 1.0) if rate <= 0.15 else ""]
            for rate, wrong in zip(f["error_rates"], f["wrong_percent"])]
    return _section(
        "Sensitivity to recognition errors (Fig. 5.16)",
        '<div class="pair"><div>'
        + _table(["recognition error", "wrong actions", "≤ 1% at ≤ 15%"], rows)
        + "</div><div>" + _figure(out, "fig-5-16.png", "Fig. 5.16") + "</div></div>",
        _chapter(CHAPTER["fig_5_16"]))


def _trace(game) -> str:
    return " ".join(f"{step['state']} –{step['action']}→" if step.get("action") else
                    step["state"] for step in game["trace"])


def _departures(game) -> str:
    return "; ".join(f"{d['state']} –{d['action']}→ {d['next_state']} ("
                     + ("the other slot changed" if d["other_slot_changed"] else
                        f"model P = {d['model_probability']:.3f}") + ")"
                     for d in game["departures"])


def _ends(game) -> str:
    return ", ".join(f"{o['kind']} ({o['slot']}): {' → '.join(o['places'])}"
                     + ("" if o["belongs"] else " ✗") for o in game["objects"].values())


def _game_rows(games) -> list:
    return [[_e(g["start"]), _mark(g["cleared"]), _e(g["steps"]), _e(_trace(g)),
             _e(_ends(g)), _e(_departures(g))] for g in games]


GAME_HEADER = ["start", "cleared", "steps", "perceived states and actions",
               "where each object went", "departures from the model"]


def _play(out, r) -> str:
    p = r["play"]
    rows = _game_rows(p["games"])
    probe = p.get("tap_right_probe")
    probe_part = "" if not probe else (
        "<h4>Where the world departs from the task model: a tap on the right ball with an "
        "object on the left</h4><p>The chapter's robot saw that ball stay put, which the "
        "affordances (one object at a time) do not capture. Here the policy is made to take "
        "TpR in those states:</p>"
        + _table(GAME_HEADER, _game_rows(probe["games"])))
    return _section(
        "The recycling game in simulation (§5.5.3, Fig. 5.13, Fig. 5.15)",
        f"<p>The policy learned from Demo1, run by the PolicyBlock from every starting state "
        f"with an object: <b>{p['recycling_cleared']} of {len(p['games'])}</b> end with the "
        "table clear and every object where it belongs.</p>",
        _table(GAME_HEADER, rows), probe_part,
        '<p><a href="recycling.html">Meshcat recording of the game</a> '
        "(self-contained page).</p>", _chapter(CHAPTER["fig_5_15"]))


def _observation(out, r) -> str:
    o = r.get("observe")
    if not o:
        return ""
    rows = [[_e(name), v["rows"], v["watched_rows"], _percent(v["loo_with_contact"]),
             _percent(v["loo_without_contact"]), f"{v['held_out_log_likelihood']:.1f}",
             f"{v['held_out_log_likelihood_per_row']:.3f}",
             "—" if v.get("watched_recognition") is None else _percent(v["watched_recognition"]),
             _e(", ".join(f"{a}->{b}" for a, b in v["structure"]))]
            for name, v in o["learners"].items()]
    return _section(
        "Learning by observation (§5.2.3)",
        f"<p>The demonstrator did {o['watch']['trials']} random actions on random objects while "
        f"Baltazar watched (watched.csv: {o['n_watched']} rows it saw whole, with the action "
        "and the contact empty: what its eyes cannot tell). Each learner learns the network "
        "(structural EM where cells are unobserved) with the exploration's discretizer; "
        f"leave-one-out recognition is on the first {o['n_own']} own trials (the other rows "
        f"stay in every fold), the log-likelihood on {o['n_held_out']} own trials none of "
        "them saw (held-out.csv), and the recognition of the watched rows' actions (what "
        "the demonstrator did, which the rows do not hold) from what Baltazar saw.</p>",
        _table(["learner", "rows", "watched", "LOO with contact", "LOO without contact",
                "held-out log-lik", "per row", "watched actions recognised",
                "chosen structure"], rows),
        _figure(out, "fig-observation.png", "Learning by observation"))


def _active(out, r) -> str:
    a = r.get("active")
    if not a:
        return ""
    def median(curve):
        return "never" if curve["median"] is None else f"{curve['median']:g}"

    rows = []
    for task, rates in a.items():
        for rate, c in rates.items():
            rows.append([_e(task), f"{100 * float(rate):.0f}%"] + [
                f"{median(c['active'][m])} / {median(c['random'][m])}"
                for m in ("demonstrations_to_optimal", "first_optimal", "confident_at")]
                + ["—" if c["ratio"] is None else f"{c['ratio']:.2f}",
                   "yes" if c["goal_met"] else "no"])
    return _section(
        "Asking for the right demonstration (active BIRL)",
        "<p>The learner asks for the state whose demonstration is expected to leave its "
        "learned policy wrong in the fewest states (BIRL's posterior draws reweighted by "
        "each answer's likelihood); random learners take the states in a random order. "
        "Medians over the learners of the demonstrations until the learned policy is "
        "optimal for good, first optimal, and confident; the goal is active at most half of random's median (ratio &le; 0.5). "
        "The recycling game is built from this run's network, with the chapter's optimal "
        "actions as the teacher (<code>imitation/active.py</code>).</p>",
        _table(["task", "recognition errors", "optimal for good (active / random)",
                "first optimal", "confident", "ratio", "goal"], rows),
        _figure(out, "fig-active.png", "Active against random demonstration requests"))


def _needed(match: dict) -> str:
    """`match_trials`' entry: the trials active needs to reach random's value, and the
    fraction of random's they are."""
    if match["needed"] is None:
        return "not reached"
    return f"{match['needed']:.0f} ({match['fraction']:.2f})"


def _curiosity(out, r) -> str:
    c = r.get("curiosity")
    if not c:
        return ""
    world_rows = [[_e(name), f"{len(w['seeds'])} × {w['points'][-1]}",
                   f"{w['mean_kl']['random'][-1]:.3f}", f"{w['mean_kl']['active'][-1]:.3f}",
                   f"{w['ratio_at_end']:.2f}", _needed(w["match"][-1])]
                  for name, w in c["worlds"].items()]
    parts = [_table(["world", "runs × trials", "KL random", "KL active", "active / random",
                     "active's trials to random's KL (fraction)"], world_rows)]
    p = c.get("playground")
    if p:
        rows_out, n = p["held_out_rows"], p["points"][-1]
        scores = (("loo", "LOO recognition, own trials", _percent),
                  ("held_out_recognition", "recognition, held-out trials", _percent),
                  ("held_out_conditional_log_likelihood",
                   "held-out log P(effects | action, λ, object) per row",
                   lambda v: f"{v / rows_out:.3f}"),
                  ("held_out_log_likelihood", "held-out log P(row) per row",
                   lambda v: f"{v / rows_out:.3f}"))
        rows = [[_e(what)] + ["—" if v != v else show(v) for v in
                              (p["mean"]["random"][key][-1], p["mean"]["active"][key][-1])]
                + [_needed(p["match"][key][-1])] for key, what, show in scores]
        parts += [f"<p>The playground: {len(p['seeds'])} runs of {p['trials']} trials per "
                  f"strategy (curiosity/*.csv), scored after {_fmt(p['points'])} trials on "
                  f"their own ok rows and on the {rows_out} held-out trials of the observe "
                  f"stage (held-out.csv); means at {n} trials:</p>",
                  _table(["score", "random", "active", "active's trials to random's "
                          "(fraction)"], rows)]
    return _section(
        "Curious against random exploration",
        "<p>The curious explorer chooses the action, λ and object whose outcome it expects "
        "to teach its network the most (<code>affordances/curiosity.py</code>); the random "
        "one draws them as the exploration does. In each world given as a network (the "
        "chapter's playground network and a 10-variable one) each strategy explores with "
        "every seed, and the network learned every 10 trials is scored by its KL "
        "divergence to the world, averaged over the roots' settings; the goal is random's "
        "quality in at most half the trials (fraction &le; 0.5). "
        "<code>benchmarks/bench_curiosity.py</code> measures the same with more runs.</p>",
        *parts, _figure(out, "fig-curiosity.png", "Curious against random exploration"))


def write_report(out: Path, results: dict, headline: dict, walls: dict) -> Path:
    """DIR/index.html from the stages' results (see reproduce.py)."""
    out = Path(out)
    summary = [["LOO recognition with contact", _percent(headline["loo_accuracy_with_contact"]),
                "98%"],
               ["LOO recognition without contact",
                _percent(headline["loo_accuracy_without_contact"]), "> 85%"],
               ["largest Color edge probability", f"{headline['color_edge_probability']:.3f}",
                "no edge"],
               ["recycling game cleared", f"{headline['recycling_cleared']} / 15", "—"],
               ["demonstrator recognition",
                ", ".join(f"{a} {_percent(v)}"
                          for a, v in headline["demonstrator_recognition"].items()),
                "85-90% per action"]]
    stage_rows = [[_e(k), f"{v:.0f} s"] for k, v in walls.items()]
    body = "".join([
        "<h1>baltazar-drake: the chapter reproduced</h1>",
        f"<p>{headline['trials']} exploration trials; every stage on defaults "
        f"(<code>baltazar reproduce</code>); {headline['wall_seconds'] / 60:.1f} min of "
        "computation in all.</p>",
        '<div class="pair"><div>', _table(["headline", "ours", "chapter"], summary),
        "</div><div>", _table(["stage", "wall time"], stage_rows), "</div></div>",
        _exploration(out, results), _discretization(out, results), _network(out, results),
        _controller(out, results), _evaluation(out, results), _games(out, results),
        _demonstrator(out, results),
        _table54(out, results, headline), _fig516(out, results), _play(out, results),
        _observation(out, results), _active(out, results), _curiosity(out, results),
        '<p><a href="results.json">results.json</a> · <a href="model.json">model.json</a> · '
        '<a href="raw.csv">raw.csv</a> · <a href="discrete.csv">discrete.csv</a></p>'])
    path = out / "index.html"
    path.write_text(f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>baltazar-drake "
                    f"report</title><style>{_STYLE}</style></head><body>{body}</body></html>")
    return path
