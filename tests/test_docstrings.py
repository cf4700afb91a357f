"""numpydoc-style check of the public API docstrings of ``controller`` and ``planner``.

Every public function or class named in ``controller.__all__`` / ``planner.__all__``
has a docstring whose first line is a one-line summary ending with a period. A
function that takes arguments or returns a value has a ``Parameters`` or ``Returns``
section (a ``Yields`` section counts for generators and context managers), and the
names listed under ``Parameters`` are real parameters of its signature (no stale
documentation). Public methods of public classes have a one-line summary.
"""

from __future__ import annotations

import inspect
import re

import pytest

import controller
import planner

SECTION = re.compile(
    r"^\s*(Parameters|Returns|Yields|Raises|Attributes|Examples|Notes)\s*\n\s*-{3,}", re.M
)


def _public(module):
    for name in module.__all__:
        obj = getattr(module, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield f"{module.__name__}.{name}", obj


API = sorted({qual: obj for m in (controller, planner) for qual, obj in _public(m)}.items())


def _summary_problem(doc: str | None) -> str | None:
    if not doc or not doc.strip():
        return "no docstring"
    lines = inspect.cleandoc(doc).splitlines()
    if not lines[0].strip():
        return "empty first line"
    if len(lines) > 1 and lines[1].strip():
        return f"summary runs over one line: {lines[0]!r} / {lines[1]!r}"
    if not lines[0].rstrip().endswith("."):
        return f"summary does not end with a period: {lines[0]!r}"
    return None


def _sections(doc: str) -> dict[str, str]:
    text = inspect.cleandoc(doc)
    found = list(SECTION.finditer(text))
    out = {}
    for k, match in enumerate(found):
        end = found[k + 1].start() if k + 1 < len(found) else len(text)
        out[match.group(1)] = text[match.end() : end]
    return out


def _documented_names(block: str) -> set[str]:
    names = set()
    for line in block.splitlines():
        if line and not line[0].isspace():  # "name : type" lines start at column 0
            head = line.split(":")[0]
            for part in head.split(","):
                part = part.strip().lstrip("*")
                if part.isidentifier():
                    names.add(part)
    return names


@pytest.mark.parametrize(("qualname", "obj"), API, ids=[q for q, _ in API])
def test_public_docstring(qualname, obj):
    """Summary line; Parameters/Returns where values go in or out; no stale parameter names."""
    problem = _summary_problem(obj.__doc__)
    assert problem is None, f"{qualname}: {problem}"
    if inspect.isclass(obj):
        for name, member in vars(obj).items():
            if name.startswith("_") or not inspect.isfunction(member):
                continue
            problem = _summary_problem(member.__doc__)
            assert problem is None, f"{qualname}.{name}: {problem}"
        return
    sig = inspect.signature(obj)
    params = [
        p.name
        for p in sig.parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.name not in ("self", "cls")
    ]
    returns = sig.return_annotation not in (None, "None", inspect.Signature.empty)
    sections = _sections(obj.__doc__)
    if params or returns:
        assert {"Parameters", "Returns", "Yields"} & set(sections), (
            f"{qualname}: takes {params or 'nothing'} and returns "
            f"{sig.return_annotation if returns else 'nothing'}, but has no Parameters or "
            f"Returns section"
        )
    if "Parameters" in sections:
        stale = (
            _documented_names(sections["Parameters"])
            - set(params)
            - {p.name for p in sig.parameters.values()}
        )
        assert not stale, f"{qualname}: documents parameters not in the signature: {sorted(stale)}"


def test_api_is_not_empty():
    """The check covers the public API (guards against an empty __all__)."""
    assert len(API) >= 30
