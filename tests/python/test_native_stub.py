"""addon/facetensor/_native.pyi matches the compiled module: the same public names in every
stage and class, and (with pybind11-stubgen installed) the very text it regenerates."""
import ast
import importlib.util
import inspect
import os
import sys

import pytest

from facetensor import _native

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STUB = os.path.join(ROOT, "addon", "facetensor", "_native.pyi")


def stub_tree():
    with open(STUB) as f:
        return ast.parse(f.read())


def names_in(body):
    """Public names a stub class body defines: nested classes, methods, attributes."""
    out = {}
    for node in body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return {k: v for k, v in out.items() if not k.startswith("_")}


def public(obj):
    return {n for n in vars(obj) if not n.startswith("_")}


def test_every_stage_and_class_in_the_stub_and_back():
    stages = names_in(stub_tree().body)
    runtime = {n for n, v in vars(_native).items() if inspect.ismodule(v) and not n.startswith("_")}
    assert set(stages) == runtime
    for stage, node in stages.items():
        module = getattr(_native, stage)
        in_stub = names_in(node.body)
        assert set(in_stub) == public(module), stage
        for name, member in in_stub.items():
            if isinstance(member, ast.ClassDef):
                assert set(names_in(member.body)) == public(getattr(module, name)), f"{stage}.{name}"


@pytest.mark.skipif(importlib.util.find_spec("pybind11_stubgen") is None,
                    reason="pybind11-stubgen (requirements-dev.txt) is not installed")
def test_the_stub_is_what_stubgen_writes():
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import native_stub
    finally:
        sys.path.pop(0)
    with open(STUB) as f:
        assert f.read() == native_stub.generate(), "out of date: run python3 scripts/native_stub.py"
