"""scripts/check-chapter.py passes the stored default run and names each shortfall."""

import json

import pytest

from baltazar_drake.experiments.reproduce import headline


@pytest.fixture()
def results(stored_run):
    stored = json.loads(stored_run.read_text())
    return headline(stored["results"], stored["walls"], 300)


@pytest.fixture()
def run(tmp_path, capsys, script):
    """check-chapter on `results` written to a file: (exit code, stdout, stderr)."""
    def check(results):
        path = tmp_path / "results.json"
        path.write_text(json.dumps(results))
        code = script("check-chapter").main([str(path)])
        out, err = capsys.readouterr()
        return code, out, err
    return check


def test_the_stored_default_run_meets_the_chapter(results, run):
    code, out, _ = run(results)
    assert code == 0 and "all 8 checks of the chapter met" in out


@pytest.mark.parametrize("change, named", [
    (lambda r: r.update(loo_accuracy_with_contact=0.93), "LOO recognition of the action, with"),
    (lambda r: r.update(loo_accuracy_without_contact=0.80), "without contact"),
    (lambda r: r.update(color_edge_probability=0.4), "Color's largest edge"),
    (lambda r: r["table54_demo1_policy"].update({"box|box": "TpL"}), "Demo1"),
    (lambda r: r["table54_demo2_policy"].update({"empty|box": "TcR"}), "Demo2"),
    (lambda r: r["fig516"].update({"0.15": 3.5}), "Fig. 5.16"),
    (lambda r: r.update(recycling_cleared=14), "recycling game cleared"),
    (lambda r: r["demonstrator_recognition"].update(tap=0.8), "demonstrator's actions"),
])
def test_each_shortfall_fails_and_is_named(results, run, change, named):
    change(results)
    code, out, err = run(results)
    assert code == 1 and named in err and "FAIL" in out
    assert out.count("FAIL") == 1
