"""Reading a scenario file safely: a regular file, of bounded size, YAML without tricks.

:func:`read_document` refuses, each with a one-line :class:`ScenarioError`:

- a path that is not a regular file (a directory, a FIFO, a device such as
  ``/dev/zero``), before opening it;
- a file larger than :data:`planner.limits.MAX_FILE_BYTES` (stat first, then at most
  that many bytes + 1 are read, so the file is never read whole);
- a key given twice in one mapping (``world: duplicate key (lines 3 and 12)``): the
  second block would silently replace the first, walls and all;
- more than :data:`planner.limits.MAX_ALIASES` aliases, or aliases that expand to
  more than :data:`planner.limits.MAX_ALIAS_EXPANSION` extra nodes (a "billion laughs"
  file), and recursive aliases;
- collections nested deeper than :data:`planner.limits.MAX_DEPTH`.

The checks run on the composed node graph, before any Python object is built, so the
work is linear in the size of the file. Where PyYAML has libyaml, the text is scanned
and parsed in C and only composed in Python; a file that is not well formed is read
again in pure Python for PyYAML's messages.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from planner import limits
from planner.scenario_errors import ScenarioError

__all__ = ["parse_text", "read_document"]


class _Refused(yaml.YAMLError):
    """A YAML document that is well formed but refused.

    ``keyed`` messages start with the key path and are the whole line; the others
    are put after the file's path.
    """

    def __init__(self, message: str, *, keyed: bool = False) -> None:
        super().__init__(message)
        self.keyed = keyed


class _Checks:
    """Counts aliases and nesting while PyYAML composes (a mixin of the loaders below)."""

    _aliases = 0
    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        """PyYAML's hook for each node: refuse too many aliases and too deep a nesting."""
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > limits.MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise _Refused(
                    f"more than {limits.MAX_ALIASES} aliases (line {mark.line + 1}; the cap "
                    "in planner.limits)"
                )
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > limits.MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(
                    f"nested deeper than {limits.MAX_DEPTH} levels (line {mark.line + 1}; the "
                    "cap in planner.limits)"
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _CheckedLoader(_Checks, yaml.SafeLoader):
    """``yaml.SafeLoader`` with the checks: pure Python, PyYAML's own error messages."""


_CParser = getattr(getattr(yaml, "_yaml", None), "CParser", None)

if _CParser is not None:

    class _FastLoader(
        _Checks, yaml.composer.Composer, yaml.constructor.SafeConstructor, yaml.resolver.Resolver,
        _CParser,
    ):  # fmt: skip
        """The same checks on libyaml's events: the scanning and parsing run in C.

        Only composing the nodes stays in Python, so the largest files allowed are read
        several times faster (measured: one polygon of 10^5 vertices 2.6x, 10^4 small
        obstacles 4.8x).
        """

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            yaml.composer.Composer.__init__(self)

else:  # pragma: no cover - PyYAML built without libyaml
    _FastLoader = _CheckedLoader


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _check_graph(root: yaml.Node) -> None:
    """Refuse duplicate keys, recursive aliases, and aliases that expand too far.

    Walks the node graph once (iteratively; shared nodes once), computing the number of
    nodes each node stands for when its aliases are expanded.
    """
    size: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, str, bool]] = [(root, "", False)]
    while stack:
        node, path, done = stack.pop()
        key = id(node)
        if done:
            open_nodes.discard(key)
            children = _children(node)
            size[key] = 1 + sum(size[id(child)] for child, _ in children)
            continue
        if key in size:
            continue
        if key in open_nodes:
            raise _Refused(
                f"{path or 'scenario'}: recursive alias (a node that contains itself)", keyed=True
            )
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                    continue
                line = key_node.start_mark.line + 1
                if key_node.value in seen:
                    raise _Refused(
                        f"{_join(path, key_node.value)}: duplicate key (lines "
                        f"{seen[key_node.value]} and {line})",
                        keyed=True,
                    )
                seen[key_node.value] = line
        stack.append((node, path, True))
        for child, child_path in _children(node, path):
            if id(child) not in size:
                stack.append((child, child_path, False))
    unique = len(size)
    extra = size[id(root)] - unique
    if extra > limits.MAX_ALIAS_EXPANSION:
        raise _Refused(
            f"aliases expand to {extra} more nodes than the file holds, above the cap of "
            f"{limits.MAX_ALIAS_EXPANSION} (planner.limits)"
        )


def _children(node: yaml.Node, path: str = "") -> list[tuple[yaml.Node, str]]:
    """The child nodes of ``node`` with their key paths (keys count as nodes too)."""
    if isinstance(node, yaml.SequenceNode):
        return [(child, f"{path}[{i}]") for i, child in enumerate(node.value)]
    if isinstance(node, yaml.MappingNode):
        out = []
        for key_node, value_node in node.value:
            name = key_node.value if isinstance(key_node, yaml.ScalarNode) else "?"
            out.append((key_node, path))
            out.append((value_node, _join(path, str(name))))
        return out
    return []


def _file_kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _read_text(path: Path) -> str:
    """The file's text, if it is a regular file of at most MAX_FILE_BYTES."""
    cap = limits.MAX_FILE_BYTES
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{path}: expected a scenario file, got {_file_kind(info.st_mode)}")
        if info.st_size > cap:
            raise ScenarioError(
                f"{path}: expected a scenario file of at most {cap} bytes (the cap in "
                f"planner.limits), got {info.st_size} bytes"
            )
        # O_NONBLOCK: if the path was swapped for a FIFO after the stat, do not hang.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):
                raise ScenarioError(f"{path}: expected a scenario file, got a file of another kind")
            data = stream.read(cap + 1)
    except OSError as err:
        raise ScenarioError(
            f"{path}: cannot read the file ({err.__class__.__name__}: {err})"
        ) from None
    if len(data) > cap:
        raise ScenarioError(
            f"{path}: expected a scenario file of at most {cap} bytes (the cap in "
            f"planner.limits), got more"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            f"{path}: cannot read the file ({err.__class__.__name__}: {err})"
        ) from None


def _load(loader_class: type, text: str) -> Any:
    loader = loader_class(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_graph(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def parse_text(text: str, where: str) -> Any:
    """Parse YAML text with the checks above; ``where`` starts every error message.

    The text is read with libyaml's parser; a file it finds not well formed is read
    again by PyYAML's pure-Python parser, whose messages say what was expected.
    """
    try:
        try:
            return _load(_FastLoader, text)
        except _Refused:
            raise
        except yaml.YAMLError:
            return _load(_CheckedLoader, text)
    except _Refused as err:
        raise ScenarioError(str(err) if err.keyed else f"{where}: {err}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not valid YAML: nested too deeply") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ScenarioError(f"{where}: not valid YAML{at}: {problem}") from None


def read_document(path: Path) -> Any:
    """Read and parse the YAML document at ``path`` with every check of this module.

    Parameters
    ----------
    path : Path
        The scenario file.

    Returns
    -------
    object
        The parsed document (a dict for a scenario; None for an empty file).

    Raises
    ------
    ScenarioError
        One line starting with the path.
    """
    return parse_text(_read_text(path), str(path))
