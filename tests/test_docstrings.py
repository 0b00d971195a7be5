"""Every public callable has a numpydoc docstring whose ``Parameters`` section matches its signature.

In the manner of python-control's ``docstrings_test.py``: walk the package, take the names each
module lists in ``__all__`` and defines itself, and compare the documented parameters with
``inspect.signature``.  Checked are functions, classes (the parameters of their own ``__init__``,
a dataclass's fields included, documented in the class docstring) and the public methods, class
methods and static methods of those classes.  Exempt are properties (attributes, not callables)
and functions a library puts in a class (pydantic's ``model_post_init``).  A method without a
docstring of its own inherits the one of the method it overrides, as ``inspect.getdoc`` and Sphinx
do.  Parameters whose names start with ``_`` are private, as in python-control, and need not be
documented; ``*args`` and ``**kwargs`` may be documented (as ``*args``, ``**kwargs``) or left out.
The sections are parsed here, with numpydoc's layout rules, so the check needs no extra dependency.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import octocosim

#: Section titles numpydoc knows (numpydoc.docscrape.NumpyDocString).
SECTIONS = {"Parameters", "Returns", "Yields", "Receives", "Raises", "Warns", "Other Parameters", "Attributes",
            "Methods", "See Also", "Notes", "Warnings", "References", "Examples"}


def _modules():
    yield octocosim
    for info in pkgutil.walk_packages(octocosim.__path__, "octocosim."):
        yield importlib.import_module(info.name)


def _own_class_doc(cls) -> str | None:
    doc = cls.__dict__.get("__doc__")
    # a dataclass without a docstring is given its signature as one
    if doc and dataclasses.is_dataclass(cls) and doc.startswith(f"{cls.__name__}("):
        return None
    return doc


def _callables():
    """(label, function, docstring, drop the first parameter) for every public callable."""
    found = []
    for module in _modules():
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if getattr(obj, "__module__", None) != module.__name__:
                continue
            label = f"{module.__name__}.{name}"
            if inspect.isfunction(inspect.unwrap(obj)):  # functools.lru_cache and the like wrap functions
                found.append((label, inspect.unwrap(obj), obj.__doc__, False))
            elif inspect.isclass(obj):
                init = obj.__dict__.get("__init__")
                if inspect.isfunction(init):
                    found.append((label, init, _own_class_doc(obj), True))
                for key, value in obj.__dict__.items():
                    if key.startswith("_"):
                        continue
                    bound = not isinstance(value, staticmethod)
                    if isinstance(value, (staticmethod, classmethod)):
                        value = value.__func__
                    value = inspect.unwrap(value)
                    # pydantic adds functions of its own (model_post_init) to a model's namespace
                    if inspect.isfunction(value) and value.__module__ == module.__name__:
                        found.append((f"{label}.{key}", value, inspect.getdoc(getattr(obj, key)), bound))
    return found


CALLABLES = _callables()


def sections(doc: str) -> dict[str, list[str]]:
    """Lines of each numpydoc section of `doc`, by title: a title line underlined with dashes."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {}
    current = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.strip() and i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            current = line.strip()
            assert current not in out, f"section {current!r} appears twice"
            out[current] = []
            i += 2
            continue
        if current is not None:
            out[current].append(line)
        i += 1
    return out


def documented_parameters(doc: str) -> list[str]:
    """Names in the ``Parameters`` section, in order: each entry is ``name : type`` (or ``a, b : type``)
    at the section's indentation, its description indented below it."""
    names = []
    for line in sections(doc).get("Parameters", []):
        if not line.strip() or line[0].isspace():
            continue
        head = line.split(" : ")[0]
        names += [n.strip() for n in head.split(",") if n.strip()]
    return names


def expected_parameters(fn, drop_first: bool) -> tuple[list[str], dict[str, str]]:
    """Parameters the docstring must list, and the variadic ones it may list (name as documented -> name)."""
    params = list(inspect.signature(fn).parameters.values())
    if drop_first:
        params = params[1:]
    required = [p.name for p in params
                if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and not p.name.startswith("_")]
    optional = {"*" + p.name: p.name for p in params if p.kind is p.VAR_POSITIONAL}
    optional.update({"**" + p.name: p.name for p in params if p.kind is p.VAR_KEYWORD})
    optional.update({p.name: p.name for p in params if p.name.startswith("_")})
    return required, optional


def test_the_walk_finds_the_public_callables():
    labels = {label for label, *_ in CALLABLES}
    assert len(labels) == len(CALLABLES) > 300
    for label in ["octocosim.grasp.metrics.area_error", "octocosim.physics.arm.Arm",
                  "octocosim.physics.arm.Arm.mass_matrix", "octocosim.physics.signals.ArmLayout.of",
                  "octocosim.fmu.fmi_calls.Fmi2Calls.setter", "octocosim.run.loop.Observer.observe"]:
        assert label in labels


@pytest.mark.parametrize("label, fn, doc, drop_first", [pytest.param(*c, id=c[0]) for c in CALLABLES])
def test_docstring_documents_the_signature(label, fn, doc, drop_first):
    assert doc and doc.strip(), f"{label} has no docstring"
    found = sections(doc)
    for title in found:
        assert title in SECTIONS, f"{label}: {title!r} is not a numpydoc section"
    required, optional = expected_parameters(fn, drop_first)
    if not required and "Parameters" not in found:
        return
    got = [optional.get(name, name) for name in documented_parameters(doc)]
    assert len(set(got)) == len(got), f"{label}: parameters documented twice: {got}"
    documented = [name for name in got if name in required]
    unknown = [name for name in got if name not in required and name not in optional.values()]
    assert not unknown, f"{label}: documents {unknown}, which are not in the signature {required}"
    missing = [name for name in required if name not in got]
    assert not missing, f"{label}: the Parameters section lacks {missing}"
    assert documented == required, f"{label}: parameters documented in the order {documented}, not {required}"
