"""Loading mission files: read, parse YAML with line numbers, validate, read every mesh, and turn every problem
into one :class:`uavplan.fleet.errors.MissionFileError` whose message is a single
``file:line: field.path: what must hold, got what`` line."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ..errors import MissionFileError
from ..meshes import MeshArrays, load_mesh, watertight_warning
from . import limits
from .adapter import mesh_source
from .errortext import describe, show
from .identity import mission_hash
from .model import Mission
from .yamlmap import YamlProblem, format_loc, parse_yaml


def mission_meshes(mission: Mission) -> dict[str, MeshArrays]:
    """Triangles of every mesh obstacle, by name, in world coordinates (read-only arrays).

    A loaded mission has read and checked them already; otherwise they are read now."""
    if mission._meshes is None:
        mission._meshes = {o.name: load_mesh(mesh_source(o)) for o in mission.obstacles if o.mesh is not None}
    return dict(mission._meshes)


def mesh_warnings(mission: Mission) -> list[str]:
    """One line per mesh obstacle whose mesh is not watertight, naming it and saying what the planner assumes."""
    arrays = mission_meshes(mission)
    out = []
    for o in mission.mesh_obstacles():
        assert o.mesh is not None
        text = watertight_warning(o.name, o.mesh.file, arrays[o.name])
        if text is not None:
            out.append(f"{o.where}: {text}" if o.where else text)
    return out


def _read(label: str) -> tuple[Path, bytes, str]:
    path = Path(label)
    try:
        size = path.stat().st_size if path.is_file() else 0
        if size > limits.MAX_FILE_BYTES:
            raise MissionFileError(f"is {size / 2**20:.1f} MiB, more than the limit of "
                                   f"{limits.MAX_FILE_BYTES / 2**20:g} MiB for a mission file", source=label)
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MissionFileError(f"mission file not found (looked for {os.path.abspath(path)})",
                               source=label) from None
    except IsADirectoryError:
        raise MissionFileError("is a folder, not a mission file", source=label) from None
    except OSError as exc:
        raise MissionFileError(f"cannot read the mission file: {exc.strerror or exc}", source=label) from None
    return path, raw, _decode(raw, label)


def _decode(raw: bytes, label: str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise MissionFileError(f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start} cannot be "
                               f"decoded", source=label, line=line) from None


def _count_obstacles(text: str, label: str) -> None:
    """Refuse more than ``limits.MAX_OBSTACLES`` obstacles before the line-keeping parse (some 15 us per byte):
    libyaml's composer counts them in a tenth of that time. A file it cannot compose is left to the full parse,
    which names the problem."""
    if len(text) < 64 * 1024:  # too small to hold that many obstacles
        return
    try:
        root = yaml.compose(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (yaml.YAMLError, RecursionError, ValueError):
        return
    if not isinstance(root, MappingNode):
        return
    for key, value in root.value:
        if isinstance(key, ScalarNode) and key.value == "obstacles" and isinstance(value, SequenceNode) \
                and len(value.value) > limits.MAX_OBSTACLES:
            raise MissionFileError(f"{len(value.value)} obstacles, more than the limit of {limits.MAX_OBSTACLES}: "
                                   f"merge small ones into meshes", source=label, line=key.start_mark.line + 1,
                                   path="obstacles")


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Read, parse and validate a mission file, meshes included.

    Parameters
    ----------
    path : the file; relative paths are taken from the current directory and mesh files from the mission
        file's folder. Messages name the file as given here.

    Raises
    ------
    MissionFileError
        For every problem (missing or unreadable file, YAML syntax, schema, semantics, unusable mesh), with
        a one-line ``file:line: field.path: ...`` message; all schema problems are in ``errors``.
    """
    label = os.fspath(path)
    file, raw, text = _read(label)
    return _load(label, raw, text, context={"base_dir": file.parent, "source": label}, file=file)


def load_mission_bytes(raw: bytes, *, label: str, meshes_in: Path) -> Mission:
    """Parse and validate a mission sent as bytes (a planner service's request), meshes included, with every
    mesh path confined to the folder ``meshes_in``.

    A mesh path must be relative and name a regular file inside ``meshes_in`` once every ``..`` and symbolic
    link is resolved; an absolute path, an escape and a missing file all get the same message, so that the
    sender learns nothing about which files exist outside (or inside) the folder. Messages name the mission
    ``label``. Raises :class:`MissionFileError` as :func:`load_mission` does.
    """
    text = _decode(raw, label)
    return _load(label, raw, text, context={"base_dir": meshes_in, "source": label, "confine": True}, file=None)


def _load(label: str, raw: bytes, text: str, *, context: dict[str, Any], file: Path | None) -> Mission:
    _count_obstacles(text, label)
    try:
        doc = parse_yaml(text)
    except YamlProblem as exc:
        raise MissionFileError(exc.text, source=label, line=exc.line) from None
    if not isinstance(doc.data, dict):
        raise MissionFileError(f"the top level must be a mapping with the keys version, site, vehicles, got "
                               f"{show(doc.data)}", source=label, line=doc.line_of(())) from None
    planner = doc.data.get("planner")
    if isinstance(planner, dict):
        from uavplan.pso import DEFAULT_ITERATIONS

        n, it = planner.get("particles", 48), planner.get("iterations", DEFAULT_ITERATIONS)
        # each within its own range (else the schema names the field and its range) but together too many
        if isinstance(n, int) and isinstance(it, int) and 0 < n <= 10**5 and 0 < it <= 10**5 \
                and n * it > limits.MAX_SWARM_EVALUATIONS:
            raise MissionFileError(f"particles x iterations must be <= {limits.MAX_SWARM_EVALUATIONS} "
                                   f"evaluations per vehicle, got {n} x {it} = {n * it}", source=label,
                                   line=doc.line_of(("planner",)), path="planner")
    try:
        mission = Mission.model_validate(doc.data, context=context)
    except ValidationError as exc:
        found: list[tuple[int, int, str, str]] = []
        errs = exc.errors(include_url=False)
        # pydantic also reports a length error on a sequence whose items failed (it counts the valid ones):
        # that is a consequence, not a problem of its own, so drop it when an item below it has an error
        errs = [e for e in errs if e["type"] not in ("too_short", "too_long") or not any(
            len(o["loc"]) > len(e["loc"]) and tuple(o["loc"][: len(e["loc"])]) == tuple(e["loc"]) for o in errs)]
        for n, err in enumerate(errs):
            for loc, msg in describe(err, Mission):
                line, exact = doc.locate(loc)
                # on one line, a problem with a value written there comes before a key missing below it
                found.append((line, n if exact else n + 1_000_000, format_loc(loc), msg))
        found.sort(key=lambda e: (e[0], e[1]))
        line, _, where, msg = found[0]
        raise MissionFileError(msg, source=label, line=line, path=where,
                               errors=[(ln, p, m) for ln, _, p, m in found]) from None
    except RecursionError:
        raise MissionFileError("nesting is too deep to validate", source=label) from None
    mission._source_path, mission._source_text, mission._source_label = file, text, label
    mission._document = doc
    for i, o in enumerate(mission.obstacles):
        o._where = (label, doc.line_of(("obstacles", i)), f"obstacles[{i}]")
    meshes = mission_meshes(mission)  # read and check every mesh now, so that a loaded mission is a usable one
    triangles = sum(len(m[1]) for m in meshes.values())
    if triangles > limits.MAX_TRIANGLES_PER_SITE:
        raise MissionFileError(f"its meshes have {triangles} triangles together, more than the limit of "
                               f"{limits.MAX_TRIANGLES_PER_SITE} per site: decimate the largest", source=label,
                               line=doc.line_of(("obstacles",)), path="obstacles")
    mission._content_hash = mission_hash(raw, mission.obstacles)
    return mission


def validate_file(path: str | os.PathLike[str]) -> Mission:
    """Check a mission file completely (schema, semantics, meshes); the same as :func:`load_mission`."""
    return load_mission(path)


def mission_json_schema() -> dict[str, Any]:
    """JSON Schema (2020-12) of the mission file format."""
    schema = Mission.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "uavplan mission file",
            **{k: v for k, v in schema.items() if k != "title"}}
