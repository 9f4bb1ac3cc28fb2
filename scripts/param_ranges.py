#!/usr/bin/env python3
"""Extract the parameter ranges a firmware's source documents into ``gateway/data/param_ranges.json``.

    python scripts/param_ranges.py ardupilot CHECKOUT [--commit SHA] [--out FILE]
    python scripts/param_ranges.py px4 CHECKOUT [--commit SHA] [--out FILE]

Each run replaces one flavour's part of the file and keeps the other's. CHECKOUT is the
firmware's source tree: a git work tree (its ``HEAD`` is recorded) or an export of one
commit (then ``--commit`` names it). Every parameter name maps to what its documentation
constrains (``gateway.param_ranges`` reads it):

* ``{"range": [low, high]}``: ``@Range: low high`` (ArduPilot), ``@min`` / ``@max`` or YAML
  ``min`` / ``max`` (PX4; an end not published is ``null``);
* ``{"values": [codes]}``: ``@Values: 0:Disabled,1:Enabled`` (ArduPilot), ``@value`` /
  ``@boolean`` or YAML ``type: enum`` / ``boolean`` (PX4);
* ``{"bitmask_bits": n}``: ``@Bitmask`` / ``@bit`` / ``type: bitmask``, ``n`` the highest
  documented bit plus one;
* both ``range`` and ``values`` when both are published (a value is documented when it is
  within either), ``{}`` when the parameter is documented with none of them.

A name documented more than once with different constraints (a driver's and another's, one
per board) gets their union: a value is documented when any of them documents it.

**ArduPilot**, the ArduCopter vehicle, as ArduPilot's own ``Tools/autotest/param_metadata/
param_parse.py`` reads the comments inside every ``var_info`` table: ``ArduCopter/Parameters.cpp``
at the top (names as written), ``libraries/AP_Vehicle/AP_Vehicle.cpp`` rooted at the empty
prefix as well, and every ``// @Group: PREFIX`` + ``// @Path: FILE[,FILE...]`` below them,
followed recursively: a group's parameters are named ``parent prefix + PREFIX + @Param``, its
paths are relative to the file that names them (in ``Parameters.cpp`` a path without a ``/``
is in ``ArduCopter/``, one with a ``/`` under ``libraries/``). ``@Param{Plane}: X`` is left out,
a ``{Copter}``-tagged field replaces the untagged one (tagged ``Values``/``Bitmask`` lines
append to each other), a parameter whose ``Values``/``Bitmask`` are tagged for other vehicles
only is not Copter's, ``@Vector3Parameter`` names ``_X``, ``_Y``, ``_Z``, and
``@CopyFieldsFrom`` / ``@CopyValuesFrom`` copy another parameter's; a block not followed by a
blank line or its definition documents nothing (as in param_parse.py). Where a helicopter file
(``*Heli*``) and another one document the same name (``ATC_`` and ``AUTOTUNE_`` list both), the
multicopter's is kept (param_parse.py keeps the last file listed, the helicopter's). The Lua
applets' parameters (a script's, not the firmware's) are not read.

**PX4**, every module under ``src/`` (names are global in PX4; a build holds the modules of its
board): ``/** ... @min @max @value @bit @boolean */`` comments right before
``PARAM_DEFINE_INT32/FLOAT(NAME, default)`` in ``.c`` and ``.h`` files (as
``src/lib/parameters/px4params/srcparser.py`` reads them), and the ``parameters:`` sections of
``module.yaml`` and ``params_*.yaml`` files (as ``Tools/module_config/generate_params.py``
turns them into the same comments, ``${i}`` names expanded over ``num_instances`` from
``instance_start``). Parameters made per board from ``actuator_output`` and ``serial_config``
sections (timer and serial-port configurations) are not read: they are not in the data.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "gateway" / "data" / "param_ranges.json"
FORMAT = 1

Number = int | float
Constraint = dict[str, Any]


def number(text: str) -> Number:
    """A documented number: an int when it is whole (``30``, ``1e3``), else a float (C's ``0.5f`` read as
    0.5); ValueError when it is none or not finite."""
    text = text.strip()
    if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?[fF]", text):
        text = text[:-1]
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number")
    return int(value) if value.is_integer() else value


# --- ArduPilot ----------------------------------------------------------------------------------

_AP_PARAM = re.compile(r"^\s*//\s*@Param(?:\{([^}]*)\})?\s*:\s*(\w+)")
_AP_FIELD = re.compile(r"^\s*//\s*@(\w+)(?:\{([^}]*)\})?\s*:\s?(.*?)\s*$")
_AP_GROUP = re.compile(r"^\s*//\s*@Group\s*:\s*(\w+)")
_AP_PATH = re.compile(r"^\s*//\s*@Path\s*:\s*(\S.*?)\s*$")
_AP_END = re.compile(r"^[ \t]+[A-Z]")
_LISTS = ("Values", "Bitmask")   # fields whose lines add up (comma-separated code:label pairs)
#: Files documenting the helicopter frame of ArduCopter: for a name another file documents too
#: (ATC_ and AUTOTUNE_ list both), the multicopter's documentation is the one kept.
HELI_FILES = r"(^|/)[^/]*Heli[^/]*$"


@dataclass
class _Doc:
    """One documentation of one parameter name: its fields for the vehicle, where it was read."""

    name: str
    fields: dict[str, str]
    source: str
    suffix: str = ""          # "_X" ... of a Vector3Parameter (copies take the same axis)


@dataclass
class Extraction:
    """What one firmware documents: constraints by name, where each came from, what could not be read."""

    parameters: dict[str, Constraint]
    problems: list[str] = field(default_factory=list)
    merged: list[str] = field(default_factory=list)      # names documented differently more than once
    files: int = 0


class ArduPilotSource:
    """The documentation comments of one ArduPilot vehicle (``vehicle_dir`` / ``vehicle`` tag)."""

    def __init__(self, root: Path, vehicle_dir: str = "ArduCopter", vehicle: str = "Copter",
                 secondary: str | None = HELI_FILES) -> None:
        self.root, self.vehicle_dir, self.vehicle = Path(root), vehicle_dir, vehicle
        self.secondary = None if secondary is None else re.compile(secondary)
        self.docs: dict[str, list[_Doc]] = defaultdict(list)
        self.problems: list[str] = []
        self._seen: set[tuple[Path, str]] = set()

    def extract(self) -> Extraction:
        top = self.root / self.vehicle_dir / "Parameters.cpp"
        if not top.is_file():
            raise SystemExit(f"param_ranges: {top} not found: not an ArduPilot checkout")
        self._read(top, "", top=True)
        self._read(self.root / "libraries" / "AP_Vehicle" / "AP_Vehicle.cpp", "")
        self._copy_fields()
        parameters, merged = {}, []
        for name in sorted(self.docs):
            docs = self.docs[name]
            if self.secondary is not None and not all(self.secondary.search(doc.source) for doc in docs):
                docs = [doc for doc in docs if not self.secondary.search(doc.source)]
            constraints = []
            for doc in docs:
                constraint, problems = ardupilot_constraint(doc.fields)
                self.problems += [f"{doc.source}: {name}: {problem}" for problem in problems]
                constraints.append(constraint)
            parameters[name] = union(constraints)
            if len({json.dumps(c, sort_keys=True) for c in constraints}) > 1:
                merged.append(name)
        return Extraction(parameters, self.problems, merged, len({path for path, _ in self._seen}))

    def version(self) -> str | None:
        """``THISFIRMWARE`` of the vehicle's ``version.h`` ("ArduCopter V4.7.0-dev")."""
        path = self.root / self.vehicle_dir / "version.h"
        match = re.search(r'#define\s+THISFIRMWARE\s+"([^"]+)"', path.read_text(errors="replace")) \
            if path.is_file() else None
        return match.group(1) if match else None

    # --- reading --------------------------------------------------------------------------------

    def _relative(self, path: Path) -> str:
        try:
            return path.relative_to(self.root).as_posix()
        except ValueError:
            return str(path)

    def _resolve(self, including: Path, path: str, *, top: bool) -> Path:
        if top:  # param_parse.py: the vehicle's groups name a file in the vehicle's folder or under libraries/
            base = including.parent if "/" not in path else self.root / "libraries"
        else:
            base = including.parent
        return Path(os.path.normpath(base / path))

    def _read(self, path: Path, prefix: str, *, top: bool = False) -> None:
        if (path, prefix) in self._seen:
            return
        self._seen.add((path, prefix))
        if not path.is_file():
            self.problems.append(f"{self._relative(path)}: not found (group {prefix or '(root)'})")
            return
        lines = path.read_text(errors="replace").splitlines()
        source = self._relative(path)
        groups: list[tuple[str, list[str]]] = []
        for i, line in enumerate(lines):
            param = _AP_PARAM.match(line)
            if param:
                fields = self._fields(lines, i + 1)
                if fields is None:
                    self.problems.append(f"{source}:{i + 1}: @Param {param.group(2)}: the block is not followed "
                                         "by its definition (not documented)")
                else:
                    self._param(prefix, param.group(1), param.group(2), fields, source)
                continue
            group = _AP_GROUP.match(line)
            if group:
                paths = []
                for following in lines[i + 1:]:
                    found = _AP_PATH.match(following)
                    if not found:
                        break
                    paths += [p.strip() for p in found.group(1).split(",") if p.strip()]
                if not paths:
                    self.problems.append(f"{source}: @Group {group.group(1)} has no @Path")
                groups.append((group.group(1), paths))
        for name, paths in groups:
            for each in paths:
                self._read(self._resolve(path, each, top=top), prefix + name)

    @staticmethod
    def _fields(lines: list[str], start: int) -> list[tuple[str, str | None, str]] | None:
        """The ``// @Field{Tags}: value`` lines of one parameter's block; None when the block is not
        ended by a blank line or its definition (an indented line starting with a capital, as
        param_parse.py asks: a block cut by another comment or an ``#if`` documents nothing)."""
        fields = []
        for line in lines[start:]:
            found = _AP_FIELD.match(line)
            if found is None:
                return fields if not line.strip() or _AP_END.match(line) else None
            fields.append((found.group(1), found.group(2), found.group(3)))
        return fields

    def _param(self, prefix: str, only: str | None, name: str, fields: list[tuple[str, str | None, str]],
               source: str) -> None:
        if only is not None and self.vehicle not in _tags(only):
            return
        resolved = self._for_vehicle(fields)
        if resolved is None:
            return
        full = prefix + name
        if "Vector3Parameter" in resolved:
            for axis in ("_X", "_Y", "_Z"):
                self.docs[full + axis].append(_Doc(full + axis, dict(resolved), source, axis))
        else:
            self.docs[full].append(_Doc(full, resolved, source))

    def _for_vehicle(self, fields: list[tuple[str, str | None, str]]) -> dict[str, str] | None:
        """The fields as the vehicle reads them; None when the parameter is another vehicle's only."""
        resolved: dict[str, str] = {}
        for name, tags, value in fields:
            if tags is None:
                resolved[name] = resolved[name] + "," + value if name in _LISTS and name in resolved else value
        tagged_here: set[str] = set()
        tagged_elsewhere = False
        for name, tags, value in fields:
            if tags is None:
                continue
            if self.vehicle not in _tags(tags):
                tagged_elsewhere = tagged_elsewhere or name in _LISTS
                continue
            if name in _LISTS and name in tagged_here:
                resolved[name] += "," + value
            else:
                resolved[name] = value
            tagged_here.add(name)
        if tagged_elsewhere and not any(name in resolved for name in _LISTS):
            return None
        return resolved

    def _copy_fields(self) -> None:
        """``@CopyValuesFrom: NAME`` takes NAME's values, ``@CopyFieldsFrom: NAME`` every field it lacks."""
        def source_of(doc: _Doc, wanted: str, chain: tuple[str, ...]) -> dict[str, str] | None:
            found = self.docs.get(wanted + doc.suffix)
            if not found or wanted + doc.suffix in chain:
                self.problems.append(f"{doc.source}: {doc.name}: no parameter {wanted + doc.suffix} to copy from")
                return None
            resolve(found[0], chain + (wanted + doc.suffix,))
            return found[0].fields

        def resolve(doc: _Doc, chain: tuple[str, ...] = ()) -> None:
            values_from = doc.fields.pop("CopyValuesFrom", None)
            if values_from is not None:
                other = source_of(doc, values_from, chain + (doc.name,))
                if other is not None and "Values" in other:
                    doc.fields["Values"] = other["Values"]
            fields_from = doc.fields.pop("CopyFieldsFrom", None)
            if fields_from is not None:
                other = source_of(doc, fields_from, chain + (doc.name,))
                for key, value in (other or {}).items():
                    doc.fields.setdefault(key, value)

        for docs in list(self.docs.values()):
            for doc in docs:
                resolve(doc)


def _tags(text: str) -> set[str]:
    return {tag.strip() for tag in text.split(",")}


def ardupilot_constraint(fields: dict[str, str]) -> tuple[Constraint, list[str]]:
    """The constraint of one parameter's fields (``Range``, ``Values``, ``Bitmask``), and what was unreadable."""
    constraint: Constraint = {}
    problems = []
    if "Range" in fields:
        parts = fields["Range"].split()
        try:
            if len(parts) != 2:
                raise ValueError("not two numbers")
            constraint["range"] = [number(parts[0]), number(parts[1])]
        except ValueError as exc:
            problems.append(f"@Range {fields['Range']!r}: {exc}")
    for key, out in (("Values", "values"), ("Bitmask", "bitmask_bits")):
        if key not in fields:
            continue
        codes = []
        for item in fields[key].split(","):
            code, sep, _label = item.partition(":")
            try:
                if not sep:
                    raise ValueError("no CODE:label")
                codes.append(number(code))
            except ValueError as exc:
                problems.append(f"@{key} item {item.strip()!r}: {exc}")
        if not codes:
            continue
        if out == "values":
            constraint["values"] = sorted(set(codes))
        elif all(isinstance(bit, int) and 0 <= bit < 64 for bit in codes):
            constraint["bitmask_bits"] = max(codes) + 1
        else:
            problems.append(f"@Bitmask {fields[key]!r}: bits are not 0..63")
    return constraint, problems


# --- PX4 ----------------------------------------------------------------------------------------

_PX4_DEFINE = re.compile(r"^[ \t]*(?:PX4_)?PARAM_DEFINE_(?:INT32|FLOAT)\s*\(\s*([A-Za-z_][A-Za-z0-9_]*)", re.M)
_PX4_COMMENTED = re.compile(r"/\*\*((?:(?!\*/).)*)\*/\s*(?:PX4_)?PARAM_DEFINE_(?:INT32|FLOAT)\s*\(\s*"
                            r"([A-Za-z_][A-Za-z0-9_]*)", re.S)
_PX4_TAG = re.compile(r"^\s*\*?\s*@(\w+)[ \t]*(.*?)\s*$", re.M)


def px4_comment_constraint(comment: str) -> tuple[Constraint, list[str]]:
    """The constraint of one ``/** ... */`` comment's ``@min``, ``@max``, ``@value``, ``@bit``, ``@boolean``."""
    low = high = None
    values: list[Number] = []
    bits: list[int] = []
    problems = []
    for tag, text in _PX4_TAG.findall(comment):
        try:
            if tag == "min":
                low = number(text.split()[0])
            elif tag == "max":
                high = number(text.split()[0])
            elif tag == "value":
                values.append(number(text.split()[0]))
            elif tag == "bit":
                bits.append(int(text.split()[0]))
            elif tag == "boolean":
                values += [0, 1]
        except (ValueError, IndexError):
            problems.append(f"@{tag} {text!r} is not a number")
    return _px4_constraint(low, high, values, bits), problems


def _px4_constraint(low: Number | None, high: Number | None, values: Iterable[Number],
                    bits: Iterable[int]) -> Constraint:
    constraint: Constraint = {}
    values, bits = sorted(set(values)), sorted(set(bits))
    if bits:
        constraint["bitmask_bits"] = bits[-1] + 1   # generate_params.py adds min 0, max 2**n - 1: the same
        return constraint
    if low is not None or high is not None:
        constraint["range"] = [low, high]
    if values:
        constraint["values"] = values
    return constraint


def px4_yaml_constraint(spec: dict[str, Any]) -> Constraint:
    """The constraint of one ``definitions`` entry of a PX4 module YAML file."""
    kind = spec.get("type")
    values = list(spec.get("values", {})) if kind == "enum" else [0, 1] if kind == "boolean" else []
    bits = list(spec.get("bit", {})) if kind == "bitmask" else []
    low, high = spec.get("min"), spec.get("max")
    return _px4_constraint(None if low is None else number(str(low)), None if high is None else number(str(high)),
                           [number(str(v)) for v in values], [int(b) for b in bits])


def px4_yaml_names(name: str, spec: dict[str, Any]) -> list[str]:
    """The names one definition makes: ``${i}`` for each instance from ``instance_start``."""
    count, start = int(spec.get("num_instances", 1)), int(spec.get("instance_start", 0))
    return sorted({name.replace("${i}", str(start + i)) for i in range(count)})


class PX4Source:
    """The parameter documentation of a PX4 source tree (every module under ``src/``)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def extract(self) -> Extraction:
        src = self.root / "src"
        if not src.is_dir():
            raise SystemExit(f"param_ranges: {src} not found: not a PX4 checkout")
        found: dict[str, list[Constraint]] = defaultdict(list)
        problems: list[str] = []
        files = 0
        for path in sorted(p for p in src.rglob("*") if p.suffix in (".c", ".h") and p.is_file()):
            text = path.read_text(errors="replace")
            if "PARAM_DEFINE_" not in text:
                continue
            defined = _PX4_DEFINE.findall(text)
            if not defined:
                continue
            files += 1
            commented = set()
            for match in _PX4_COMMENTED.finditer(text):
                constraint, trouble = px4_comment_constraint(match.group(1))
                found[match.group(2)].append(constraint)
                commented.add(match.group(2))
                problems += [f"{path.relative_to(self.root)}: {match.group(2)}: {t}" for t in trouble]
            for name in defined:          # defined without a comment: documented with nothing
                if name not in commented:
                    found[name].append({})
        yaml = _yaml()
        for path in sorted(src.rglob("*.yaml")):
            text = path.read_text(errors="replace")
            if "parameters" not in text or "definitions" not in text:
                continue
            try:
                document = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                problems.append(f"{path.relative_to(self.root)}: not YAML ({exc})")
                continue
            sections = document.get("parameters") if isinstance(document, dict) else None
            if not isinstance(sections, list):
                continue
            files += 1
            for section in sections:
                for name, specs in ((section or {}).get("definitions") or {}).items():
                    for spec in specs if isinstance(specs, list) else [specs]:
                        try:
                            constraint = px4_yaml_constraint(spec)
                        except (TypeError, ValueError) as exc:
                            problems.append(f"{path.relative_to(self.root)}: {name}: {exc}")
                            constraint = {}
                        for each in px4_yaml_names(name, spec):
                            found[each].append(constraint)
        parameters = {name: union(found[name]) for name in sorted(found)}
        merged = [name for name in sorted(found) if len({json.dumps(c, sort_keys=True) for c in found[name]}) > 1]
        return Extraction(parameters, problems, merged, files)


def _yaml():
    try:
        import yaml
    except ImportError:  # pragma: no cover - PyYAML comes with the project's environment
        raise SystemExit("param_ranges: PX4's module YAML files need PyYAML (pip install pyyaml)") from None
    return yaml


# --- both ---------------------------------------------------------------------------------------

def union(constraints: list[Constraint]) -> Constraint:
    """One constraint documenting every value any of ``constraints`` documents (a range covers the
    ranges, the values are joined, a bitmask mixed with ranges or values becomes its 0..2**n-1)."""
    distinct = []
    for constraint in constraints:
        if constraint not in distinct:
            distinct.append(constraint)
    if len(distinct) == 1:
        return distinct[0]
    if not distinct or any(not c for c in distinct):
        return {}
    if all(set(c) == {"bitmask_bits"} for c in distinct):
        return {"bitmask_bits": max(c["bitmask_bits"] for c in distinct)}
    ranges, values = [], set()
    for constraint in distinct:
        if "bitmask_bits" in constraint:
            ranges.append([0, 2 ** constraint["bitmask_bits"] - 1])
        if "range" in constraint:
            ranges.append(constraint["range"])
        values.update(constraint.get("values", ()))
    merged: Constraint = {}
    if ranges:
        lows, highs = [r[0] for r in ranges], [r[1] for r in ranges]
        merged["range"] = [None if None in lows else min(lows), None if None in highs else max(highs)]
    if values:
        merged["values"] = sorted(values)
    return merged


def git_commit(checkout: Path) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return done.stdout.strip() or None


def flavour_section(flavour: str, checkout: Path, commit: str) -> tuple[dict[str, Any], Extraction]:
    """The data of one flavour: where it came from and its parameters."""
    if flavour == "ardupilot":
        source = ArduPilotSource(checkout)
        extraction = source.extract()
        section = {"firmware": source.version() or "ArduCopter", "repository": "ArduPilot/ardupilot"}
    else:
        extraction = PX4Source(checkout).extract()
        section = {"firmware": "PX4", "repository": "PX4/PX4-Autopilot"}
    section["commit"] = commit
    section["parameters"] = extraction.parameters
    return section, extraction


def write(path: Path, document: dict[str, Any]) -> None:
    """Compact JSON, one parameter a line (diffs stay readable), written whole or not at all."""
    def compact(value: Any) -> str:
        return json.dumps(value, separators=(",", ":"), sort_keys=True)

    lines = ["{" + f'"format":{FORMAT},"flavours":{{']
    flavours = sorted(document["flavours"])
    for i, flavour in enumerate(flavours):
        section = document["flavours"][flavour]
        head = {key: value for key, value in section.items() if key != "parameters"}
        lines.append(f"{compact(flavour)}:" + compact(head)[:-1] + ',"parameters":{')
        names = sorted(section["parameters"])
        lines += [f"{compact(name)}:{compact(section['parameters'][name])}" + ("," if j < len(names) - 1 else "")
                  for j, name in enumerate(names)]
        lines.append("}}" + ("," if i < len(flavours) - 1 else ""))
    lines.append("}}")
    text = "\n".join(lines) + "\n"
    json.loads(text)  # the file is JSON, whatever the layout
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("flavour", choices=("ardupilot", "px4"))
    parser.add_argument("checkout", type=Path, help="the firmware's source tree")
    parser.add_argument("--commit", help="the commit the tree is (default: the checkout's git HEAD)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"the data file (default: {DEFAULT_OUT})")
    parser.add_argument("-v", "--verbose", action="store_true", help="list what could not be read")
    args = parser.parse_args(argv)
    commit = args.commit or git_commit(args.checkout)
    if not commit or not re.fullmatch(r"[0-9a-f]{40}", commit):
        parser.error(f"--commit: give the 40-hex commit {args.checkout} is (git found {commit!r})")
    section, extraction = flavour_section(args.flavour, args.checkout, commit)
    document = json.loads(args.out.read_text()) if args.out.is_file() else {"format": FORMAT, "flavours": {}}
    document["flavours"][args.flavour] = section
    write(args.out, document)
    parameters = extraction.parameters
    counts = {kind: sum(kind in c for c in parameters.values()) for kind in ("range", "values", "bitmask_bits")}
    print(f"{args.flavour}: {len(parameters)} parameters from {extraction.files} files at {commit[:12]} "
          f"({counts['range']} ranges, {counts['values']} value lists, {counts['bitmask_bits']} bitmasks, "
          f"{sum(not c for c in parameters.values())} unconstrained; {len(extraction.merged)} documented "
          f"differently more than once, joined) -> {args.out} ({args.out.stat().st_size} bytes)")
    if extraction.problems:
        print(f"{len(extraction.problems)} things not read" + (":" if args.verbose else " (-v lists them)"),
              file=sys.stderr)
        for problem in extraction.problems if args.verbose else ():
            print(f"  {problem}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
