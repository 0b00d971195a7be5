"""Reading YAML that may be hostile: bounded size, nesting and alias expansion; UTF-8 only.

PyYAML's ``safe_load`` constructs only plain data, but it still lets a
600-byte file of nested aliases (a "billion laughs" alias bomb) stand for
billions of values, which whatever walks the data then expands; it recurses
once per nesting level, so a deeply nested file ends in ``RecursionError``;
and a file that is not UTF-8 text fails while being decoded.
:func:`read_yaml_text` and :func:`parse_yaml` refuse all of these with a
one-line :class:`YAMLProblem` before any data is built:

* at most :data:`MAX_BYTES` of input, decoded as UTF-8 (a BOM is allowed;
  UTF-16/32 and binary files are named as such);
* at most :data:`MAX_DEPTH` levels of nesting;
* at most :data:`MAX_ALIASES` aliases, and at most :data:`MAX_NODES` values
  once every alias is expanded (ordinary anchors, such as one link block
  reused for every link of an arm, stay far below it); no recursive aliases.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

__all__ = ["YAMLProblem", "read_yaml_text", "parse_yaml", "MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "MAX_ALIASES"]

#: Largest input file, bytes.
MAX_BYTES = 256 * 1024
#: Deepest nesting of mappings and lists.
MAX_DEPTH = 40
#: Most values (scalars, mappings, lists) the data may hold with every alias expanded.
MAX_NODES = 200_000
#: Most aliases (``*name``) in one document.
MAX_ALIASES = 1000


class YAMLProblem(ValueError):
    """Input that is not acceptable YAML text; the message is one line, without the file name."""


_BOMS = ((b"\x00\x00\xfe\xff", "UTF-32"), (b"\xff\xfe\x00\x00", "UTF-32"),
         (b"\xfe\xff", "UTF-16"), (b"\xff\xfe", "UTF-16"))


def read_yaml_text(path: str | os.PathLike) -> str:
    """The text of a YAML file: at most :data:`MAX_BYTES`, decoded as UTF-8.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Raises
    ------
    FileNotFoundError, OSError
        As :func:`open` does.
    YAMLProblem
        Too large, binary, or not UTF-8 (the message says which byte, where).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "latin1.yaml"
    >>> _ = f.write_bytes("name: caf\\xe9".encode("latin-1"))
    >>> try:
    ...     read_yaml_text(f)
    ... except YAMLProblem as e:
    ...     print(e)
    not UTF-8 text: byte 0xe9 at line 1, column 10 (save the file as UTF-8)
    """
    with open(path, "rb") as f:
        data = f.read(MAX_BYTES + 1)
    if len(data) > MAX_BYTES:
        raise YAMLProblem(f"file is larger than {MAX_BYTES // 1024} KiB: not an octocosim input file")
    return decode_yaml_bytes(data)


def decode_yaml_bytes(data: bytes) -> str:
    """`data` decoded as UTF-8 (with or without a BOM), or a one-line :class:`YAMLProblem`.

    Parameters
    ----------
    data : bytes
        The file's content.
    """
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise YAMLProblem(f"{name} text: octocosim reads UTF-8 (save the file as UTF-8)")
    if b"\x00" in data:
        raise YAMLProblem("binary file (it contains NUL bytes), not YAML text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        column = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise YAMLProblem(f"not UTF-8 text: byte 0x{data[e.start]:02x} at line {line}, column {column} "
                          "(save the file as UTF-8)") from None


#: libyaml's parser when PyYAML has it (six times faster), else PyYAML's own.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _check_structure(text: str) -> None:
    """Refuse deep nesting and too many aliases from the event stream, before anything is composed."""
    depth = aliases = 0
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise YAMLProblem(f"nested more than {MAX_DEPTH} levels deep{_at(event)}")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            aliases += 1
            if aliases > MAX_ALIASES:
                raise YAMLProblem(f"more than {MAX_ALIASES} aliases (*name){_at(event)}")


def _at(event) -> str:
    mark = getattr(event, "start_mark", None)
    return f" (line {mark.line + 1})" if mark is not None else ""


def _expanded_size(root) -> int:
    """Number of values `root` stands for with every alias expanded (stops early past a limit).

    The nesting depth is checked again with the aliases expanded: an alias
    may stand for a value that is itself nested.
    """
    seen: dict[int, tuple[int, int]] = {}
    on_path: set[int] = set()

    def measure(node) -> tuple[int, int]:
        key = id(node)
        if key in seen:
            return seen[key]
        if key in on_path:
            raise YAMLProblem(f"recursive alias{_at(node)}: an alias refers to the value that contains it")
        total, depth = 1, 1
        if isinstance(node, (yaml.SequenceNode, yaml.MappingNode)):
            on_path.add(key)
            children = node.value if isinstance(node, yaml.SequenceNode) else [c for kv in node.value for c in kv]
            for child in children:
                n, d = measure(child)
                total, depth = total + n, max(depth, d + 1)
                if total > MAX_NODES or depth > MAX_DEPTH:
                    break
            on_path.discard(key)
        if depth > MAX_DEPTH:
            raise YAMLProblem(f"nested more than {MAX_DEPTH} levels deep once its aliases are expanded{_at(node)}")
        if total > MAX_NODES:
            raise YAMLProblem(f"holds more than {MAX_NODES} values once its aliases are expanded{_at(node)} "
                              "(an alias bomb?)")
        seen[key] = total, depth
        return seen[key]

    return measure(root)[0]


def parse_yaml(text: str) -> Any:
    """Parse one YAML document with PyYAML's safe constructors, within the limits above.

    Parameters
    ----------
    text : str
        The document.

    Raises
    ------
    YAMLProblem
        Invalid YAML, or over a limit; one line, with the line number where known.

    Examples
    --------
    >>> parse_yaml("links: [&m {length: 0.1}, *m]")
    {'links': [{'length': 0.1}, {'length': 0.1}]}
    >>> bomb = "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\\n" + "".join(
    ...     f"{chr(98 + k)}: &{chr(98 + k)} [" + ", ".join([f"*{chr(97 + k)}"] * 10) + "]\\n" for k in range(8))
    >>> try:
    ...     parse_yaml(bomb)
    ... except YAMLProblem as e:
    ...     print(str(e).split(" (line")[0])
    holds more than 200000 values once its aliases are expanded
    """
    try:
        _check_structure(text)
        loader = _LOADER(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _expanded_size(node)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        raise YAMLProblem(_one_line(e)) from None
    except RecursionError:  # the depth limits come first; this is a last guard
        raise YAMLProblem(f"nested more than {MAX_DEPTH} levels deep") from None


def _one_line(e: yaml.YAMLError) -> str:
    """A PyYAML error as one line: what is wrong and the line it is on."""
    if isinstance(e, yaml.reader.ReaderError):
        char = e.character if isinstance(e.character, int) else ord(e.character[:1] or "\0")
        return f"not valid YAML: control character #x{char:04x} (position {e.position}) is not allowed in YAML text"
    mark = getattr(e, "problem_mark", None)
    where = f" (line {mark.line + 1})" if mark is not None else ""
    problem = getattr(e, "problem", None) or str(e)
    if "maximum nesting depth" in str(problem):  # libyaml's own limit (1000 flow levels) came first
        return f"nested more than {MAX_DEPTH} levels deep{where}"
    context = getattr(e, "context", None)
    text = f"{context}: {problem}" if context else problem
    return f"not valid YAML{where}: " + " ".join(str(text).split())


def read_yaml(path: str | os.PathLike) -> Any:
    """Read and parse a YAML file within the limits (:func:`read_yaml_text`, :func:`parse_yaml`).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    """
    return parse_yaml(read_yaml_text(Path(path)))
