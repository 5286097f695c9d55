"""Every bad input to the `baltazar` command ends in one line that names what is wrong, with
exit code 2 and no traceback, before any work starts; and nothing is left half-written.

One test per class of bad input (outputs that cannot be written, unreadable tables, values
out of range, names given twice, silently-wrong tables, unreachable schedulers), then
property-based fuzzing of tables, MDPs and demonstrations."""

import json
import string

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from baltazar_drake.affordances.synthetic import playground_trials
from baltazar_drake.cli import main

REAL_ROOTS = "Action,Color,Shape,Size"


def one_clear_line(capsys, argv, *expected):
    """Runs the command; asserts exit 2, one stderr line containing `expected`, no traceback."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    for text in expected:
        assert text in lines[0], (text, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "trials.csv"
    playground_trials(60, seed=3).save(path)
    return path


@pytest.fixture(scope="module")
def model(table, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.json"
    assert main(["learn", str(table), "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def mdp(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("mdp") / "mdp.json"
    assert main(["task", "recycling", "--model", str(model), "--out", str(path)]) == 0
    return path


# ------------------------------------------------------------------ outputs

@pytest.mark.parametrize("option", ["--out", "--plot", "--export"])
def test_an_output_under_a_regular_file_or_naming_a_folder(capsys, tmp_path, table, option):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    argv = ["learn", table, option]
    one_clear_line(capsys, argv + [blocker / "m.json"], option, "is a file, not a folder")
    one_clear_line(capsys, argv + [tmp_path], option, "is a folder")


@pytest.mark.parametrize("argv", [
    ["explore", "--trials", "1", "--out", "{dir}"],
    ["explore", "--trials", "1", "--out", "{dir}/raw.csv", "--record", "{file}/rec.html"],
    ["play", "--policy", "{file}", "--record", "{dir}"],
    ["discretize", "{file}", "--out", "{dir}", "--model", "{dir}/d.json"],
    ["task", "recycling", "--model", "{file}", "--out", "{file}/mdp.json"],
    ["synthetic", "--out", "{dir}"],
    ["reproduce", "--out", "{file}"],
    ["imitate-demos", "--model", "{file}", "--out", "{file}"],
    ["teach", "--model", "{file}", "--teacher", "{file}", "--out", "{file}"],
    ["teach", "--model", "{file}", "--teacher", "{file}", "--out", "{dir}/t", "--record",
     "{file}/rec.html"],
])
def test_every_command_checks_its_outputs_before_it_starts(capsys, tmp_path, argv):
    blocker = tmp_path / "a-file"
    blocker.write_text("{}")
    argv = [a.format(dir=tmp_path, file=blocker) for a in argv]
    one_clear_line(capsys, argv, "argument")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_an_operating_system_error_at_run_time_is_one_line(capsys, tmp_path, table):
    out = tmp_path / "model.json"
    out.mkdir()      # made a folder after the check: the write itself fails
    from baltazar_drake.affordances.model import AffordanceModel
    original = AffordanceModel.save

    def save_into_a_folder(self, path):
        original(self, out)
    AffordanceModel.save = save_into_a_folder
    try:
        one_clear_line(capsys, ["learn", table, "--out", tmp_path / "m.json"], str(out))
    finally:
        AffordanceModel.save = original


# ------------------------------------------------------------------ unreadable tables

@pytest.mark.parametrize("name, content, expected", [
    ("empty.csv", b"", "the file is empty"),
    ("blank.csv", b"\n\n  \n", "the file is empty"),
    ("garbage.parquet", b"not parquet at all", "not a readable Parquet file"),
    ("binary.csv", bytes(range(256)) * 4, "not a text table"),
    ("comma.tsv", b"Action,Shape\ngrasp,ball\ntap,box\n", "tab-separated"),
    ("one.csv", b"Action\ngrasp\ntap\n", "single column"),
    ("ragged.csv", b"Action,Shape\ngrasp,ball,extra\ntap,box\n", "Expected 2 fields"),
    ("dup.csv", b"Action,Action,Shape\ngrasp,tap,ball\ntap,tap,box\n",
     "['Action'] appear more than once"),
    ("noname.csv", b"Action,,Shape\ngrasp,x,ball\ntap,y,box\n", "column 2 of the header"),
    ("kick.csv", b"Action,Shape\ngrasp,ball\ntap,box\nkick,box\n",
     "row 3: unknown action 'kick'"),
    ("header.csv", b"Action,Shape\n", "no rows"),
])
def test_unreadable_or_silently_wrong_tables(capsys, tmp_path, name, content, expected):
    path = tmp_path / name
    path.write_bytes(content)
    one_clear_line(capsys, ["learn", path], str(path), expected)


def test_an_empty_cell_is_unobserved_for_learn_and_an_error_elsewhere(capsys, tmp_path):
    path = tmp_path / "gap.csv"
    path.write_text("Action,Shape\ngrasp,ball\ntap,\ngrasp,box\ntouch,ball\n")
    one_clear_line(capsys, ["evaluate", "loo", path, "--target", "Action"], str(path),
                   "column 'Shape', row 2")
    assert main(["learn", str(path), "--json"]) == 0        # EM: the cell is unobserved
    assert json.loads(capsys.readouterr().out)["diagnostics"]["em"]["unobserved_cells"] == 1


def test_none_na_and_null_are_state_names_not_missing(capsys, tmp_path):
    path = tmp_path / "states.csv"
    path.write_text("Action,Hint\n" + "grasp,None\ntap,NA\ntouch,null\n" * 5)
    assert main(["learn", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rows"] == 15
    model = tmp_path / "m.json"
    assert main(["learn", str(path), "--out", str(model)]) == 0
    capsys.readouterr()
    assert main(["query", str(model), "--target", "Hint", "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["distribution"]) == {"NA", "None", "null"}


def test_a_demonstration_file_that_is_empty_or_names_unknown_things(capsys, tmp_path, mdp):
    demo = tmp_path / "demo.csv"
    for content, expected in [("", "the file is empty"),
                              ("state,action\n", "no rows"),
                              ("state,act\nx,y\n", "missing column(s) ['action']"),
                              ("state,action\nnowhere,GL\n", "row 1: unknown state 'nowhere'")]:
        demo.write_text(content)
        one_clear_line(capsys, ["imitate", "--mdp", mdp, "--demo", demo], str(demo), expected)


# ------------------------------------------------------------------ values out of range

@pytest.mark.parametrize("argv, expected", [
    (["evaluate", "convergence", "{table}", "--lengths", "abc"], "'abc' is not a whole number"),
    (["evaluate", "convergence", "{table}", "--lengths", "10,,20"], "empty name"),
    (["evaluate", "convergence", "{table}", "--lengths", "0,10"], "0: give 1 or more"),
    (["imitation-experiments", "--model", "{model}", "--trials", "0"], "--trials: 0"),
    (["imitation-experiments", "--model", "{model}", "--trials", "-2"], "--trials: -2"),
    (["synthetic", "--out", "{tmp}/s.csv", "--trials", "-3"], "--trials: -3"),
    (["synthetic", "--out", "{tmp}/s.csv", "--trials", "0"], "--trials: 0"),
    (["imitate", "--mdp", "{mdp}", "--demo", "{table}", "--eta", "inf"], "--eta: inf"),
    (["imitate", "--mdp", "{mdp}", "--demo", "{table}", "--eta", "nan"], "--eta: nan"),
    (["imitate", "--mdp", "{mdp}", "--demo", "{table}", "--eta", "-1"], "--eta: -1"),
    (["imitate", "--mdp", "{mdp}", "--demo", "{table}", "--steps", "0"], "--steps: 0"),
    (["learn", "{table}", "--ess", "inf"], "--ess: inf"),
    (["learn", "{table}", "--ess", "-5"], "--ess: -5"),
    (["learn", "{table}", "--samples", "0"], "--samples: 0"),
    (["learn", "{table}", "--burn-in", "-1"], "--burn-in: -1 is below 0"),
    (["learn", "{table}", "--chains", "x"], "'x' is not a whole number"),
    (["learn", "{table}", "--roots", ",,"], "--roots: ',,' has an empty name"),
    (["learn", "{table}", "--roots", "Action,Action"], "names Action twice"),
    (["explore", "--out", "{tmp}/r.csv", "--workers", "0"], "--workers: 0"),
    (["query", "{model}", "--target", "Action", "--evidence", "ObjVel=fast,ObjVel=slow"],
     "gives ObjVel more than once"),
    (["query", "{model}", "--target", "Action,,Shape"], "empty name"),
    (["query", "{tmp}/no-model.json", "--target", "Action"], "no such file"),
    (["learn", "{tmp}"], "is a folder, not a file"),
])
def test_option_values_out_of_range(capsys, tmp_path, table, model, mdp, argv, expected):
    argv = [a.format(table=table, model=model, mdp=mdp, tmp=tmp_path) for a in argv]
    one_clear_line(capsys, argv, expected)
    assert list(tmp_path.iterdir()) == []


def test_empty_roots_mean_none_and_absent_roots_the_catalogue(capsys, table):
    assert main(["learn", str(table), "--roots", "", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["roots"] == []
    assert main(["learn", str(table), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["roots"]


# ------------------------------------------------------------------ the network

@pytest.mark.parametrize("address, expected", [
    ("foo", "not an address of the form"),
    ("tcp://host", "not an address of the form"),
    ("tcp://host:99999", "not an address of the form"),
    ("smtp://host:25", "unknown protocol 'smtp'"),
])
def test_a_malformed_scheduler_address(capsys, tmp_path, address, expected):
    one_clear_line(capsys, ["explore", "--out", tmp_path / "r.csv", "--scheduler", address],
                   "--scheduler", expected)


@pytest.mark.slow
def test_an_unreachable_scheduler_fails_before_any_table_is_written(capsys, tmp_path):
    import socket
    with socket.socket() as s:      # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "raw.csv"
    one_clear_line(capsys, ["explore", "--trials", "1", "--out", out, "--scheduler",
                            f"tcp://127.0.0.1:{port}"], "cannot connect to a Dask scheduler")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def _listening_addresses(port: int) -> set[str]:
    """The IPv4 addresses on which this machine listens on `port` (/proc/net/tcp)."""
    found = set()
    for line in open("/proc/net/tcp").read().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        ip, p = local.split(":")
        if state == "0A" and int(p, 16) == port:      # 0A: LISTEN
            found.add(".".join(str(int(ip[k:k + 2], 16)) for k in (6, 4, 2, 0)))
    return found


def test_meshcat_listens_on_the_loopback_interface_only():
    from systems.station import StartMeshcat
    meshcat = StartMeshcat()
    assert meshcat.web_url().startswith("http://localhost:")
    assert _listening_addresses(meshcat.port()) == {"127.0.0.1"}


# ------------------------------------------------------------------ fuzzing

cells = st.text(alphabet=string.ascii_letters + string.digits + " ,;\t\"'?\n-.", max_size=6)
FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def assert_clear_or_fine(capsys, argv):
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err


@FUZZ
@given(rows=st.lists(st.lists(cells, min_size=1, max_size=4), min_size=0, max_size=12),
       suffix=st.sampled_from([".csv", ".tsv"]), raw=st.binary(max_size=40))
def test_fuzzed_tables_end_in_one_line_or_a_model(capsys, tmp_path, rows, suffix, raw):
    path = tmp_path / f"t{suffix}"
    sep = "\t" if suffix == ".tsv" else ","
    path.write_bytes("\n".join(sep.join(r) for r in rows).encode() + raw)
    assert_clear_or_fine(capsys, ["learn", path, "--method", "exact", "--roots", ""])


json_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner,
                                                                max_size=4), max_leaves=12)


@FUZZ
@given(data=st.data())
def test_fuzzed_mdps_and_demonstrations_end_in_one_line(capsys, tmp_path, mdp, data):
    good = json.loads(mdp.read_text())
    broken = dict(good)
    key = data.draw(st.sampled_from(sorted(good) + ["extra"]))
    broken[key] = data.draw(json_values)
    path = tmp_path / "mdp.json"
    path.write_text(json.dumps(broken))
    demo = tmp_path / "demo.csv"
    states = st.sampled_from(good["states"]) | st.text(max_size=4)
    actions = st.sampled_from(good["actions"]) | st.text(max_size=4)
    pairs = data.draw(st.lists(st.tuples(states, actions), max_size=4))
    demo.write_text("state,action\n" + "".join(f"{x},{a}\n" for x, a in pairs))
    for m in (path, mdp):
        assert_clear_or_fine(capsys, ["imitate", "--mdp", m, "--demo", demo, "--steps", "20",
                                      "--chains", "1"])
