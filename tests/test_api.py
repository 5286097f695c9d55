"""The public API: what `import baltazar_drake` and `import systems` offer by name, loaded
on first use, each name documented in one format (Google style: Args, Returns)."""

import inspect
import subprocess
import sys

import pytest

import baltazar_drake
import systems

PUBLIC = [(baltazar_drake, name) for name in baltazar_drake.__all__] + \
         [(systems, name) for name in systems.__all__]


def test_importing_the_package_loads_no_simulation_or_learning_library():
    code = ("import sys, baltazar_drake, systems; "
            "print(sorted(m for m in ('pydrake', 'pandas', 'pgmpy', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_every_public_name_resolves_and_lists_in_dir():
    for package, name in PUBLIC:
        assert getattr(package, name) is not None, name
        assert name in dir(package)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        baltazar_drake.not_a_name


def _parameters(obj) -> list[str]:
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):          # a pybind11 base's __init__
        return []
    return [p for p in signature.parameters if p not in ("self", "args", "kwargs", "kwds")]


def _returns_something(obj) -> bool:
    if inspect.isclass(obj):
        return False
    annotation = inspect.signature(obj).return_annotation
    return annotation not in (None, "None", inspect.Signature.empty)


@pytest.mark.parametrize("package, name", PUBLIC, ids=[f"{p.__name__}.{n}" for p, n in PUBLIC])
def test_public_names_are_documented_with_args_and_returns(package, name):
    obj = getattr(package, name)
    if not callable(obj):
        return                                   # a constant, described where it is defined
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{name} has no docstring"
    if inspect.isclass(obj) and obj.__init__.__doc__ and obj.__init__ is not object.__init__:
        doc += "\n" + (inspect.getdoc(obj.__init__) or "")
    if _parameters(obj):
        assert "Args:" in doc or "Attributes:" in doc, f"{name}: no Args section"
    if _returns_something(obj):
        assert "Returns:" in doc, f"{name}: no Returns section"


def test_the_api_documentation_builds_without_warnings(tmp_path):
    """`make docs`: pdoc over both packages' public names, every annotation resolved."""
    done = subprocess.run([sys.executable, "-m", "pdoc", "--docformat", "google",
                           "--output-directory", str(tmp_path), "baltazar_drake", "systems"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Warn" not in done.stdout + done.stderr, done.stdout + done.stderr
    page = (tmp_path / "systems.html").read_text()
    assert "AddBaltazarLoop" in page and "MakeBaltazarStation" in page
    assert "learn" in (tmp_path / "baltazar_drake.html").read_text()
