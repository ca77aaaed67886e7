"""YAML documents that remember where every key and item came from: 1-based source lines by validation path."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

Loc = tuple[int | str, ...]
"""A path into a document as pydantic reports it: mapping keys (str) and list indices (int)."""

_MERGE_TAG = "tag:yaml.org,2002:merge"


class YamlProblem(Exception):
    """A document that cannot be read as YAML, or has no usable top level; ``line`` is 1-based or None.

    Internal: the mission loader turns it into a ``MissionFileError`` that names the file."""

    def __init__(self, line: int | None, text: str) -> None:
        super().__init__(text)
        self.line, self.text = line, text


class _Loader(yaml.SafeLoader):
    """SafeLoader whose value errors (e.g. the timestamp 2024-13-01) carry the offending node's position."""

    def construct_object(self, node: Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (yaml.YAMLError, RecursionError):
            raise
        except (ValueError, OverflowError, TypeError, ArithmeticError) as exc:
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read the value {_clip(str(node.value))}: {exc}", node.start_mark) from exc


def _clip(text: str, n: int = 40) -> str:
    return repr(text if len(text) <= n else text[: n - 3] + "...")


def _line(node: Node) -> int:
    return int(node.start_mark.line) + 1


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


@dataclass(frozen=True)
class YamlDocument:
    """A parsed document: ``data`` as ``yaml.safe_load`` builds it and the node tree it came from."""

    data: Any
    root: Node

    def line_of(self, loc: Sequence[int | str]) -> int:
        """Source line (1-based) of the value at ``loc``.

        A mapping entry is reported at its key's line, a list item at the item's first line. Where the path
        leaves the document (a missing key, an index past the end) the line of the deepest node that exists is
        returned, i.e. the line of the mapping that lacks the key."""
        return self.locate(loc)[0]

    def locate(self, loc: Sequence[int | str]) -> tuple[int, bool]:
        """(line, exact): the line as :meth:`line_of` gives it, and whether the whole path was found."""
        node, line = self.root, _line(self.root)
        depth = 0
        for item in loc:
            if isinstance(node, MappingNode):
                found = _find_key(node, item)
                if found is None:
                    break
                key, node = found
                line = _line(key)
            elif isinstance(node, SequenceNode) and isinstance(item, int) and not isinstance(item, bool):
                if not 0 <= item < len(node.value):
                    break
                node = node.value[item]
                line = _line(node)
            else:
                break
            depth += 1
        return line, depth == len(loc)


def _find_key(node: MappingNode, item: int | str) -> tuple[Node, Node] | None:
    # Search from the end: after merge keys are flattened the explicit (winning) entry comes last.
    want = str(item)
    for key, value in reversed(node.value):
        if isinstance(key, ScalarNode) and key.tag != _MERGE_TAG and key.value == want:
            return key, value
    return None


def _duplicate_keys(root: Node) -> tuple[int, Loc, str] | None:
    """The first key that appears twice in one mapping (merge keys aside), as (line, loc, text)."""
    stack: list[tuple[Node, Loc]] = [(root, ())]
    seen: set[int] = set()
    while stack:
        node, loc = stack.pop()
        if id(node) in seen:  # aliases share nodes, and may even form cycles
            continue
        seen.add(id(node))
        if isinstance(node, MappingNode):
            first: dict[tuple[str, str], int] = {}
            for key, value in node.value:
                if isinstance(key, ScalarNode) and key.tag != _MERGE_TAG:
                    ident = (key.tag, key.value)
                    if ident in first:
                        return (_line(key), loc + (key.value,),
                                f"duplicate key {key.value!r} (first given on line {first[ident]}); "
                                f"YAML would silently keep only the last one")
                    first[ident] = _line(key)
                    stack.append((value, loc + (key.value,)))
                else:
                    stack.append((value, loc))
        elif isinstance(node, SequenceNode):
            stack.extend((item, loc + (i,)) for i, item in enumerate(node.value))
    return None


def parse_yaml(text: str) -> YamlDocument:
    """Parse one YAML document (safe subset) keeping its node marks.

    Raises
    ------
    YamlProblem
        Syntax errors (with the line of the problem), a key given twice in one mapping, an empty document.
    """
    loader: _Loader | None = None
    try:
        loader = _Loader(text)  # the reader rejects non-printable characters right here
        root = loader.get_single_node()  # what yaml.compose does
        if root is None:
            raise YamlProblem(None, "empty mission file: expected a mapping with the keys version, site, vehicles")
        dup = _duplicate_keys(root)
        if dup is not None:
            line, loc, msg = dup
            raise YamlProblem(line, f"{format_loc(loc)}: {msg}")
        data = loader.construct_document(root)  # what yaml.safe_load does, on the same nodes
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = _one_line(exc.problem or exc.context or "unreadable")
        if exc.context and exc.problem:
            context = _one_line(exc.context)
            if context.startswith("while") and exc.context_mark is not None:
                problem += f" ({context} on line {exc.context_mark.line + 1})"
            else:  # e.g. "expected a single document in the stream, but found another document"
                problem = f"{context}, {problem}"
        raise YamlProblem(None if mark is None else mark.line + 1, f"YAML syntax error: {problem}") from exc
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(0, exc.position)) + 1
        raise YamlProblem(line, f"YAML syntax error: the control character U+{int(exc.character):04X} is not "
                                f"allowed in YAML") from exc
    except yaml.YAMLError as exc:
        raise YamlProblem(None, f"YAML syntax error: {_one_line(str(exc))}") from exc
    except RecursionError as exc:
        raise YamlProblem(None, "YAML nesting is too deep to read") from exc
    finally:
        if loader is not None:
            loader.dispose()
    return YamlDocument(data, root)


def format_loc(loc: Sequence[int | str]) -> str:
    """``("vehicles", 2, "start", "position_m")`` -> ``"vehicles[2].start.position_m"``."""
    out = ""
    for item in loc:
        if isinstance(item, int) and not isinstance(item, bool):
            out += f"[{item}]"
        elif _plain_key(str(item)):
            out += ("." if out else "") + str(item)
        else:
            out += f"[{str(item)!r}]"
    return out


def _plain_key(key: str) -> bool:
    return bool(key) and (key[0].isalpha() or key[0] == "_") and all(c.isalnum() or c in "_-" for c in key) \
        and key.isascii()
