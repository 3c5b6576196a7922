# Copyright 2026 edob_hydraulics maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Parameter files: locate, parse, validate against the schema.

The package has one source of defaults, ``params/edob_hydraulics.yaml`` (ROS 2 params-file
format), and one source of descriptors, ``params/schema.yaml``. The offline simulator reads
both here; the ROS nodes read both through the same functions and turn the descriptors into
``ParameterDescriptor`` objects. Nothing here imports rclpy.

Parameter names are the dotted ROS names (``cylinder.mass``). A parameter lives in the
``/**`` section (``section: shared``) or in the section of the one node that declares it.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import stat
import sys
from typing import Any, Callable, Iterable, Mapping, Sequence

from edob_hydraulics.core.errors import ParameterError
import yaml

PARAMS_FILE_NAME = 'edob_hydraulics.yaml'
SCHEMA_FILE_NAME = 'schema.yaml'
SHARED_SECTION = '/**'
PACKAGE_NAME = 'edob_hydraulics'
PARAMS_DIR_ENV = 'EDOB_HYDRAULICS_PARAMS_DIR'

TYPES = ('double', 'integer', 'bool', 'string', 'string_array')


MAX_YAML_DEPTH = 64   # [levels] of nested mappings and lists a YAML file may have


class _Refused(yaml.YAMLError):
    """What the loader refuses before composing a node: ``problem``, at ``problem_mark``."""

    def __init__(self, problem: str, mark: Any) -> None:
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Yaml12Loader(yaml.SafeLoader):
    """
    SafeLoader that reads floats as YAML 1.2 does (``4.0e10``, ``1e9``), without aliases.

    rcl's parser reads those as doubles; PyYAML's YAML 1.1 rules would read them as strings.
    An anchor or an alias is refused before its node is composed: rcl's params parser does
    not expand them either, and a few of them nested (``a1: &d1 {p: *d0, q: *d0}``...) make
    a structure that every walk over it (flattening, a message's repr) expands
    exponentially. So is nesting deeper than MAX_YAML_DEPTH, which PyYAML's recursive
    composer would end in a RecursionError.
    """

    def compose_node(self, parent: Any, index: Any) -> Any:
        """Refuse an alias, an anchor or one level too deep; compose the node otherwise."""
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, 'anchor', None) is not None:
            raise _Refused(ANCHORS_REFUSED, event.start_mark)
        self._depth = getattr(self, '_depth', 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _Refused(f'nested deeper than {MAX_YAML_DEPTH} levels', event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


ANCHORS_REFUSED = 'YAML anchors and aliases (&name, *name) are not accepted'
NOT_YAML = 'not valid YAML'
NOT_UTF8 = 'not valid YAML (not UTF-8 text)'


_YAML12_FLOAT = re.compile('|'.join((
    r'^[-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?$',
    r'^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$',
    r'^[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?$',
    r'^[-+]?\.(?:inf|Inf|INF)$',
    r'^\.(?:nan|NaN|NAN)$')))
_Yaml12Loader.add_implicit_resolver('tag:yaml.org,2002:float', _YAML12_FLOAT,
                                    list('-+0123456789.'))


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """Descriptor of one parameter, as read from schema.yaml."""

    name: str
    type: str  # noqa: A003 - the schema's own word
    description: str
    read_only: bool
    section: str
    used_by: tuple
    unit: str = ''
    range: tuple = ()  # noqa: A003 - the schema's own word
    choices: tuple = ()

    def describe(self) -> str:
        """Return the description with unit and constraint, as shown by ``ros2 param describe``."""
        parts = [self.description]
        if self.unit:
            parts.append(f'[{self.unit}]')
        if self.range:
            parts.append(f'range {self.range[0]:g} .. {self.range[1]:g}')
        if self.choices:
            parts.append('one of ' + ', '.join(self.choices))
        return ' '.join(parts)


def params_dir() -> str:
    """
    Return the directory holding the installed parameter files.

    Looked up in order: ``$EDOB_HYDRAULICS_PARAMS_DIR``; the ament index (colcon install);
    ``<prefix>/share/edob_hydraulics/params`` (pip install); the source tree.
    """
    candidates: list[str] = []
    if os.environ.get(PARAMS_DIR_ENV):
        candidates.append(os.environ[PARAMS_DIR_ENV])
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory(PACKAGE_NAME), 'params'))
    except Exception:  # noqa: B902 - not installed through colcon, or no ament index at all
        pass
    candidates.append(os.path.join(sys.prefix, 'share', PACKAGE_NAME, 'params'))
    candidates.append(os.path.join(os.path.dirname(__file__), '..', '..', 'params'))
    for candidate in candidates:
        if os.path.isfile(os.path.join(candidate, PARAMS_FILE_NAME)):
            return os.path.abspath(candidate)
    raise ParameterError(f'cannot find {PARAMS_FILE_NAME} in any of: ' + ', '.join(candidates))


def default_params_file() -> str:
    """Return the path of the default parameter file."""
    return os.path.join(params_dir(), PARAMS_FILE_NAME)


PROFILES_DIR_NAME = 'profiles'


def profile_names() -> list[str]:
    """Return the names of the plant profiles (``params/profiles/NAME.yaml``), sorted."""
    directory = os.path.join(params_dir(), PROFILES_DIR_NAME)
    if not os.path.isdir(directory):
        return []
    return sorted(name[:-len('.yaml')] for name in os.listdir(directory)
                  if name.endswith('.yaml'))


def profile_file(name: str) -> str:
    """
    Return the path of the plant profile ``name`` (an overlay params file).

    ``name`` is a profile of ``params/profiles/`` or the path of a profile file ending in
    ``.yaml`` (an identified one: ``edob-sim identify``'s ``profile.yaml``), checked as a
    params file when it is loaded.

    Raises
    ------
    ParameterError
        No profile of that name (the message lists the known ones).

    """
    if str(name).endswith('.yaml') and (os.sep in str(name) or os.path.isfile(name)):
        return os.path.abspath(name)
    known = profile_names()
    if name not in known:
        raise ParameterError(f'unknown profile {shown(name)} (known: {", ".join(known)})')
    return os.path.join(params_dir(), PROFILES_DIR_NAME, name + '.yaml')


TUNED_DIR_NAME = 'tuned'


def tuned_file(name: str) -> str:
    """
    Return the path of the tuned gains ``params/tuned/NAME.yaml`` (tools/tune_rig.py).

    Raises
    ------
    ParameterError
        No such file.

    """
    path = os.path.join(params_dir(), TUNED_DIR_NAME, name + '.yaml')
    if not os.path.isfile(path):
        raise ParameterError(f'no tuned gains {shown(name)} in {os.path.dirname(path)}')
    return path


MAX_PARAMS_FILE_SIZE = 1024 * 1024   # [bytes] a params or study file larger is refused unread
MAX_NAME_LENGTH = 80       # [characters] of a name a file gives (section, key, study name)
MAX_STRING_LENGTH = 4096   # [characters] of a string value a file gives (a path: PATH_MAX)


def size_text(size: int) -> str:
    """Return a size in bytes as a message says it: ``1048576 bytes (1 MiB)``."""
    mib = size / (1024 * 1024)
    return f'{size} bytes' + (f' ({mib:g} MiB)' if size >= 1024 * 1024 else '')


class YamlFileError(ParameterError):
    """
    A YAML file refused before or while it is parsed; no attribute quotes the file.

    ``reason`` is what is wrong (``it is a directory``, NOT_YAML, ...), ``line`` and
    ``column`` where (1-based, or None), ``read`` False when it was not read at all
    (missing, unreadable, not a regular file, too large), ``limit`` the bound in bytes when
    it was refused by its size.
    """

    def __init__(self, path: str | os.PathLike[str], reason: str, line: int | None = None,
                 column: int | None = None, read: bool = True,
                 limit: int | None = None) -> None:
        self.path, self.reason, self.line, self.column = path, reason, line, column
        self.read, self.limit = read, limit
        if not read:
            super().__init__(f'cannot read {path}: {reason}')
        else:
            super().__init__(f'{path}' + (f' line {line}' if line else '') + f': {reason}')


def _too_large(path: str | os.PathLike[str], size: int | None, limit: int) -> YamlFileError:
    shown_size = size_text(size) if size is not None else f'more than {limit} bytes'
    return YamlFileError(path, f'{shown_size}, larger than the bound of {size_text(limit)}',
                         read=False, limit=limit)


def load_yaml_text(text: str, path: str | os.PathLike[str] = '<text>') -> Any:
    """
    Return the YAML ``text`` parsed with the loader of the params files (no aliases).

    Raises
    ------
    YamlFileError
        Not YAML, an anchor or alias, nested too deeply; the message names ``path`` and the
        line, never the text.

    """
    try:
        return yaml.load(text, Loader=_Yaml12Loader)  # noqa: S506 - SafeLoader subclass
    except _Refused as error:
        mark = error.problem_mark
        raise YamlFileError(path, error.problem, line=mark.line + 1,
                            column=mark.column + 1) from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        raise YamlFileError(path, NOT_YAML, line=mark.line + 1 if mark else None,
                            column=mark.column + 1 if mark else None) from None
    except RecursionError:   # a structure the depth bound does not see (it should not be)
        raise YamlFileError(path, 'not valid YAML: nested too deeply') from None


def read_yaml_file(path: str | os.PathLike[str], limit: int | None = None) -> Any:
    """
    Return the content of the YAML file ``path``; raise YamlFileError naming it otherwise.

    Only a regular file of at most ``limit`` bytes (MAX_PARAMS_FILE_SIZE by default) is
    read: a larger one is refused by its size before a byte is read, and ``/dev/zero`` or a
    FIFO would never end. Anchors and aliases are refused (``_Yaml12Loader``). A message
    names the file and what is wrong, never its contents. Every YAML file of the package's
    users goes through here: params files, studies, a bag's metadata.yaml and sidecar.
    """
    limit = MAX_PARAMS_FILE_SIZE if limit is None else limit
    try:
        status = os.stat(path)
    except OSError as error:
        raise YamlFileError(path, error.strerror or type(error).__name__, read=False) from None
    except ValueError:   # a NUL character in the name
        raise YamlFileError(path, 'not a file name', read=False) from None
    if stat.S_ISDIR(status.st_mode):
        raise YamlFileError(path, 'it is a directory', read=False)
    if not stat.S_ISREG(status.st_mode):
        raise YamlFileError(path, 'not a regular file', read=False)
    if status.st_size > limit:
        raise _too_large(path, status.st_size, limit)
    try:
        with open(path, 'rb') as stream:
            raw = stream.read(limit + 1)   # /proc files say they are empty: read a bound
    except OSError as error:
        raise YamlFileError(path, error.strerror or type(error).__name__, read=False) from None
    if len(raw) > limit:
        raise _too_large(path, None, limit)
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        raise YamlFileError(path, NOT_UTF8) from None
    return load_yaml_text(text, path)


def _read_yaml(path: str | os.PathLike[str]) -> Any:
    """Return the content of the YAML file ``path`` (``read_yaml_file``, the default bound)."""
    return read_yaml_file(path)


_SCHEMA_CACHE: dict[str | os.PathLike[str], dict[str, ParameterSpec]] = {}


def load_schema(path: str | os.PathLike[str] | None = None) -> dict[str, ParameterSpec]:
    """Return ``{name: ParameterSpec}`` from schema.yaml."""
    path = path or os.path.join(params_dir(), SCHEMA_FILE_NAME)
    if path in _SCHEMA_CACHE:
        return _SCHEMA_CACHE[path]
    raw = _read_yaml(path)
    schema: dict[str, ParameterSpec] = {}
    for name, entry in raw.items():
        used_by = entry.get('used_by', [entry['section']])
        schema[name] = ParameterSpec(
            name=name, type=entry['type'], description=entry['description'],
            read_only=bool(entry['read_only']), section=entry['section'],
            used_by=tuple(used_by), unit=str(entry.get('unit', '')),
            range=tuple(entry.get('range', ())), choices=tuple(entry.get('choices', ())))
        if schema[name].type not in TYPES:
            raise ParameterError(f'{path}: {name} has unknown type {entry["type"]!r}')
    _SCHEMA_CACHE[path] = schema
    return schema


# ``used_by`` entries that stand for a group of nodes of the controller table.
CONTROLLERS_TOKEN = 'controllers'              # every controller node
MODEL_CONTROLLERS_TOKEN = 'model_controllers'  # those whose law carries the nominal model
OBSERVED_CONTROLLERS_TOKEN = 'observed_controllers'  # those that run with edob_observer


def node_groups(node_name: str) -> set[str]:
    """Return the names a schema entry's ``used_by`` can give ``node_name`` under."""
    from edob_hydraulics.core import laws
    groups = {node_name}
    if node_name in laws.nodes():
        entry = laws.node_entry(node_name)
        groups.add(CONTROLLERS_TOKEN)
        if laws.law_module(entry).NOMINAL_MODEL:
            groups.add(MODEL_CONTROLLERS_TOKEN)
        if entry.observer is not None:
            groups.add(OBSERVED_CONTROLLERS_TOKEN)
    return groups


def node_parameters(schema: Mapping[str, ParameterSpec],
                    node_name: str) -> dict[str, ParameterSpec]:
    """
    Return the specs a node declares.

    Those of its own section, and the shared ones whose ``used_by`` names it or a group it
    belongs to (``controllers``, ``model_controllers``, ``observed_controllers``, from the
    controller table).
    """
    groups = node_groups(node_name)
    return {name: spec for name, spec in schema.items()
            if spec.section == node_name or groups & set(spec.used_by)}


def _flatten(tree: Mapping[Any, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def check_value(spec: ParameterSpec, value: Any, strict: bool = True,
                quote: bool = True) -> Any:
    """
    Return ``value`` checked against ``spec``; raise ParameterError naming it otherwise.

    With ``strict`` (parameter files, ROS) the type must match as ROS requires: a double
    parameter takes a float literal. Without it (command line) an integer is taken as double.
    A string (or each of a string array's) is at most MAX_STRING_LENGTH characters. The
    message shows the value as ``described(value, quote)`` does: pass ``quote=False`` for a
    value read from a file, so that no string of it is quoted.
    """
    kind = spec.type
    shown_value = described(value, quote)
    if kind == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{spec.name}: expected a double, got {shown_value}')
        if strict and isinstance(value, int):
            raise ParameterError(f'{spec.name}: expected a double, got the integer {value!r} '
                                 f'(write {value}.0)')
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f'{spec.name}: must be finite, got {value!r}')
    elif kind == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{spec.name}: expected an integer, got {shown_value}')
    elif kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(f'{spec.name}: expected true or false, got {shown_value}')
    elif kind == 'string':
        if not isinstance(value, str):
            raise ParameterError(f'{spec.name}: expected a string, got {shown_value}')
        _check_length(spec.name, value)
    elif kind == 'string_array':
        if not isinstance(value, (list, tuple)) or not value or not all(
                isinstance(item, str) for item in value):
            raise ParameterError(f'{spec.name}: expected a non-empty list of strings, '
                                 f'got {shown_value}')
        for index, item in enumerate(value):
            _check_length(f'{spec.name}[{index}]', item)
        value = tuple(value)
    if spec.range and not spec.range[0] <= value <= spec.range[1]:
        raise ParameterError(f'{spec.name}: {value!r} is outside '
                             f'[{spec.range[0]:g}, {spec.range[1]:g}]{_unit(spec)}')
    if spec.choices and value not in spec.choices:
        what = shown_value if quote else 'the value given'
        raise ParameterError(f'{spec.name}: {what} is not one of ' + ', '.join(spec.choices))
    return value


def _check_length(name: str, text: str) -> None:
    if len(text) > MAX_STRING_LENGTH:
        raise ParameterError(f'{name}: a string of {len(text)} characters, longer than the '
                             f'bound of {MAX_STRING_LENGTH}')


def _unit(spec: ParameterSpec) -> str:
    return f' {spec.unit}' if spec.unit and spec.unit != '1' else ''


ROS_PARAMETERS = 'ros__parameters'
_SHOWN_NAME = MAX_NAME_LENGTH   # [characters] of a name from a file shown in a message


def shown(name: object) -> str:
    """Return ``name`` quoted for a message; a longer one than _SHOWN_NAME by its length."""
    name = str(name)
    return repr(name) if len(name) <= _SHOWN_NAME else f'<a name of {len(name)} characters>'


def described(value: object, quote: bool = True) -> str:
    """
    Return ``value`` as a message shows it.

    Numbers and booleans as they are; a string or list quoted (``repr``) when ``quote`` and
    short, otherwise by its kind and length (``a string of 5000 characters``): a value from
    a file is never quoted (``quote=False``), one typed on a command line only when short.
    """
    if value is None or isinstance(value, (bool, int, float)):
        return repr(value)
    if isinstance(value, str):
        if quote and len(value) <= _SHOWN_NAME:
            return repr(value)
        return f'a string of {len(value)} characters'
    if isinstance(value, (list, tuple)):
        text = repr(list(value)) if quote and len(value) <= 8 else ''
        if text and len(text) <= _SHOWN_NAME:
            return text
        return f'a list of {len(value)} items'
    if isinstance(value, dict):
        return f'a mapping of {len(value)} keys'
    return f'a value of type {type(value).__name__}'


def did_you_mean(name: object, known: Iterable[str]) -> str:
    """Return `` (did you mean 'x'?)`` for the closest of ``known`` to ``name``, or ''."""
    close = difflib.get_close_matches(str(name), sorted(known), n=1, cutoff=0.75)
    return f' (did you mean {close[0]!r}?)' if close else ''


def read_params_file(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """
    Return the node sections of a ROS params file: ``{section: {name: value}}``.

    A section is named as rcl reads it: nested namespace keys joined with ``/``
    (``ns: {node: {ros__parameters: ...}}`` is ``ns/node``), as written otherwise (``/**``,
    ``plant_sim``). Parameter names are dotted (``cylinder.mass``). Values are not checked.

    Raises
    ------
    ParameterError
        The file is missing, unreadable, not a regular file, not YAML, not a mapping of node
        sections, or a section holds anything beside ``ros__parameters`` (as rcl refuses it).
        The message names the file and what is wrong, never the file's contents: until the
        whole file has the shape of a params file, not even a key of it (a line of
        ``/etc/shadow`` reads as a key), only its place (``top-level key 2``).

    """
    raw = _read_yaml(path)
    if raw is None:  # empty, or comments only: rcl reads it as no parameters
        return {}
    if not isinstance(raw, dict):
        raise ParameterError(f'{path}: expected node sections with {ROS_PARAMETERS}, '
                             f'not a {_yaml_kind(raw)}')
    _check_sections(path, raw, ())
    sections: dict[str, dict[str, Any]] = {}
    _collect_sections(raw, '', sections)
    return sections


def _yaml_kind(value: object) -> str:
    return 'list' if isinstance(value, list) else 'single value'


def _place(places: Sequence[int]) -> str:
    """Return where a key is, by position only: ``top-level key 2``, ``key 2.1``."""
    if len(places) == 1:
        return f'top-level key {places[0]}'
    return 'key ' + '.'.join(str(place) for place in places)


def _check_sections(path: str | os.PathLike[str], tree: Mapping[Any, Any],
                    places: tuple[int, ...]) -> None:
    """Refuse a tree that is not node sections (or namespaces of them), naming no key."""
    for number, body in enumerate(tree.values(), start=1):
        here = places + (number,)
        prefix = f'{path}: not a ROS params file: {_place(here)}'
        if not isinstance(body, dict) or not body:
            raise ParameterError(f'{prefix} must hold {ROS_PARAMETERS} (a node section) or '
                                 'node sections (a namespace)')
        if ROS_PARAMETERS not in body:
            _check_sections(path, body, here)  # a namespace of nodes
            continue
        if set(body) != {ROS_PARAMETERS}:
            raise ParameterError(f'{prefix} must hold only {ROS_PARAMETERS}')
        parameters = body[ROS_PARAMETERS]
        if parameters is not None and not isinstance(parameters, dict):
            raise ParameterError(f'{prefix}: its {ROS_PARAMETERS} must be a mapping of '
                                 'parameter names')


def _collect_sections(tree: Mapping[Any, Any], prefix: str,
                      sections: dict[str, dict[str, Any]]) -> None:
    """Collect the node sections of a tree ``_check_sections`` took."""
    for key, body in tree.items():
        section = f'{prefix}/{key}' if prefix else str(key)
        if ROS_PARAMETERS not in body:
            _collect_sections(body, section, sections)  # a namespace of nodes
            continue
        sections.setdefault(section, {}).update(_flatten(body[ROS_PARAMETERS] or {}))


def parse_params_file(path: str | os.PathLike[str],
                      schema: Mapping[str, ParameterSpec] | None = None) -> dict[str, Any]:
    """
    Return the flat ``{name: value}`` of a ROS params file, each value validated.

    Unknown sections, unknown names, names in the wrong section, wrong types and values out
    of range raise ParameterError naming the file and the parameter (with the closest known
    name for a misspelt one), as do the file errors of ``read_params_file``.
    """
    schema = schema or load_schema()
    sections = {SHARED_SECTION} | {spec.section for spec in schema.values()}
    values: dict[str, Any] = {}
    for section, parameters in read_params_file(path).items():
        if section not in sections:
            raise ParameterError(f'{path}: unknown node section {shown(section)} '
                                 f'(known: {", ".join(sorted(sections))})')
        expected = 'shared' if section == SHARED_SECTION else section
        for name, value in parameters.items():
            spec = schema.get(name)
            if spec is None:
                raise ParameterError(f'{path}: unknown parameter {shown(name)} in '
                                     f'{shown(section)}' + did_you_mean(name, schema))
            if spec.section != expected:
                where = SHARED_SECTION if spec.section == 'shared' else spec.section
                raise ParameterError(f'{path}: {name} belongs in section {where!r}, '
                                     f'not {shown(section)}')
            try:
                values[name] = check_value(spec, value, quote=False)
            except ParameterError as error:
                raise ParameterError(f'{path}: {error}') from None
    return values


def parse_assignment(text: str, schema: Mapping[str, ParameterSpec]) -> tuple[str, Any]:
    """
    Parse a command-line ``name=value`` against the schema; return ``(name, value)``.

    The value is read as YAML by the params files' loader (no anchors or aliases); a long
    argument is shown by its length only.
    """
    if '=' not in text:
        raise ParameterError(f'--set {shown(text)}: expected name=value')
    name, _, literal = (part.strip() for part in text.partition('='))
    spec = schema.get(name)
    if spec is None:
        close = [known for known in schema if known.endswith('.' + name) or known == name]
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise ParameterError(f'--set: unknown parameter {shown(name)}{hint}')
    value: Any
    if spec.type == 'string':
        value = literal
    else:
        try:
            value = load_yaml_text(literal)
        except YamlFileError as error:
            raise ParameterError(f'--set {name}: not a valid value ({error.reason})') from None
        if spec.type == 'bool' and isinstance(value, str):
            value = {'true': True, 'false': False}.get(value.lower(), value)
    return name, check_value(spec, value, strict=False)


def load_parameters(path: str | Sequence[str | os.PathLike[str]] | None = None,
                    overrides: Iterable[str] | dict[str, Any] = (),
                    schema: Mapping[str, ParameterSpec] | None = None) -> dict[str, Any]:
    """
    Return the validated flat parameters: defaults, then ``path``, then ``overrides``.

    Parameters
    ----------
    path : str or sequence of str, optional
        A params file in ROS format whose values replace the defaults, or several, applied
        in order (a profile, then a user's file).
    overrides : iterable of str or dict
        ``name=value`` strings (command line) or a ``{name: value}`` mapping.
    schema : dict, optional
        The schema; loaded from the params directory by default.

    Returns
    -------
    dict
        ``{name: value}`` for every parameter of the schema.

    """
    schema = schema or load_schema()
    defaults_path = default_params_file()
    values = parse_params_file(defaults_path, schema)
    missing = sorted(set(schema) - set(values))
    if missing:
        raise ParameterError(f'{defaults_path}: no default for ' + ', '.join(missing))
    for overlay in [path] if isinstance(path, str) else (path or ()):
        if overlay:
            values.update(parse_params_file(overlay, schema))
    if isinstance(overrides, dict):
        for name, value in overrides.items():
            if name not in schema:
                raise ParameterError(f'unknown parameter {shown(name)}')
            values[name] = check_value(schema[name], value, strict=False)
    else:
        for text in overrides:
            name, value = parse_assignment(text, schema)
            values[name] = value
    check_consistency(values)
    return values


def check_consistency(values: Mapping[str, Any]) -> None:
    """
    Raise ParameterError where parameters are valid alone but not together.

    Checks only the rules whose parameters are all in ``values`` (a node holds a subset).
    """
    for names, holds, message in _CONSISTENCY_RULES:
        if all(name in values for name in names) and not holds(*(values[n] for n in names)):
            raise ParameterError(message(*(values[n] for n in names)))


_CONSISTENCY_RULES: tuple[tuple[tuple[str, ...], Callable[..., bool],
                                Callable[..., str]], ...] = (
    (('hydraulics.tank_pressure', 'hydraulics.supply_pressure'), lambda pt, ps: pt < ps,
     lambda pt, ps: f'hydraulics.tank_pressure ({pt:g} Pa) must be below '
                    f'hydraulics.supply_pressure ({ps:g} Pa)'),
    (('cylinder.dead_volume_rod', 'cylinder.annulus_area', 'cylinder.stroke'),
     lambda v02, a2, stroke: v02 > a2 * stroke,
     lambda v02, a2, stroke: f'cylinder.dead_volume_rod ({v02:g} m^3) must exceed '
                             f'annulus_area * stroke = {a2 * stroke:g} m^3'),
    (('cylinder.annulus_area', 'cylinder.piston_area'), lambda a2, a1: a2 < a1,
     lambda a2, a1: f'cylinder.annulus_area ({a2:g} m^2) must be below '
                    f'cylinder.piston_area ({a1:g} m^2)'),
    (('initial_position', 'cylinder.stroke'), lambda x0, stroke: 0.0 <= x0 <= stroke,
     lambda x0, stroke: f'initial_position ({x0:g} m) must lie within [0, {stroke:g}] m'),
    (('observer.disturbance_min', 'observer.disturbance_max'), lambda low, high: low < high,
     lambda low, high: f'observer.disturbance_min ({low:g} N) must be below '
                       f'observer.disturbance_max ({high:g} N)'),
    (('observer.damping_min', 'observer.damping_max'), lambda low, high: low < high,
     lambda low, high: f'observer.damping_min ({low:g} N s^2/m^2) must be below '
                       f'observer.damping_max ({high:g} N s^2/m^2)'),
)
