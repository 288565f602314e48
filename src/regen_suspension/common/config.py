"""Base class for every parameter model: validated, frozen, unknown keys rejected, strict types;
and the YAML reader of the declarative files (specs, later hyperparameters).

Derived quantities are properties (never stored fields), so they cannot drift from the inputs.

Types are strict (pydantic strict mode): ``"30"`` is not a number, ``True`` is not 1 s and
``1.0`` is not an integer; an ``int`` is a valid ``float``. Three input shapes are normalised
first, because they are the same value in another container rather than another type: numpy
scalars become Python ones (``np.float32(0.5)`` is a float, ``np.int64(3)`` an int, ``np.bool_``
a bool; so a numpy bool is still no number), a list given for a tuple field becomes a tuple
(YAML and JSON have only lists) and a string given for a ``Path`` field becomes a path.
"""

from __future__ import annotations

import functools
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator


class FrozenModel(BaseModel):
    """Immutable, strictly validated parameter set. Field units are in the field names."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        validate_default=True,
        allow_inf_nan=False,
        strict=True,
    )

    @model_validator(mode="before")
    @classmethod
    def _normalise_input(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data  # an instance, or a wrong type that validation reports
        fields = cls.model_fields
        return {
            key: _normalise(value, fields[key].annotation if key in fields else None)
            for key, value in data.items()
        }


def _normalise(value: Any, annotation: Any) -> Any:
    """``value`` with numpy scalars made Python ones, lists made tuples and strings made paths
    where ``annotation`` asks for a tuple or a Path (see the module docstring)."""
    if isinstance(value, np.generic):
        return value.item() if isinstance(value, np.bool_ | np.number | np.str_) else value
    kinds = _kinds(annotation)
    if isinstance(value, list | tuple):
        items = [_normalise(item, None) for item in value]
        return tuple(items) if tuple in kinds or isinstance(value, tuple) else items
    if isinstance(value, dict):
        return {key: _normalise(item, None) for key, item in value.items()}
    if isinstance(value, str) and Path in kinds:
        return Path(value)
    return value


def _kinds(annotation: Any) -> set[Any]:
    """The outer types an annotation accepts (through Annotated, Optional and unions)."""
    if annotation is None:
        return set()
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _kinds(typing.get_args(annotation)[0])
    if origin is typing.Union or origin is types.UnionType:
        return set().union(*(_kinds(arg) for arg in typing.get_args(annotation)))
    return {origin or annotation}


# -- shipped declarative files -------------------------------------------------------------------

#: Where a wheel installs the repository's declarative folders (pyproject.toml maps them).
PACKAGE_DATA = "_data"


def shipped_folder(kind: str) -> Path:
    """The folder of the declarative files ``kind`` (``"envs"``, ``"agents"``) the package
    ships. A wheel carries a copy of the repository's top-level ``<kind>/`` folder as package
    data (``regen_suspension/_data/<kind>``); a source checkout (``src/`` layout, editable
    install or ``PYTHONPATH=src``) reads the top-level folder itself, so edits there are live.
    """
    package = Path(__file__).resolve().parents[1]  # (this module is in common/)
    installed = package / PACKAGE_DATA / kind
    if installed.is_dir():
        return installed
    if package.parent.name == "src":
        return package.parents[1] / kind
    raise FileNotFoundError(
        f"regen_suspension at {package} has neither {PACKAGE_DATA}/{kind} (a wheel) nor a "
        f"source checkout around it: the installation is incomplete"
    )


# -- YAML ---------------------------------------------------------------------------------------


class ConfigFileError(ValueError):
    """A declarative file that cannot be read or does not validate; the message names the
    file, and the line where YAML gives one."""


@functools.cache
def _yaml_loader() -> type:
    """A safe YAML loader with the YAML 1.2 core schema's scalars and no duplicate keys.

    PyYAML implements YAML 1.1, where ``1e-3`` is a string (a float needs a dot), ``0755`` is
    octal, ``yes``/``off`` are booleans and ``1:30`` is a base-60 integer; with strict types
    that would reject ``physics_step_s: 1e-3`` and silently read other values wrongly. YAML 1.2
    (core schema) reads them as people do: ``1e-3`` a float, ``0755`` the integer 755, ``yes``
    a string. Mapping keys must be unique (YAML says so; PyYAML keeps the last one)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    # the YAML 1.2 core schema (YAML 1.2.2, section 10.3.2); anything else is a string
    Loader.yaml_implicit_resolvers = {}
    core = [  # (tag, pattern, the characters a match can start with; "" the empty scalar)
        ("null", r"^(?:~|null|Null|NULL|)$", [*"~nN", ""]),
        ("bool", r"^(?:true|True|TRUE|false|False|FALSE)$", [*"tTfF"]),
        ("int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", [*"-+0123456789"]),
        (
            "float",
            r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
            r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
            [*"-+.0123456789"],
        ),
    ]
    for tag, pattern, first in core:
        Loader.add_implicit_resolver(f"tag:yaml.org,2002:{tag}", re.compile(pattern), first)
    Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
    Loader.add_constructor("tag:yaml.org,2002:float", _construct_float)
    Loader.add_constructor("tag:yaml.org,2002:bool", _construct_bool)
    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
    return Loader


def _construct_int(loader, node) -> int:
    text = loader.construct_scalar(node)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text, 10)


def _construct_float(loader, node) -> float:
    text = loader.construct_scalar(node).lower()
    return float(text.replace(".inf", "inf").replace(".nan", "nan"))


def _construct_bool(loader, node) -> bool:
    return loader.construct_scalar(node).lower() == "true"


def _construct_mapping(loader, node) -> dict:
    import yaml

    mapping: dict = {}  # no merge keys ("<<"): YAML 1.2 has none
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark
            ) from None
        if key in mapping:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        mapping[key] = loader.construct_object(value_node, deep=True)
    return mapping


def read_yaml(path: str | Path) -> tuple[Any, dict[tuple, int]]:
    """The document of a YAML file (YAML 1.2 core scalars, unique keys) and the line (1-based)
    of every value by its key path; errors are :class:`ConfigFileError` naming file and line."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise ConfigFileError(f"{path}: cannot read: {reason}") from None
    loader = _yaml_loader()(text)
    try:
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise ConfigFileError(f"{where}: {error.problem or error.context}") from None
    except yaml.YAMLError as error:
        raise ConfigFileError(f"{path}: {error}") from None
    finally:
        loader.dispose()
    lines: dict[tuple, int] = {}
    if node is not None:
        _collect_lines(node, (), lines)
    return data, lines


def _collect_lines(node, key_path: tuple, lines: dict[tuple, int]) -> None:
    import yaml

    lines[key_path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            _collect_lines(value_node, (*key_path, key_node.value), lines)
            lines[(*key_path, key_node.value)] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _collect_lines(item, (*key_path, index), lines)


def load_model_file(model: type[FrozenModel], path: str | Path) -> FrozenModel:
    """Validate a YAML file into ``model``; every error names the file, the line and the
    field (``ConfigFileError``)."""
    data, lines = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigFileError(f"{path}:1: expected a mapping of settings, got {_yaml_type(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise ConfigFileError(_located_errors(Path(path), error, lines)) from None


def _located_errors(path: Path, error: ValidationError, lines: dict[tuple, int]) -> str:
    messages = []  # (line, text), reported in the file's order
    for item in error.errors(include_url=False):
        loc = tuple(item["loc"])
        # the deepest key path the file has (a missing key or a model check: its parent)
        line = next((lines[loc[:k]] for k in range(len(loc), -1, -1) if loc[:k] in lines), 1)
        field = ".".join(str(part) for part in loc) or "(top level)"
        message = item["msg"].removeprefix("Value error, ")
        messages.append((line, f"{path}:{line}: {field}: {message}"))
    count = len(messages)
    head = f"{path}: {count} invalid setting{'s' if count > 1 else ''}"
    return "\n".join([head, *(text for _, text in sorted(messages, key=lambda m: m[0]))])


def _yaml_type(value: Any) -> str:
    return {list: "a list", str: "a string"}.get(type(value), type(value).__name__)
