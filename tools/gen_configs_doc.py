"""Write ``docs/configs.md``, the config reference, from the config dataclasses themselves.

Every field of every config dataclass carries a one-line docstring under it; this script
reads those strings from the source (``ast``), the types from ``typing.get_type_hints`` and
the defaults from a default instance, and walks nested dataclasses (also inside ``dict``,
``tuple`` and ``X | None``) so that a new or changed field shows up on regeneration.

    python -m tools.gen_configs_doc            # rewrite docs/configs.md
    python -m tools.gen_configs_doc --check    # exit 1 if docs/configs.md is stale
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib
import inspect
import sys
import types
import typing
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "configs.md"

SECTIONS = (
    ("Visuomotor run config (`gps train`, `configs/*.yaml`)",
     "pipelines.visuomotor.config", "RunConfig", "--set key.sub=value"),
    ("Regrasp run config (`gps regrasp`, `configs/regrasp.yaml`)",
     "regrasp.config", "RegraspConfig", "gps regrasp SUBCOMMAND --config FILE"),
    ("Sweep file (`gps sweep`, `configs/generalization.yaml`)",
     "pipelines.sweep.config", "SweepConfig", "a key of the sweep's YAML file"),
)
"""(title, module, top-level dataclass, how a user sets a value) of each section."""

EXTRA_MODULES = ("envs.config",)
"""Modules whose dataclasses the reference covers even where no run config nests them."""


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of dataclass ``cls``, by field name (may be empty).

    A field it inherits has the docstring its base class gives it.
    """
    docs: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if base is not cls and dataclasses.is_dataclass(base):
            docs.update(field_docs(base))
    return {**docs, **_own_field_docs(cls)}


def _own_field_docs(cls: type) -> dict[str, str]:
    """The docstrings under the fields that ``cls``'s own body declares."""
    try:
        tree = ast.parse(inspect.getsource(cls).lstrip())
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    docs = {}
    for node, after in zip(body, [*body[1:], None], strict=True):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def _namespace(cls: type) -> dict[str, Any]:
    """The names ``cls``'s annotations may use.

    Its module's, and the module's imports under ``if TYPE_CHECKING:``, which it does not run.
    """
    module = sys.modules[cls.__module__]
    names = dict(vars(module))
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return names
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                if alias.asname or alias.name not in names:
                    try:
                        value = getattr(importlib.import_module(node.module), alias.name)
                    except (ImportError, AttributeError):
                        continue
                    names.setdefault(alias.asname or alias.name, value)
    return names


def type_hints(cls: type) -> dict[str, Any]:
    """The resolved field types of ``cls`` (the annotation's text where one cannot resolve)."""
    hints: dict[str, Any] = {}
    for base in reversed(cls.__mro__):  # each class's annotations in its own module's names
        if not dataclasses.is_dataclass(base):
            continue
        own = set(vars(base).get("__annotations__", {}))
        try:
            resolved = typing.get_type_hints(base, globalns=_namespace(base))
        except (NameError, TypeError):
            resolved = {f.name: f.type for f in dataclasses.fields(base)}
        hints.update({k: v for k, v in resolved.items() if k in own})
    return hints


def type_name(tp: Any) -> str:
    """A short readable form of a type: ``tuple[float, ...]``, ``int | None``."""
    if isinstance(tp, str):
        return tp
    if tp is type(None):
        return "None"
    if tp is Ellipsis:
        return "..."
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        return " | ".join(type_name(a) for a in args)
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in args)
    if origin is not None:
        name = getattr(origin, "__name__", str(origin))
        return f"{name}[{', '.join(type_name(a) for a in args)}]" if args else name
    return getattr(tp, "__name__", str(tp))


def _dataclass_in(tp: Any) -> tuple[str, type] | None:
    """Where a field of type ``tp`` nests a dataclass D, and D; None where it does not.

    ``("", D)`` for D (or ``D | None``), ``(".<key>", D)`` for a dict of them, ``("[i]", D)``
    for a tuple of them.
    """
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return "", tp
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        found = [a for a in args if isinstance(a, type) and dataclasses.is_dataclass(a)]
        return ("", found[0]) if len(found) == 1 else None
    if origin is dict and len(args) == 2:
        inner = _dataclass_in(args[1])
        return (".<key>" + inner[0], inner[1]) if inner else None
    if origin is tuple and args:
        inner = _dataclass_in(args[0])
        return ("[i]" + inner[0], inner[1]) if inner else None
    return None


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _value(value: Any) -> str:
    if value is dataclasses.MISSING:
        return "required"
    if isinstance(value, float):
        return f"`{value:g}`"
    return f"`{value!r}`" if len(repr(value)) <= 60 else "see source"


def rows(cls: type, prefix: str = "", instance: Any = None,
         seen: set[type] | None = None) -> list[tuple[str, str, str, str]]:
    """(key, type, default, description) of every field of ``cls``, nested ones dotted.

    A nested dataclass field's rows take their defaults from the parent's default value of
    it (``instance``), which may differ from the nested class's own defaults.
    """
    seen = set() if seen is None else seen
    seen.add(cls)
    hints, docs, out = type_hints(cls), field_docs(cls), []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = getattr(instance, f.name) if instance is not None else _default(f)
        tp = hints.get(f.name, f.type)
        key = f"{prefix}{f.name}"
        nested = _dataclass_in(tp)
        described = _cell(docs.get(f.name, ""))
        if nested and nested[0] == "" and dataclasses.is_dataclass(default):
            out.append((key, type_name(tp), "", described))
            out += rows(nested[1], key + ".", default, seen)
        elif nested:
            out.append((key, type_name(tp), _value(default), described))
            out += rows(nested[1], key + nested[0] + ".", None, seen)
        else:
            out.append((key, type_name(tp), _value(default), described))
    return out


def table(cls: type, prefix: str = "") -> list[str]:
    """The markdown table of ``cls``'s fields, their keys under ``prefix``."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [f"| `{k}` | `{_cell(t)}` | {d} | {m} |" for k, t, d, m in rows(cls, prefix)]
    return lines


def algorithm_sections() -> list[str]:
    """One section per registered algorithm: its own ``Settings`` (``stageN.settings``)."""
    from gps.algorithms.registry import algorithm_class, algorithm_names

    out = ["## Algorithm settings (`stageN.settings`)", "",
           "Each stage's `algorithm` names a registered algorithm; its `settings` mapping is "
           "that algorithm's own dataclass, below (an unknown key is an error).", ""]
    for name in algorithm_names():
        cls = algorithm_class(name)
        settings = cls.Settings
        doc = (inspect.getdoc(cls) or "").splitlines()
        out += [f"### `{name}` (`{cls.__module__}.{cls.__name__}`)", "",
                doc[0] if doc else "", ""]
        out += (table(settings, "stageN.settings.") if dataclasses.fields(settings)
                else ["No settings of its own."])
        out.append("")
    return out


def render() -> str:
    """The whole reference as markdown."""
    out = ["# Config reference", "",
           "Generated by `python -m tools.gen_configs_doc` from the config dataclasses' field "
           "docstrings; `tests/test_configs_doc.py` fails when this file is stale. A YAML "
           "file sets any of these keys (nested ones as nested mappings); an unknown key is "
           "an error.", ""]
    covered: set[type] = set()
    for title, module, name, how in SECTIONS:
        cls = getattr(importlib.import_module(module), name)
        seen: set[type] = set()
        rows(cls, seen=seen)
        covered |= seen
        doc = inspect.getdoc(cls) or ""
        out += [f"## {title}", "", f"`{module}.{name}`: {doc.splitlines()[0] if doc else ''} "
                f"Set a value with `{how}`.", "", *table(cls), ""]
        if name == "RunConfig":
            out += algorithm_sections()
    for module in EXTRA_MODULES:
        mod = importlib.import_module(module)
        for name, cls in sorted(vars(mod).items()):
            if (isinstance(cls, type) and dataclasses.is_dataclass(cls)
                    and cls.__module__ == module and cls not in covered):
                doc = inspect.getdoc(cls) or ""
                out += [f"## `{module}.{name}`", "", doc.splitlines()[0] if doc else "", "",
                        *table(cls), ""]
    return "\n".join(out).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the reference, or with ``--check`` report whether it is stale."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if not OUT.is_file() or OUT.read_text() != text:
            print(f"{OUT.relative_to(ROOT)} is stale: run `python -m tools.gen_configs_doc`")
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
