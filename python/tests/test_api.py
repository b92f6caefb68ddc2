"""The stubs and docstrings describe the native module as it is."""

import ast
import pathlib

import lpvmpc
from lpvmpc import _native

STUB = pathlib.Path(lpvmpc.__file__).with_name("_native.pyi")


def stub_names():
    tree = ast.parse(STUB.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            names = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    names.add(item.name)
                elif isinstance(item, ast.AnnAssign):
                    names.add(item.target.id)
            members[node.name] = names
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
    return top, members


def test_every_native_name_has_a_stub_and_a_docstring():
    top, members = stub_names()
    public = {n for n in dir(_native) if not n.startswith("_")} | {"__version__"}
    assert public == top, public ^ top
    for cls in ("Problem", "Table"):
        native = {n for n in dir(getattr(_native, cls)) if not n.startswith("_")}
        assert native == members[cls] - {"__init__"}, native ^ (members[cls] - {"__init__"})
        for n in native:
            assert getattr(getattr(_native, cls), n).__doc__, f"{cls}.{n} has no docstring"
    for fn in ("compile", "simulate", "keygen"):
        assert getattr(lpvmpc, fn).__doc__
    assert set(lpvmpc.__all__) >= top - {"__version__"}
