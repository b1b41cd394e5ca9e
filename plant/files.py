"""The one reader of the project's input files: every file it reads (a
scenario, waypoints, a sweep, targets, candidates) comes through here.

Files are read as a careful user would expect and a careless or hostile one
cannot abuse: regular files of at most :data:`MAX_FILE_BYTES`, UTF-8, YAML
1.2 scalars (``7e8`` is a number, ``1:30`` a string), no duplicate keys,
bounded nesting and alias expansion. Each refusal is an
:class:`~hpm.plant.errors.InputError` (or the subclass the caller names)
naming the file, the field or position and what is wrong.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path

import yaml

from .errors import InputError, excerpt, summary_words

__all__ = ["MAX_FILE_BYTES", "MAX_DEPTH", "MAX_NODES", "YAML_SUFFIXES", "Tagged", "read_text_file",
           "load_yaml_text", "read_yaml_file", "resolve_data_file"]

# A full scenario is about 2 KiB; 256 KiB parses in well under a second.
MAX_FILE_BYTES = 256 * 1024
MAX_DEPTH = 32  # nesting of collections, aliases expanded
MAX_NODES = 20_000  # nodes of a document, aliases expanded
# What a file the project reads is called; no other is opened.
YAML_SUFFIXES = (".yaml", ".yml")


def read_text_file(path: str | Path, field: str = "file",
                   max_bytes: int = MAX_FILE_BYTES, *, error: type = InputError) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``.

    Parameters
    ----------
    path
        The file.
    field
        What messages call it (``file``, ``--trajectory``).
    max_bytes
        The largest size accepted [bytes].
    error
        The :class:`~hpm.plant.errors.InputError` subclass raised.

    Returns
    -------
    str
        The text, without a UTF-8 byte-order mark.

    Raises
    ------
    InputError
        (``error``) For anything else: a folder, a device, a FIFO (opened without
        blocking), a larger file, bytes that are not UTF-8 (UTF-16 included).
    """
    source, name = str(path), Path(path).name
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise error(source, field, name, f"cannot be read ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(source, field, _kind_of(info.st_mode), "is not a regular file")
        if info.st_size > max_bytes:
            raise error(source, field, f"{info.st_size} bytes",
                        f"is larger than the {max_bytes} bytes an input file may have")
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, max_bytes + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as err:
        raise error(source, field, name, f"cannot be read ({err.strerror})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise error(source, field, f"more than {max_bytes} bytes",
                    f"is larger than the {max_bytes} bytes an input file may have")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(source, field, f"byte 0x{data[err.start]:02x} at offset {err.start}",
                    "is not UTF-8 text; save the file as UTF-8") from None
    return text.removeprefix("\ufeff")


def _kind_of(mode: int) -> str:
    """What a file that is not a regular one is, for messages."""
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return summary_words(kind)
    return summary_words("not a file")


class _Refused(Exception):
    """A document the loader will not expand: ``field`` and what is wrong."""

    def __init__(self, field: str, value, allowed: str):
        super().__init__(allowed)
        self.field, self.value, self.allowed = field, value, allowed


def _mark(node_or_mark) -> str:
    mark = getattr(node_or_mark, "start_mark", node_or_mark)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark else "the document"


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's scalars (``7e8``
    and ``1.0e10`` are numbers; no sexagesimal ``1:30``, no ``yes``/``on``
    booleans, no octal ``010``, no timestamps, no merge keys) and bounded
    nesting and size."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused("document", _mark(self.peek_event()),
                               f"nests deeper than {MAX_DEPTH} levels")
            if self._nodes > MAX_NODES:
                raise _Refused("document", _mark(self.peek_event()),
                               f"has more than {MAX_NODES} values")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        try:
            if re.fullmatch(r"0o[0-7]+", text):
                return int(text[2:], 8)
            if re.fullmatch(r"0x[0-9a-fA-F]+", text):
                return int(text[2:], 16)
            return int(text, 10)
        except ValueError:
            raise yaml.constructor.ConstructorError(
                None, None, f"{excerpt(text)} is not an integer", node.start_mark) from None

    def construct_yaml_float(self, node):
        text = self.construct_scalar(node)
        special = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}
        if text.lower() in special:
            return special[text.lower()]
        try:
            return float(text)
        except ValueError:
            raise yaml.constructor.ConstructorError(
                None, None, f"{excerpt(text)} is not a number", node.start_mark) from None

    def construct_yaml_bool(self, node):
        return self.construct_scalar(node).lower() == "true"


_Loader.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
        ("bool", r"true|True|TRUE|false|False|FALSE", "tTfF"),
        ("int", r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+", "-+0123456789"),
        ("float", r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?"
                  r"|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)", "-+.0123456789"),
        ("null", r"~|null|Null|NULL|", ["~", "n", "N", ""])):
    _Loader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", re.compile(rf"^(?:{_pattern})$"),
                                  list(_first))
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_constructor("tag:yaml.org,2002:bool", _Loader.construct_yaml_bool)


def _inspect(root) -> None:
    """Refuse duplicate keys, self-reference and aliases that expand past
    :data:`MAX_DEPTH` or :data:`MAX_NODES` (a few hundred bytes of nested
    aliases can stand for gigabytes)."""
    memo, active = {}, set()

    def walk(node, depth, path):
        if depth > MAX_DEPTH:
            raise _Refused(path or "document", _mark(node),
                           f"nests deeper than {MAX_DEPTH} levels (aliases expanded)")
        key = id(node)
        if key in active:
            raise _Refused(path or "document", _mark(node), "an alias refers to its own node")
        if key in memo:
            size, height = memo[key]
            if depth + height > MAX_DEPTH:
                raise _Refused(path or "document", _mark(node),
                               f"nests deeper than {MAX_DEPTH} levels (aliases expanded)")
            return size, height
        active.add(key)
        size, height = 1, 0
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, value_node in node.value:
                name = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
                child = f"{path}.{name}" if path and name is not None else (name or path)
                if name is not None:
                    if name in seen:
                        raise _Refused(child, _mark(key_node), "duplicate key; give each key once")
                    seen.add(name)
                for part in (key_node, value_node):
                    s, h = walk(part, depth + 1, child)
                    size, height = size + s, max(height, h + 1)
                    if size > MAX_NODES:
                        raise _Refused(path or "document", _mark(node),
                                       f"expands to more than {MAX_NODES} values (aliases)")
        elif isinstance(node, yaml.SequenceNode):
            for k, item in enumerate(node.value):
                s, h = walk(item, depth + 1, f"{path}[{k}]")
                size, height = size + s, max(height, h + 1)
                if size > MAX_NODES:
                    raise _Refused(path or "document", _mark(node),
                                   f"expands to more than {MAX_NODES} values (aliases)")
        active.discard(key)
        memo[key] = (size, height)
        return size, height

    walk(root, 0, "")


class Tagged(dict):
    """A mapping under a YAML tag (``!CompressibleActuator {...}``): the
    choice of a field that is a union of dataclasses, as Drake's YAML reads
    one (``yaml_dump_typed`` writes it so)."""

    def __init__(self, tag: str, mapping=()):
        super().__init__(mapping)
        self.tag = tag


def _construct_tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return Tagged(suffix, loader.construct_mapping(node, deep=True))
    if isinstance(node, yaml.ScalarNode) and node.value == "":
        return Tagged(suffix)
    raise _Refused("document", _mark(node), f"!{excerpt(suffix, 40)} must tag a mapping")


_Loader.add_multi_constructor("!", _construct_tagged)


def load_yaml_text(text: str, source: str = "<text>", *, error: type = InputError):
    """Plain Python data (dicts, lists, numbers, strings) from YAML ``text``.

    Parameters
    ----------
    text
        One YAML document: YAML 1.2 core scalars, no duplicate keys, nesting
        and alias expansion within :data:`MAX_DEPTH` and :data:`MAX_NODES`.
    source
        What messages call the text (a file name, ``--set``).
    error
        The :class:`~hpm.plant.errors.InputError` subclass raised.

    Returns
    -------
    object
        The data; ``None`` for an empty document (or only comments).

    Raises
    ------
    InputError
        Naming ``source``, the field or position, and what is wrong.
    """
    try:
        loader = _Loader(text)
    except yaml.YAMLError as err:  # a character YAML does not allow
        raise error(source, "document", _mark(getattr(err, "problem_mark", None)),
                    f"is not valid YAML ({excerpt(str(err), 120)})") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _inspect(node)
        return loader.construct_document(node)
    except _Refused as err:
        raise error(source, err.field, err.value, err.allowed) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise error(source, "document", _mark(mark) if mark else "the document",
                    f"is not valid YAML ({excerpt(problem, 120)})") from None
    except (ValueError, TypeError, OverflowError) as err:  # an explicit tag's value
        raise error(source, "document", "a tagged value",
                    f"cannot be read ({excerpt(str(err), 120)})") from None
    finally:
        loader.dispose()


def read_yaml_file(path: str | Path, field: str = "file", *, error: type = InputError):
    """:func:`load_yaml_text` of :func:`read_text_file`: a file's plain data."""
    return load_yaml_text(read_text_file(path, field, error=error), str(path), error=error)


def resolve_data_file(name_or_path, folder: Path | None, field: str, *,
                      error: type = InputError, here: Path | None = None) -> Path:
    """A data file: ``folder/NAME.yaml`` for a bare name (``paper``,
    ``monte_carlo``), or a path to a YAML file as given (relative to
    ``here``, the naming file's folder, when it is there; an absolute path
    to one's own file is allowed). A path must end in ``.yaml`` or ``.yml``:
    the project reads no other files, so a message never quotes the content
    of one that is not its input (``/etc/passwd``). A link or other non-file
    is returned as given so that :func:`read_text_file` names what is wrong
    with it. ``folder`` None: paths only (waypoint files)."""
    text = str(name_or_path)
    shown = Path(text).name or text  # the source names the path; the value, its file
    names = sorted(p.stem for p in Path(folder).glob("*.yaml")) if folder is not None else []
    if folder is not None and re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", text) \
            and not text.endswith(YAML_SUFFIXES):
        candidate = Path(folder) / f"{text}.yaml"
        if candidate.is_file():
            return candidate
        raise error(text, field, shown, f"no such name; give one of {names} or a path to a "
                    "YAML file")
    if not text.endswith(YAML_SUFFIXES):
        shipped = f" or one of {names}" if names else ""
        raise error(text, field, shown, f"must be a YAML file (*.yaml or *.yml){shipped}")
    for path in ([Path(here) / text] if here is not None else []) + [Path(text)]:
        if path.exists() or path.is_symlink():
            return path
    relative = " (a relative path is from the naming file's folder)" if here is not None else ""
    shipped = f"; or give one of {names}" if names else ""
    raise error(text, field, shown, f"no such file{relative}{shipped}")
