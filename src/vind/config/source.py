"""Reading YAML with positions, and resolving ``extends``.

A file is parsed with ruamel.yaml (YAML 1.2) into its node tree, and the node tree is turned into
plain Python data (dicts, lists, str, int, float, bool, None) while the position of every key and
value is recorded by key path. Doing the construction ourselves (instead of ruamel's constructor)
lets every duplicate key be reported, not just the first, and keeps positions for scalars too.

``extends`` names base files relative to the file naming them; they are parsed the same way and
deep-merged (mappings merge key by key, anything else is replaced; later wins; a mapping tagged
``!replace`` replaces instead of merging). The positions follow the values: a value that came
from a base file points into that file.
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from vind.config.text import KeyPath, dotted, show
from vind.errors import ConfigError

__all__ = [
    "Document",
    "Mark",
    "Problem",
    "child",
    "config_error",
    "load_document",
    "merge",
    "parse_text",
    "read_config_text",
    "sort_problems",
]

_TAG = "tag:yaml.org,2002:"
_MERGE = _TAG + "merge"
#: Tag of a mapping that replaces the base's mapping under ``extends`` instead of merging.
REPLACE = "!replace"


@dataclass(frozen=True, slots=True, order=True)
class Mark:
    """A position in a file: 1-based line and column."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True, slots=True)
class Problem:
    """One problem of a configuration file, printed ``file:line:col: key.path: message``."""

    mark: Mark
    path: KeyPath
    message: str

    def __str__(self) -> str:
        where = f"{dotted(self.path)}: " if self.path else ""
        return f"{self.mark}: {where}{self.message}"


@dataclass
class Document:
    """Plain data of a (merged) YAML file with the position of every key and value.

    Attributes:
        data: the data (a dict when the file holds a mapping).
        values: key path -> position of the value.
        keys: key path -> position of the mapping key (absent for sequence items and the root).
        root: position of the start of the (top) file.
        files: the files read, top file first, then bases in the order they were read.
        broken: some file (or base) could not be read or parsed: the data is incomplete, and
            validating it would only add misleading problems.
        invalid: paths of values that could not be read (their problem is already reported).
        replace: paths of mappings tagged ``!replace``: under ``extends`` they replace the
            base's mapping instead of merging into it.
    """

    data: Any
    values: dict[KeyPath, Mark] = field(default_factory=dict)
    keys: dict[KeyPath, Mark] = field(default_factory=dict)
    root: Mark = Mark("<string>", 1, 1)
    files: list[str] = field(default_factory=list)
    broken: bool = False
    invalid: set[KeyPath] = field(default_factory=set)
    replace: set[KeyPath] = field(default_factory=set)

    def is_invalid(self, path: KeyPath) -> bool:
        """True if ``path`` is at or below a value that could not be read (already reported)."""
        return any(path[: len(p)] == p for p in self.invalid)

    def get(self, path: Iterable[str | int], default: Any = None) -> Any:
        """The value at ``path``, or ``default`` if there is none."""
        node = self.data
        for part in path:
            found, node = child(node, part)
            if not found:
                return default
        return node

    def mark(self, path: KeyPath, *, at_key: bool = False) -> Mark:
        """Best position for a problem at ``path``.

        Scalars point at their value, mappings and sequences at the key naming them (or at their
        first character for sequence items); a path that does not exist points at its nearest
        existing parent.
        """
        for end in range(len(path), 0, -1):
            sub = path[:end]
            if sub not in self.values:
                continue
            value = self.get(sub)
            if end < len(path) or at_key or value is None or isinstance(value, dict | list):
                return self.keys.get(sub, self.values[sub])
            return self.values[sub]
        return self.root

    def problem(self, path: KeyPath, message: str, *, at_key: bool = False) -> Problem:
        """A :class:`Problem` at the best position for ``path``."""
        return Problem(self.mark(path, at_key=at_key), path, message)

    def drop(self, prefix: KeyPath) -> None:
        """Forget the positions at and below ``prefix``."""
        n = len(prefix)
        for table in (self.values, self.keys):
            for path in [p for p in table if p[:n] == prefix]:
                del table[path]
        self.invalid = {p for p in self.invalid if p[:n] != prefix}


def child(node: Any, part: str | int) -> tuple[bool, Any]:
    """(True, item) if ``part`` is a key of the dict or an index of the list ``node``."""
    if isinstance(node, dict) and isinstance(part, str) and part in node:
        return True, node[part]
    if isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
        return True, node[part]
    return False, None


def _mark(file: str, node: Node) -> Mark:
    return Mark(file, node.start_mark.line + 1, node.start_mark.column + 1)


#: Largest configuration file read [bytes] (environment ``VIND_CONFIG_MAX_BYTES`` to change):
#: a file of any content (``extends: /dev/zero``) gives one error line, not a MemoryError.
DEFAULT_MAX_CONFIG_BYTES = 1 << 20
#: Most values one file may expand to (aliases expanded): a YAML alias bomb is refused.
MAX_CONFIG_VALUES = 200_000
#: Deepest nesting of mappings and lists in a configuration.
MAX_CONFIG_DEPTH = 64

# a line holding only a comment: blanked before parsing (line numbers kept), because the
# round-trip parser's handling of long comment runs is quadratic in their number; not in a
# file with a block scalar (``|``, ``>``), where a "#" line may be part of a value
_COMMENT_LINE = re.compile(r"^[ \t]*#[^\n]*$", re.MULTILINE)
_BLOCK_SCALAR = re.compile(r"[|>][-+0-9]*[ \t]*(#[^\n]*)?$", re.MULTILINE)


def _without_comment_lines(text: str) -> str:
    return text if _BLOCK_SCALAR.search(text) else _COMMENT_LINE.sub("", text)


class _TooMuch(Exception):
    """A configuration beyond one of the limits (values or depth); the message says which."""


def max_config_bytes() -> int:
    """The size limit of a configuration file [bytes]."""
    raw = os.environ.get("VIND_CONFIG_MAX_BYTES", "")
    return int(raw) if raw.isdigit() and int(raw) > 0 else DEFAULT_MAX_CONFIG_BYTES


def read_config_text(path: Path) -> str:
    """A configuration file's text, read up to the size limit.

    Raises:
        OSError: unreadable; ValueError (UnicodeDecodeError included): beyond the limit or
            not UTF-8.
    """
    limit = max_config_bytes()
    with path.open("rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(
            f"expected a file of at most {limit} bytes (VIND_CONFIG_MAX_BYTES), got more"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise NotUtf8Error(data, err) from err


class NotUtf8Error(ValueError):
    """A configuration file that is not UTF-8 text, with where its first bad byte is (an
    editor shows lines and columns, not byte offsets)."""

    def __init__(self, data: bytes, err: UnicodeDecodeError) -> None:
        start = err.start
        self.line = data.count(b"\n", 0, start) + 1
        self.col = start - (data.rfind(b"\n", 0, start) + 1) + 1
        super().__init__(
            f"not UTF-8 text: byte 0x{data[start]:02x} is no UTF-8 here (save the file as UTF-8)"
        )


def parse_text(text: str, name: str) -> tuple[Document, list[Problem]]:
    """Parse one YAML document into a :class:`Document`; syntax problems come as problems."""
    root = Mark(name, 1, 1)
    limit = max_config_bytes()
    if len(text) > limit:
        return Document({}, root=root, files=[name], broken=True), [
            Problem(
                root,
                (),
                f"expected at most {limit} bytes of configuration (VIND_CONFIG_MAX_BYTES), "
                f"got {len(text)} characters",
            )
        ]
    yaml = YAML(typ="rt")
    try:
        node = yaml.compose(_without_comment_lines(text))
    except RecursionError:
        return Document({}, root=root, files=[name], broken=True), [
            Problem(root, (), f"expected nesting at most {MAX_CONFIG_DEPTH} levels deep, got more")
        ]
    except MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = Mark(name, mark.line + 1, mark.column + 1) if mark is not None else root
        problem = err.problem or err.context or "cannot parse"
        context = ""
        if err.context and err.problem:
            context = f" ({err.context}"
            if err.context_mark is not None:
                context += f" started at {err.context_mark.line + 1}:{err.context_mark.column + 1}"
            context += ")"
        return Document({}, root=root, files=[name], broken=True), [
            Problem(where, (), f"invalid YAML: {problem}{context}")
        ]
    except YAMLError as err:  # pragma: no cover - every ruamel parse error is marked
        return Document({}, root=root, files=[name], broken=True), [
            Problem(root, (), f"invalid YAML: {err}")
        ]
    doc = Document({}, root=root, files=[name])
    problems: list[Problem] = []
    if node is None:
        return doc, problems
    builder = _Builder(yaml, name, doc, problems)
    try:
        data = builder.build(node, ())
    except (_TooMuch, RecursionError) as err:
        why = (
            str(err)
            if isinstance(err, _TooMuch)
            else (f"expected nesting at most {MAX_CONFIG_DEPTH} levels deep, got more")
        )
        return Document({}, root=root, files=[name], broken=True), [Problem(root, (), why)]
    if not isinstance(data, dict):
        doc.broken = True
        problems.append(
            Problem(
                _mark(name, node),
                (),
                f"expected a mapping at the top of the file, got {_kind(data)}",
            )
        )
        data = {}
    doc.data = data
    return doc, problems


def _kind(value: Any) -> str:
    if isinstance(value, list):
        return "a list"
    return show(value)


class _Builder:
    """Turns a ruamel node tree into plain data, recording positions and problems."""

    def __init__(self, yaml: YAML, file: str, doc: Document, problems: list[Problem]) -> None:
        self.yaml = yaml
        self.file = file
        self.doc = doc
        self.problems = problems
        self.active: set[int] = set()
        self.count = 0

    def build(self, node: Node, path: KeyPath) -> Any:
        self.count += 1
        if self.count > MAX_CONFIG_VALUES:
            raise _TooMuch(
                f"expected at most {MAX_CONFIG_VALUES} values (aliases expanded), got more: "
                "a YAML alias bomb?"
            )
        if len(path) > MAX_CONFIG_DEPTH:
            raise _TooMuch(
                f"expected nesting at most {MAX_CONFIG_DEPTH} levels deep, got more at "
                f"{_mark(self.file, node)}"
            )
        self.doc.values[path] = _mark(self.file, node)
        if isinstance(node, ScalarNode):
            return self.scalar(node, path)
        if id(node) in self.active:
            self.problems.append(
                Problem(_mark(self.file, node), path, "expected data, got a recursive alias")
            )
            self.doc.invalid.add(path)
            return None
        tag = node.tag or ""
        if tag == REPLACE:
            self.doc.replace.add(path)
        elif tag not in (_TAG + "seq", _TAG + "map", "!"):
            self.problems.append(
                Problem(
                    _mark(self.file, node),
                    path,
                    f"expected a plain mapping or list (or one tagged {REPLACE}), got "
                    f"unsupported YAML tag {tag}",
                )
            )
            self.doc.invalid.add(path)
            return None
        self.active.add(id(node))
        try:
            if isinstance(node, SequenceNode):
                return [self.build(item, (*path, i)) for i, item in enumerate(node.value)]
            if isinstance(node, MappingNode):
                return self.mapping(node, path)
        finally:
            self.active.discard(id(node))
        raise AssertionError(f"unexpected YAML node {node!r}")  # pragma: no cover

    def scalar(self, node: ScalarNode, path: KeyPath) -> Any:
        tag = node.tag or ""
        if tag in (_TAG + "str", _TAG + "timestamp", "!"):
            return str(node.value)
        if tag in (_TAG + "null", _TAG + "bool", _TAG + "int", _TAG + "float"):
            try:
                value = self.yaml.constructor.construct_object(node, deep=True)
            except (YAMLError, ValueError):
                short = tag.replace(_TAG, "!!")
                self.problems.append(
                    Problem(
                        _mark(self.file, node),
                        path,
                        f"expected a value of YAML type {short}, got {node.value!r}",
                    )
                )
                self.doc.invalid.add(path)
                return None
            if value is None or isinstance(value, bool):
                return value
            return int(value) if tag == _TAG + "int" else float(value)
        self.problems.append(
            Problem(
                _mark(self.file, node),
                path,
                f"expected a plain value, got unsupported YAML tag {tag}",
            )
        )
        self.doc.invalid.add(path)
        return None

    def mapping(self, node: MappingNode, path: KeyPath) -> dict[str, Any]:
        out: dict[str, Any] = {}
        first: dict[str, Mark] = {}
        merged: list[Node] = []
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE:
                if isinstance(value_node, SequenceNode):
                    merged.extend(value_node.value)
                else:
                    merged.append(value_node)
                continue
            key_mark = _mark(self.file, key_node)
            if not isinstance(key_node, ScalarNode):
                self.problems.append(
                    Problem(key_mark, path, "expected a plain key (a name), got a complex key")
                )
                continue
            key = str(key_node.value)
            sub = (*path, key)
            if key in first:
                prev = first[key]
                self.problems.append(
                    Problem(
                        key_mark,
                        sub,
                        f"expected each key once in a mapping, got a duplicate key (first at "
                        f"line {prev.line}, column {prev.column})",
                    )
                )
                continue
            first[key] = key_mark
            self.doc.keys[sub] = key_mark
            out[key] = self.build(value_node, sub)
        for source in merged:
            if not isinstance(source, MappingNode):
                self.problems.append(
                    Problem(
                        _mark(self.file, source),
                        path,
                        "expected a mapping (or a list of mappings) to merge with '<<', got "
                        "something else",
                    )
                )
                continue
            for key_node, value_node in source.value:
                if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE:
                    continue
                key = str(key_node.value)
                if key in out:
                    continue
                sub = (*path, key)
                self.doc.keys[sub] = _mark(self.file, key_node)
                out[key] = self.build(value_node, sub)
        return out


# ---------------------------------------------------------------------------------------------
# extends


#: Keys that are alternatives of one option (exactly one may be given): an overriding file that
#: sets one of them replaces the others instead of merging next to them.
ONE_OF_GROUPS: tuple[frozenset[str], ...] = (
    frozenset({"std", "diagonal", "covariance", "scalar_identity"}),
    frozenset({"rotation_wxyz", "rotation_euler_zyx_deg"}),
)


def _merge_into(
    target: Document, over: Document, base: KeyPath, src: Any, dst: dict[str, Any]
) -> None:
    for group in ONE_OF_GROUPS:
        given = group & src.keys()
        for other in (group - given) & dst.keys() if given else ():
            target.drop((*base, other))
            del dst[other]
    for key, value in src.items():
        path = (*base, key)
        if isinstance(value, dict) and isinstance(dst.get(key), dict) and path not in over.replace:
            if path in over.keys:
                target.keys[path] = over.keys[path]
                target.values[path] = over.values[path]
            _merge_into(target, over, path, value, dst[key])
            continue
        target.drop(path)
        n = len(path)
        for table_over, table_target in ((over.values, target.values), (over.keys, target.keys)):
            for p, m in table_over.items():
                if p[:n] == path:
                    table_target[p] = m
        target.invalid.update(p for p in over.invalid if p[:n] == path)
        dst[key] = copy.deepcopy(value)


def merge(base: Document, over: Document) -> Document:
    """``over`` deep-merged onto ``base`` (mappings merge, anything else is replaced)."""
    out = Document(
        copy.deepcopy(base.data) if isinstance(base.data, dict) else {},
        dict(base.values),
        dict(base.keys),
        over.root,
        [*over.files, *[f for f in base.files if f not in over.files]],
        base.broken or over.broken,
        set(base.invalid),
    )
    if isinstance(over.data, dict):
        _merge_into(out, over, (), over.data, out.data)
    return out


def _display(parent: str, name: str) -> str:
    if Path(name).is_absolute() or parent.startswith("<"):
        return os.path.normpath(name)
    return os.path.normpath(Path(parent).parent / name)


def load_document(
    text: str,
    name: str,
    base_dir: Path,
    *,
    path: Path | None = None,
    ancestors: tuple[tuple[Path, str], ...] = (),
    keep_extends: bool = True,
) -> tuple[Document, list[Problem]]:
    """Parse ``text`` and everything it extends, merged; with every problem found.

    Args:
        text: the YAML text.
        name: how to name this file in messages.
        base_dir: directory that relative ``extends`` entries are resolved against.
        path: resolved path of this file (``None`` for text not read from a file).
        ancestors: (resolved path, name) of the files extending this one, outermost first.
        keep_extends: keep this file's ``extends`` entry (as written) in the merged data.
    """
    doc, problems = parse_text(text, name)
    raw = doc.data.get("extends")
    if raw is None:
        doc.data.pop("extends", None)
        return doc, problems
    entries: list[tuple[str, KeyPath]] = []
    if isinstance(raw, str):
        entries.append((raw, ("extends",)))
    elif isinstance(raw, list) and all(isinstance(item, str) for item in raw):
        entries.extend((item, ("extends", i)) for i, item in enumerate(raw))
    else:
        problems.append(
            doc.problem(
                ("extends",), f"expected a file name or a list of file names, got {show(raw)}"
            )
        )
        raw = None
    marks = {p: doc.mark(p) for _, p in entries}
    del doc.data["extends"]
    lineage = (*ancestors, (path, name)) if path is not None else ancestors
    lineage_paths = [p for p, _ in lineage]
    merged = Document({}, root=doc.root, files=[])
    broken = False
    for entry, where_path in entries:
        where = marks[where_path]
        target = (base_dir / entry).resolve()
        shown = _display(name, entry)
        if target in lineage_paths:
            names = [n for _, n in lineage[lineage_paths.index(target) :]]
            cycle = " -> ".join([*names, shown])
            problems.append(
                Problem(where, where_path, f"expected no cycle of extends, got {cycle}")
            )
            continue
        try:
            base_text = read_config_text(target)
        except FileNotFoundError:
            problems.append(
                Problem(
                    where,
                    where_path,
                    f"expected an existing file, got {entry!r} (no file {target})",
                )
            )
            broken = True
            continue
        except (OSError, ValueError) as err:
            at = f" (line {err.line}, column {err.col})" if isinstance(err, NotUtf8Error) else ""
            problems.append(
                Problem(where, where_path, f"expected a readable file, got {entry!r}: {err}{at}")
            )
            broken = True
            continue
        base_doc, base_problems = load_document(
            base_text, shown, target.parent, path=target, ancestors=lineage, keep_extends=False
        )
        problems.extend(base_problems)
        merged = merge(merged, base_doc)
    result = merge(merged, doc)
    result.files = [name, *[f for f in merged.files if f != name]]
    result.broken = result.broken or broken
    if keep_extends and raw is not None:
        # the top file's own ``extends`` stays in the data, as written, for the record
        result.data["extends"] = raw
        for table_doc, table_out in ((doc.values, result.values), (doc.keys, result.keys)):
            for p, m in table_doc.items():
                if p[:1] == ("extends",):
                    table_out[p] = m
    return result, problems


def sort_problems(doc: Document, problems: list[Problem]) -> list[Problem]:
    """Problems without repeats, in file order (files as merged), then line and column."""
    rank = {name: i for i, name in enumerate(doc.files)}
    unique = dict.fromkeys(problems)
    return sorted(
        unique,
        key=lambda p: (rank.get(p.mark.file, len(rank)), p.mark.line, p.mark.column),
    )


def config_error(problems: list[str], what: str = "configuration") -> ConfigError:
    """A :class:`ConfigError` whose message is the problem itself, or a count and the list."""
    if len(problems) == 1:
        return ConfigError(problems[0], problems)
    text = "\n  ".join(problems)
    return ConfigError(f"{len(problems)} problems in the {what}:\n  {text}", problems)
