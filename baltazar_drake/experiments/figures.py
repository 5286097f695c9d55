"""Figures of the affordance experiments (matplotlib, Agg): Fig. 5.8b, 5.9 a-d, 5.10, 5.11."""

from __future__ import annotations

from pathlib import Path

import numpy as np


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
