"""Figures of the experiments (matplotlib, Agg): Fig. 5.7, 5.8b, 5.9 a-d, 5.10, 5.11, 5.16,
learning by observation, and active against random demonstration requests."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from baltazar_drake.affordances import discretize


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_convergence(result: dict, path: str | Path) -> None:
    """Fig. 5.10: mean log marginal likelihood of the whole data vs subset length, with the
    variance as error bars."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(result["lengths"], result["mean_log_likelihood"],
                yerr=np.sqrt(result["variance_log_likelihood"]), marker="o", capsize=3)
    ax.set_xlabel("trials in the data set")
    ax.set_ylabel("log P(all data | learned structure)")
    ax.set_title(f"Convergence ({result['repeats']} subsets per length)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_observation(study: dict, path: str | Path) -> None:
    """Learning by observation (`affordances.observation.observation_study`): skeleton SHD,
    KL and action recognition against the labelled rows, one line per setting, error bars
    of one standard error over the seeds; the truth's own recognition as a dotted line."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    panels = (("skeleton_shd", "skeleton SHD to the truth"),
              ("kl", "KL(truth || learned), effects | roots"),
              ("recognition", f"{study['target']} recognised, unlabelled rows"))
    styles = {"labelled": dict(marker="o"), "labelled+unlabelled": dict(marker="s"),
              "all labelled": dict(marker=".", ls="--", color="0.5")}
    names = {"labelled+unlabelled": f"labelled + {study['unlabelled']} unlabelled",
             "all labelled": "all rows labelled (reference)"}
    root_n = np.sqrt(len(study["seeds"]))
    for ax, (metric, label) in zip(axes, panels):
        for setting, style in styles.items():
            rows = [r for r in study["summary"] if r["setting"] == setting]
            ax.errorbar([r["labelled"] for r in rows], [r[metric] for r in rows],
                        yerr=[r[f"{metric}_sd"] / root_n for r in rows], capsize=3,
                        label=names.get(setting, setting), **style)
        if metric == "recognition":
            ax.axhline(study["truth_recognition"], color="0.3", ls=":", label="the truth")
        ax.set_xlabel("labelled rows")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[2].legend(fontsize=7)
    fig.suptitle(f"Learning by observation: {', '.join(study['hidden'])} unobserved in the "
                 f"unlabelled rows ({len(study['seeds'])} seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# Fig. 5.9's node names: about 16 px tall at 120 dpi, the size of the report's text.
NODE_FONTSIZE = 10


def _draw_network(ax, names, edges, roots, title, edge_probabilities=None):
    """Roots on the top row, effects below in a zigzag (so edges among them stay visible);
    arrows for edges, wider for more probable ones, clipped at the node boxes they join."""
    pos = {}
    top = [n for n in names if n in roots]
    lower = [n for n in names if n not in roots]
    for k, n in enumerate(top):
        pos[n] = ((k + 1) / (len(top) + 1), 1.0)
    for k, n in enumerate(lower):
        pos[n] = ((k + 1) / (len(lower) + 1), 0.1 - 0.45 * (k % 2))
    boxes = {n: ax.text(x, y, n, ha="center", va="center", fontsize=NODE_FONTSIZE,
                        bbox=dict(boxstyle="round", fc="#dfe8f5" if n in roots else "#f5e6d3",
                                  ec="0.4")).get_bbox_patch()
             for n, (x, y) in pos.items()}
    for a, b in edges:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        p = 1.0 if edge_probabilities is None else edge_probabilities.get((a, b), 1.0)
        bend = 0.25 if y0 == y1 else 0.12   # curved, so collinear edges stay apart
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="-|>", lw=0.6 + 2 * p, patchA=boxes[a],
                                    patchB=boxes[b], shrinkA=1, shrinkB=1,
                                    connectionstyle=f"arc3,rad={bend}", color="0.25"))
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.55, 1.2)
    ax.axis("off")
    ax.set_title(title, fontsize=NODE_FONTSIZE)


def plot_structures(model, path: str | Path, k: int = 3):
    """Fig. 5.9: the k most probable structures, and the posterior over sampled structures,
    two panels a row so that the report's page width shows the node names at their size.
    Returns the (saved) figure."""
    plt = _pyplot()
    tops = model.top_structures(k)
    rows = (len(tops) + 2) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(9, 3.6 * rows), dpi=120, squeeze=False)
    axes = axes.ravel()
    roots = set(model.settings.roots or ())
    for ax, s, label in zip(axes, tops, "abcdefgh"):
        _draw_network(ax, model.names, [tuple(e) for e in s["edges"]], roots,
                      f"({label}) P = {s['posterior']:.3f}")
    weights = model.posterior.weights
    ax = axes[len(tops)]
    ax.bar(np.arange(len(weights)), weights, color="0.3", width=1.0)
    ax.set_xlabel("structure (by posterior)")
    ax.set_ylabel("posterior probability")
    ax.set_title(f"({'abcdefgh'[len(tops)]}) posterior over sampled structures "
                 f"({model.posterior.method})", fontsize=NODE_FONTSIZE)
    ax.set_xlim(-0.5, min(len(weights), 60) - 0.5)
    for ax in axes[len(tops) + 1:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return fig


def plot_edge_probabilities(model, path: str | Path) -> None:
    """Edge marginals as a matrix (from row, to column)."""
    plt = _pyplot()
    p = model.posterior.edge_probabilities
    n = len(model.names)
    fig, ax = plt.subplots(figsize=(0.55 * n + 2, 0.5 * n + 1.5))
    im = ax.imshow(p, vmin=0, vmax=1, cmap="Greys")
    ax.set_xticks(range(n), model.names, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(n), model.names, fontsize=7)
    for i in range(n):
        for j in range(n):
            if p[i, j] >= 0.01:
                ax.text(j, i, f"{p[i, j]:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if p[i, j] > 0.5 else "black")
    ax.set_xlabel("to")
    ax.set_ylabel("from")
    fig.colorbar(im, ax=ax, shrink=0.8, label="P(edge | data)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def conditional_table(engine, target: str, over: str, given: dict) -> dict[str, dict[str, float]]:
    """P(target | over = s, given) for each state s of `over` that can occur with `given`:
    {s: {target state: probability}} (Fig. 5.8b and Fig. 5.11, from the learned network)."""
    from baltazar_drake.affordances.queries import controller_optimisation
    return {state: d.to_dict()
            for state, d in controller_optimisation(engine, target, given, over).items()}


def _grouped_bars(ax, table: dict[str, dict[str, float]], xlabel: str, legend: str):
    """One group of bars per row of `table` ({row: {column: value}}), a bar per column."""
    rows = list(table)
    columns = list(next(iter(table.values()))) if table else []
    width = 0.8 / max(len(rows), 1)
    for k, row in enumerate(rows):
        ax.bar(np.arange(len(columns)) + (k - (len(rows) - 1) / 2) * width,
               [table[row][c] for c in columns], width, label=f"{legend} = {row}")
    ax.set_xticks(range(len(columns)), columns, fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("probability")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7)


def plot_controller_optimisation(table: dict[str, dict[str, float]], path: str | Path,
                                 title: str) -> None:
    """Fig. 5.8b: P(Height | a successful grasp, Size) per size (`conditional_table`)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    _grouped_bars(ax, table, "hand height λ (state)", "Size")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_cpds(panels: list[tuple[str, str, str, dict]], path: str | Path) -> None:
    """Fig. 5.11: one panel per (title, x label, the conditioning variable, conditional
    table), bars per state of the conditioning variable."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.5), squeeze=False)
    for ax, (title, xlabel, given, table) in zip(axes[0], panels):
        _grouped_bars(ax, table, xlabel, given)
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


_ACTION_MARKERS = {"grasp": "x", "tap": "^", "touch": "o"}
_CLUSTER_MARKERS = "o+s^vDx*"
_EFFECT_LABELS = {"ObjVel": "object velocity", "HandVel": "hand velocity",
                  "ObjHandVel": "object-hand velocity", "Contact": "contact (bias, s)"}


def _effect_axis(frame, positions, source, discretizer, name):
    """A 1-D effect's values to plot, its cluster boundaries, its label and whether the axis
    is logarithmic (a group clustered by magnitude: |x| + u, the floor u at the origin)."""
    group = discretizer.group(name)
    values = discretize.numeric_columns(frame, group.columns, positions, source)[:, 0]
    cuts = group.boundaries()
    label = _EFFECT_LABELS.get(name, name)
    if group.log_unit is None:
        return values, cuts, label, False
    unit = group.log_unit[0]
    return np.abs(values) + unit, cuts + unit, f"|{label}| + u (px/s, log scale)", True


def _effect_panel(ax, frame, positions, source, discretizer, x_name, y_name, title):
    """Two effects against each other, markers by action, the cluster boundaries as lines."""
    x, x_cuts, x_label, x_log = _effect_axis(frame, positions, source, discretizer, x_name)
    y, y_cuts, y_label, y_log = _effect_axis(frame, positions, source, discretizer, y_name)
    actions = (discretize.string_column(frame, "action", positions, source)
               if "action" in frame.columns
               else np.full(len(positions), "trial", dtype=object))
    for action in sorted(set(actions)):
        chosen = actions == action
        ax.scatter(x[chosen], y[chosen], label=action, marker=_ACTION_MARKERS.get(action, "."))
    for cut in x_cuts:
        ax.axvline(cut, color="k", linestyle="--")
    for cut in y_cuts:
        ax.axhline(cut, color="k", linestyle=":")
    if x_log:
        ax.set_xscale("log")
    if y_log:
        ax.set_yscale("log")
    ax.set(xlabel=x_label, ylabel=y_label, title=title)
    ax.legend()


def plot_clusters(frame, discretizer: discretize.Discretizer, path: str | Path,
                  source: str = "<frame>") -> Path:
    """Fig. 5.7: (a) shape descriptors by Shape cluster, (b) hue histograms by Color cluster,
    (c) object velocity vs contact with the cluster boundaries, markers by action, (d) sizes;
    and (e) the other two effects, hand velocity vs object-hand velocity, alike."""
    from matplotlib.figure import Figure
    data = discretizer.transform(frame, source)
    positions = discretize.ok_positions(frame, source)
    fig = Figure(figsize=(12, 13), layout="constrained")
    panels = fig.subplot_mosaic([["shape", "hue"], ["effect", "size"], ["hand", "hand"]],
                                height_ratios=[1, 1, 0.9])
    ax_shape, ax_hue, ax_effect, ax_size, ax_hand = (
        panels[k] for k in ("shape", "hue", "effect", "size", "hand"))

    def states(name):
        i = data.index(name)
        return data.variables[i].states, data.codes[:, i]

    def unavailable(ax, *names):
        absent = [n for n in names if discretizer.group(n) is None]
        if absent:
            ax.text(0.5, 0.5, f"no {', '.join(absent)} variable", ha="center",
                    transform=ax.transAxes)
            ax.set_axis_off()
        return bool(absent)

    if not unavailable(ax_shape, "Shape"):
        x = discretize.numeric_columns(frame, ("roundness", "eccentricity"), positions, source)
        names, codes = states("Shape")
        for s, name in enumerate(names):
            ax_shape.scatter(*x[codes == s].T, marker=_CLUSTER_MARKERS[s % 8], label=name)
        ax_shape.set(xlabel="roundness", ylabel="eccentricity", title="(a) Shape")
        ax_shape.legend()

    if not unavailable(ax_hue, "Color"):
        group = discretizer.group("Color")
        values = discretize.numeric_columns(frame, group.columns, positions, source)
        hist = discretize.normalised_rows(values, group.columns[0], positions, source)
        names, codes = states("Color")
        for s, name in enumerate(names):
            colour = name.rstrip("0123456789")
            lines = ax_hue.plot(hist[codes == s].T, color=colour, alpha=0.3,
                                linestyle=("-", "--", ":", "-.")[s % 4])
            if lines:
                lines[0].set_label(name)
        ax_hue.set(xlabel="hue bin", ylabel="fraction of pixels", title="(b) Color")
        ax_hue.legend()

    if not unavailable(ax_effect, "ObjVel", "Contact"):
        _effect_panel(ax_effect, frame, positions, source, discretizer, "ObjVel", "Contact",
                      "(c) ObjVel and Contact")

    if not unavailable(ax_size, "Size"):
        x = discretize.numeric_columns(frame, ("size",), positions, source)[:, 0]
        names, codes = states("Size")
        ax_size.hist([x[codes == s] for s in range(len(names))], bins=30, stacked=True,
                     label=list(names))
        for cut in discretizer.group("Size").boundaries():
            ax_size.axvline(cut, color="k", linestyle="--")
        ax_size.set(xlabel="size", ylabel="trials", title="(d) Size")
        ax_size.legend()

    if not unavailable(ax_hand, "HandVel", "ObjHandVel"):
        _effect_panel(ax_hand, frame, positions, source, discretizer, "HandVel", "ObjHandVel",
                      "(e) HandVel and ObjHandVel")

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _percent_error_bars(mean, std) -> np.ndarray:
    """`errorbar`'s yerr (2 x n: below, above) for mean ± std cut to [0, 100]: a share of
    wrong actions is never negative, so a spread larger than the mean stops at 0%."""
    mean, std = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    return np.array([np.minimum(std, mean), np.minimum(std, 100 - mean)])


def plot_figure_5_16(result: dict, path: str | Path):
    """The curve as a PNG (a bare matplotlib Figure renders with Agg, no pyplot state), the
    standard deviation over trials as error bars within [0, 100]. Returns the figure."""
    from matplotlib.figure import Figure

    rates = 100 * np.asarray(result["error_rates"])
    fig = Figure(figsize=(5, 3.5))
    ax = fig.subplots()
    ax.errorbar(rates, result["wrong_percent"],
                yerr=_percent_error_bars(result["wrong_percent"], result["wrong_percent_std"]),
                marker="o", capsize=3, label="posterior-mean reward")
    ax.plot(rates, result["wrong_percent_map"], marker="s", linestyle="--", label="MAP reward")
    ax.set_xlabel("action recognition error (%)")
    ax.set_ylabel("wrong actions in learned policy (%)")
    ax.set_title(f"Fig. 5.16 ({result['trials']} trials per rate)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return fig


def plot_watching(result: dict, path: str | Path, min_probability: float = 0.2) -> None:
    """Learning by observation: per learner (`watching.learning_by_observation`) the
    leave-one-out action recognition on the own trials (with and without contact), the
    held-out own table's log-likelihood per row, and the probability of every edge that
    some learner gives at least `min_probability`."""
    plt = _pyplot()
    learners = list(result["learners"])
    values = list(result["learners"].values())
    edges = sorted({e for v in values for e, p in v["edges"].items() if p >= min_probability})
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2),
                             gridspec_kw={"width_ratios": [1.1, 0.8, 1.6]})
    x = np.arange(len(learners))
    for k, (key, label) in enumerate((("loo_with_contact", "with contact"),
                                      ("loo_without_contact", "without contact"))):
        axes[0].bar(x + (k - 0.5) * 0.38, [100 * v[key] for v in values], 0.38, label=label)
    axes[0].set_ylabel("LOO action recognition on own trials (%)")
    axes[0].set_ylim(0, 105)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].bar(x, [v["held_out_log_likelihood_per_row"] for v in values], 0.6, color="0.5")
    axes[1].set_ylabel(f"held-out log-likelihood per row ({result['n_held_out']} own trials)")
    for ax in axes[:2]:
        ax.set_xticks(x, [n.replace(" + ", "\n+ ") for n in learners], fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    y = np.arange(len(edges))
    for k, (name, v) in enumerate(zip(learners, values)):
        axes[2].barh(y + (k - (len(learners) - 1) / 2) * 0.8 / len(learners),
                     [v["edges"].get(e, 0.0) for e in edges], 0.8 / len(learners), label=name)
    axes[2].set_yticks(y, edges, fontsize=8)
    axes[2].invert_yaxis()
    axes[2].set_xlim(0, 1)
    axes[2].set_xlabel("edge posterior probability")
    axes[2].legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    axes[2].grid(alpha=0.3, axis="x")
    fig.suptitle("Learning by observation: own trials, watched ones (no action, no contact)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_active_learning(results: dict, path: str | Path):
    """Active against random questions (`imitation.active.active_learning_experiments`): one
    panel per task and recognition error rate, the learned policy's wrong states (mean over
    the learners, solid) and the entropy of the optimal action summed over the states
    (dashed, right axis) against the demonstrations, with each strategy's median number of
    demonstrations until the policy is optimal for good (dotted). Drawn on a bare
    matplotlib Figure (no pyplot state to close).

    Args:
        results: {task: {error rate: `active_learning_curves` result}}.
        path: The PNG to write.
    """
    from matplotlib.figure import Figure

    cases = [(task, rate, curves) for task, by_rate in results.items()
             for rate, curves in by_rate.items()]
    fig = Figure(figsize=(4.6 * min(len(cases), 2), 3.4 * ((len(cases) + 1) // 2)))
    axes = np.atleast_1d(fig.subplots((len(cases) + 1) // 2, min(len(cases), 2))).ravel()
    colours = {"active": "tab:blue", "random": "tab:orange"}
    for ax, (task, rate, curves) in zip(axes, cases):
        right = ax.twinx()
        medians = []
        for strategy, colour in colours.items():
            c = curves[strategy]
            n = np.arange(1, len(c["mean_wrong_states"]) + 1)
            ax.plot(n, c["mean_wrong_states"], color=colour, label=f"{strategy}: wrong states")
            right.plot(n, c["mean_entropy"], color=colour, linestyle="--", alpha=0.6)
            median = c["demonstrations_to_optimal"]["median"]
            medians.append("-" if median is None else f"{median:g}")
            if median is not None:
                ax.axvline(median, color=colour, linestyle=":")
        ax.set_xlabel("demonstrations")
        ax.set_ylabel("wrong states (mean)")
        right.set_ylabel("entropy, summed (dashed)")
        ax.set_title(f"{task}, {100 * float(rate):.0f}% errors: median {medians[0]} vs "
                     f"{medians[1]}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[len(cases):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


STRATEGY_STYLE = {"random": dict(color="0.45", marker="o"), "active": dict(color="C3",
                                                                            marker="s")}


def _strategy_curves(ax, points, per_seed: dict, ylabel: str, title: str, log: bool = False):
    """Each strategy's mean curve over its seeds, the band one standard deviation wide; a
    point no seed scored (e.g. leave-one-out on fewer than 3 rows) is left out."""
    for strategy, curves in per_seed.items():
        values = np.asarray(curves, dtype=float)
        with warnings.catch_warnings():         # all-NaN columns: NaN, not a warning
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
        ax.plot(points, mean, label=f"{strategy} ({len(values)} seeds)", markersize=3,
                **STRATEGY_STYLE[strategy])
        ax.fill_between(points, mean - std, mean + std, alpha=0.15,
                        color=STRATEGY_STYLE[strategy]["color"])
    if log:
        from matplotlib.ticker import FormatStrFormatter, LogLocator
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(LogLocator(subs=(2, 3, 5)))
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
        ax.tick_params(axis="y", which="minor", labelsize=7)
    ax.set_xlabel("trials")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_curiosity(result: dict, path: str | Path):
    """Curious against random exploration (`experiments.curiosity`): per world given as a
    network the KL of the learned network to the world; for the playground, when
    `result` has it, the held-out log-likelihood of the effects and the recognition of
    the action. `result`: {"worlds": {name: world_learning_curves}, "playground":
    playground_learning_curves or None}. Returns the (saved) figure."""
    from matplotlib.figure import Figure
    worlds = result.get("worlds", {})
    playground = result.get("playground")
    columns = max(len(worlds), 3 if playground else 1)
    rows = (1 if worlds else 0) + (1 if playground else 0)
    fig = Figure(figsize=(4.4 * columns, 3.6 * rows))
    grid = np.atleast_2d(fig.subplots(rows, columns, squeeze=False))
    for ax in grid.ravel():
        ax.set_visible(False)
    axes = list(grid[0, :len(worlds)]) + (list(grid[-1, :3]) if playground else [])
    for ax in axes:
        ax.set_visible(True)
    for ax, (name, curves) in zip(axes, worlds.items()):
        _strategy_curves(ax, curves["points"], curves["kl"], "KL(world || learned), nats",
                         f"{name}: {curves['variables']} variables, roots "
                         f"{', '.join(curves['roots'])}", log=True)
    if playground:
        runs = playground["runs"]
        per_row = {s: [np.asarray(r["held_out_conditional_log_likelihood"]) /
                       playground["held_out_rows"] for r in rs] for s, rs in runs.items()}
        _strategy_curves(axes[-3], playground["points"], per_row,
                         "log P(effects | action, λ, object) per row",
                         f"playground: {playground['held_out_rows']} held-out trials")
        for ax, key, what in ((axes[-2], "loo", "leave-one-out, own trials"),
                              (axes[-1], "held_out_recognition", "held-out trials")):
            _strategy_curves(ax, playground["points"],
                             {s: [100 * np.asarray(r[key], dtype=float) for r in rs]
                              for s, rs in runs.items()},
                             "action recognized (%)", f"playground: recognition, {what}")
    fig.suptitle("Curious (active) against random exploration", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return fig
