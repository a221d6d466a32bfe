"""The experiment catalog read from the source, without importing the experiment modules.

``retrocost list`` and ``--help`` must answer at once, without importing numpy,
scipy, python-control or numba (which the experiment modules import). This module
reads each ``chNN_*.py`` with `ast` and collects the literal arguments of its
``@experiment(...)`` decorators: name, chapter, title, source and options. If a
module registers experiments in a way the scan cannot read (a name that is not a
string literal, ``experiment(...)`` called outside a decorator), `scan` returns None
and the caller imports the real registry instead. A test holds the scan equal to the
imported registry.

The result is cached in-process per (file, mtime, size).
"""

from __future__ import annotations

import ast
import json
import os
import re
from pathlib import Path

__all__ = ["Entry", "scan", "CHAPTER_ORDER"]

CHAPTER_ORDER = ("I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X", "XI", "XII")
_SKIP = ("runner", "checks")
_FIELDS = ("chapter", "title", "source")
_CALL = re.compile(r"\bexperiment\(")
_cache: dict = {}
_CACHE_FILE = "retrocost-catalog.json"


class Entry(tuple):
    """(name, chapter, title, source, options) of one experiment, read from its decorator."""

    __slots__ = ()

    def __new__(cls, name, chapter, title, source, options):
        return super().__new__(cls, (name, chapter, title, source, tuple(options)))

    name = property(lambda self: self[0])
    chapter = property(lambda self: self[1])
    title = property(lambda self: self[2])
    source = property(lambda self: self[3])
    options = property(lambda self: self[4])


def _modules(folder: Path) -> list:
    """Experiment module files in the import order of `registry` (sorted names)."""
    out = []
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".py"):
            continue
        stem = name[:-3]
        if stem.startswith("_") or stem in _SKIP or not stem.isidentifier():
            continue
        out.append(folder / name)
    return out


def _is_experiment_call(node) -> bool:
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    return (isinstance(f, ast.Name) and f.id == "experiment") or \
        (isinstance(f, ast.Attribute) and f.attr == "experiment")


def _literal(node):
    try:
        return ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        raise _Unreadable from None


class _Unreadable(Exception):
    pass


def _scan_file(path: Path) -> list | None:
    """[(lineno, Entry)] of one module, or None if a registration is not readable."""
    text = path.read_text(encoding="utf-8")
    if "experiment(" not in text:
        return []
    tree = ast.parse(text, filename=str(path))
    decorators = set()
    found = []
    try:
        for node in tree.body:                          # module-level functions
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for dec in node.decorator_list:
                    if not _is_experiment_call(dec):
                        continue
                    decorators.add(id(dec))
                    if len(dec.args) != 1:
                        raise _Unreadable
                    kw = {k.arg: k.value for k in dec.keywords}
                    if None in kw:                      # **kwargs
                        raise _Unreadable
                    name = _literal(dec.args[0])
                    values = {f: _literal(kw[f]) if f in kw else None for f in _FIELDS}
                    options = _literal(kw["options"]) if "options" in kw else ()
                    if not isinstance(name, str) or not isinstance(values["chapter"], str) \
                            or not isinstance(values["title"], str):
                        raise _Unreadable
                    source = values["source"] if values["source"] is not None else "reconstructed"
                    found.append((node.lineno, Entry(name, values["chapter"], values["title"],
                                                     source, options)))
        if len(_CALL.findall(text)) != len(decorators):
            # more `experiment(` than decorators read: a call elsewhere, or only text?
            for node in ast.walk(tree):
                if _is_experiment_call(node) and id(node) not in decorators:
                    raise _Unreadable
    except _Unreadable:
        return None
    return sorted(found)


def scan(folder=None) -> list | None:
    """Entries of every experiment under `folder` (default: this package), or None.

    Ordered as `retrocost.experiments.registry`: by chapter, then module, then line.
    None means some module registers experiments the scan cannot read; import the
    registry instead.
    """
    folder = Path(folder) if folder is not None else Path(__file__).resolve().parent
    disk = _read_disk_cache(folder)
    rows, changed = [], False
    for mi, path in enumerate(_modules(folder)):
        st = path.stat()
        key = f"{path.name}:{st.st_mtime_ns}:{st.st_size}"
        mem = (str(folder), key)
        if mem not in _cache:
            if key in disk:
                got = disk[key]
                _cache[mem] = None if got is None else [(line, Entry(*e)) for line, e in got]
            else:
                _cache[mem] = _scan_file(path)
                changed = True
        entries = _cache[mem]
        if entries is None:
            return None
        rows += [(mi, line, e) for line, e in entries]
    if changed:
        _write_disk_cache(folder)

    def order(row):
        mi, line, e = row
        ch = CHAPTER_ORDER.index(e.chapter) if e.chapter in CHAPTER_ORDER else len(CHAPTER_ORDER)
        return (ch, mi, line)

    return [e for _, _, e in sorted(rows, key=order)]


def _cache_path(folder: Path) -> Path:
    return folder / "__pycache__" / _CACHE_FILE


def _read_disk_cache(folder: Path) -> dict:
    try:
        data = json.loads(_cache_path(folder).read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _write_disk_cache(folder: Path) -> None:
    """Keep the scan beside the bytecode (best effort: a read-only install just rescans)."""
    names = {p.name for p in _modules(folder)}
    data = {k: (None if v is None else [[line, list(e)] for line, e in v])
            for (f, k), v in _cache.items() if f == str(folder) and k.split(":", 1)[0] in names}
    path = _cache_path(folder)
    try:
        path.parent.mkdir(exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    except OSError:
        pass
