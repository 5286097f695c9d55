"""Figures of the affordance experiments (baltazar_drake/experiments/figures.py), measured
at the size the report shows them."""

import re
from itertools import combinations
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.experiments import report
from baltazar_drake.experiments.figures import plot_structures

MODEL = Path(__file__).parent / "data" / "simulated-model.json"
FIGURE_MARGINS_PX = 2 * 40      # a browser's default <figure> margins, left and right
TABLE_TEXT_PX = 14              # the report's table text: 0.88 em of 16 px


def shown_scale(png: Path) -> float:
    """How much the report scales the image `png` down: to the page's width (its CSS
    max-width) less the figure's margins, never up."""
    page = int(re.search(r"body \{[^}]*max-width: (\d+)px", report._STYLE).group(1))
    return min(1.0, (page - FIGURE_MARGINS_PX) / Image.open(png).width)


def test_fig_5_9_node_names_are_as_large_as_the_reports_text(tmp_path):
    model = AffordanceModel.load(MODEL)
    path = tmp_path / "fig-5-9.png"
    fig = plot_structures(model, path)
    renderer = FigureCanvasAgg(fig).get_renderer()
    scale = shown_scale(path)
    networks = [ax for ax in fig.axes if ax.texts]
    assert len(networks) == 3
    for ax in networks:
        nodes = {t.get_text(): t for t in ax.texts if t.get_bbox_patch() is not None}
        assert set(nodes) == set(model.names)
        for name, text in nodes.items():
            assert text.get_window_extent(renderer).height * scale >= TABLE_TEXT_PX, name
            text.update_bbox_position_size(renderer)
        boxes = {n: t.get_bbox_patch().get_window_extent(renderer) for n, t in nodes.items()}
        assert all(fig.bbox.contains(b.x0, b.y0) and fig.bbox.contains(b.x1, b.y1)
                   for b in boxes.values())
        overlapping = [(a, b) for a, b in combinations(boxes, 2)
                       if boxes[a].overlaps(boxes[b])]
        assert not overlapping
