"""The type stubs of arcade._native list exactly what the module defines."""

import ast
import inspect
import pathlib

import arcade
from arcade import _native

STUB = pathlib.Path(arcade.__file__).parent / "_native.pyi"


def stub_names():
    tree = ast.parse(STUB.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {
                n.name for n in node.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            }
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
    return top, members


def test_stub_matches_module():
    top, members = stub_names()
    public = {n for n in dir(_native) if not n.startswith("_")} | {"__version__"}
    assert top == public, f"missing in stub: {public - top}; extra in stub: {top - public}"
    for cls, names in members.items():
        obj = getattr(_native, cls)
        if isinstance(obj, type) and issubclass(obj, BaseException):
            continue
        actual = {n for n, _ in inspect.getmembers(obj) if not n.startswith("_")}
        declared = {n for n in names if not n.startswith("_")}
        assert declared == actual, f"{cls}: missing {actual - declared}, extra {declared - actual}"


def test_py_typed_ships():
    assert (pathlib.Path(arcade.__file__).parent / "py.typed").exists()
