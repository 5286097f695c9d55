"""What a user copies runs: every ```python block of the README, each script of examples/
and the notebook tour, as they stand, from the checkout."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README_BLOCKS = re.findall(r"^```python\n(.*?)^```", (ROOT / "README.md").read_text(),
                           re.MULTILINE | re.DOTALL)
# What each README block prints when it did its job, in the README's order.
README_SAYS = ["'obj_vel'", "ok - recording in out/grasp.html", "what made it move fast",
               "acceptance"]

pytestmark = pytest.mark.slow


def run(args, cwd=ROOT, timeout=600):
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_the_readme_has_the_python_blocks_this_test_knows():
    assert len(README_BLOCKS) == len(README_SAYS)


@pytest.mark.parametrize("index", range(len(README_SAYS)))
def test_readme_python_block_runs(index, real_trials_path):
    out = run(["-c", README_BLOCKS[index]])
    assert README_SAYS[index] in out, out


def test_grasp_example_reports_the_effects():
    out = run(["examples/grasp.py", "--object", "box_blue_small", "--action", "tap",
               "--height", "0.02"])
    assert "tap on box_blue_small at λ = 0.02 m: done after" in out
    for name in ("obj_vel", "hand_vel", "obj_hand_vel", "contact"):
        assert re.search(rf"^  {name} +-?\d+\.\d\d$", out, re.MULTILINE), out


def test_meshcat_example_saves_a_recording(tmp_path):
    html = tmp_path / "trial.html"
    out = run(["examples/grasp_in_meshcat.py", "--action", "touch", "--out", str(html)])
    assert "touch on box_blue_small: ok" in out and "Meshcat is at http://" in out
    assert html.stat().st_size > 100_000 and "<html" in html.read_text()[:2000].lower()


def test_learn_and_query_example_answers_the_three_queries(tmp_path, real_trials_path):
    model = tmp_path / "model.json"
    out = run(["examples/learn_and_query.py", str(real_trials_path), "--out", str(model)])
    assert "learned from 254 trials" in out and "Action -> Contact" in out
    assert re.search(r"recognition: P\(Action \| ObjVel=fast, HandVel=slow\) = "
                     r"grasp 0\.\d\d, tap 0\.9\d, touch 0\.\d\d", out), out
    assert "planning: to make an object move fast, tap the small circle" in out
    assert model.is_file()


def test_birl_example_generalises_to_states_not_shown(real_trials_path):
    out = run(["examples/birl.py", str(real_trials_path)])
    assert "6 pairs shown, the policy learned for all 17 states" in out
    learned = dict(re.findall(r"^(\S+\|\S+) +(\w+) ", out, re.MULTILINE))
    assert learned["small_ball|small_ball"].startswith("Tp")       # not shown: tap a ball
    corridor = re.search(r"corridor, learned policy: (.*)", out).group(1)
    assert corridor.count("'right'") == 5


def test_logger_example_logs_every_phase_in_order():
    out = run(["examples/logger.py", "--action", "touch"])
    phases = re.findall(r"^ +\d+\.\d\d s  (\w+)$", out, re.MULTILINE)
    assert phases == ["idle", "init", "approach", "act", "return", "observe", "done"]
    assert re.search(r"hand tracked in \d+ camera frames", out)


def test_the_tour_notebook_runs_headless(real_trials_path):
    import nbclient
    import nbformat
    notebook = nbformat.read(ROOT / "examples" / "tour.ipynb", as_version=4)
    assert all(not cell.get("outputs") for cell in notebook.cells), "outputs committed"
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    text = "".join(o.get("text", "") for cell in notebook.cells
                   for o in cell.get("outputs", []) if o.get("output_type") == "stream")
    assert "grasp  ok" in text and "tap    ok" in text and "touch  ok" in text
    assert "acceptance" in text                                      # BIRL's summary
    images = [o for cell in notebook.cells for o in cell.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert len(images) == 1                                          # the eye's view
