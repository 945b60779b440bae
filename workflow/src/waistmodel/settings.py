"""Settings of every stage, from one definition and one validator: the config schema.

``schemas/config.schema.json`` (shipped inside the package; ``workflow/schemas`` links to it) states
each setting's type, range, default and meaning. :data:`DEFAULTS` is generated from its defaults;
``config/config.yaml`` repeats them for users to edit and a test keeps the two equal. Every check of
a setting goes through :func:`problems`, which validates against the schema with ``jsonschema`` and
words each violation as one line naming the key (plus what a JSON schema cannot say: numbers must
be finite). The workflow checks its whole config with :func:`config_problems` when it starts; a
stage command checks its section once, with :func:`stage_settings`, and hands the checked dict to
the algorithms, which do not check it again. :func:`check_param` checks one argument that is not a
setting (a leg length, a duration) the same way.
"""

from __future__ import annotations

import copy
import difflib
import functools
import hashlib
import json
import math
import numbers
from importlib.resources import files
from typing import Any

import jsonschema

from waistmodel.errors import InputError

__all__ = [
    "DEFAULTS",
    "MAX_MAGNITUDE",
    "RENAMED",
    "SCHEMAS_DIR",
    "SCHEMA_PATH",
    "check_param",
    "check_setting",
    "config_problems",
    "normalise_config",
    "number_fault",
    "problems",
    "settings_digest",
    "shown_number",
    "stage_settings",
    "unit_of",
    "yaml_problem",
]

# the JSON schemas ship inside the package (workflow/schemas links here for the workflow)
SCHEMAS_DIR = files("waistmodel") / "schemas"
SCHEMA_PATH = SCHEMAS_DIR / "config.schema.json"

RENAMED: dict[str, str] = {
    "model.max_centre_step_fraction": "the centre warning now looks at the spread of the cycle "
    "centres over the whole trial, not at one step between neighbours: use "
    "model.max_centre_spread_fraction (default 0.15)",
}
"""Settings that no longer exist, and what replaces them (named in the error a config with one
gets, instead of a bare "unknown setting")."""


@functools.cache
def _schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _sections() -> dict[str, dict]:
    """The stage sections of the schema (the objects with settings of their own)."""
    return {k: v for k, v in _schema()["properties"].items() if v.get("type") == "object"}


DEFAULTS: dict[str, dict[str, Any]] = {
    section: {key: spec["default"] for key, spec in spec_section["properties"].items()}
    for section, spec_section in _sections().items()
}
"""Every stage's default settings, generated from the schema's defaults."""


def _allowed(spec: dict) -> str:
    """A schema property's allowed values in words: ``a number >= 0 and <= 1``."""
    if "x-allowed" in spec:  # the schema's own words for a pattern
        return spec["x-allowed"]
    if "enum" in spec:
        return "one of " + ", ".join(map(str, spec["enum"]))
    kinds = spec.get("type")
    kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
    if "object" in kinds:
        return "a mapping of settings, e.g. {key: value}"
    if "string" in kinds:
        pattern = spec.get("pattern", "")
        if pattern == "^[A-Za-z0-9_-]+$":
            return "letters, digits, _ and - only ([A-Za-z0-9_-]+)"
        if "minLength" in spec and not pattern:
            return "a text that is not empty"
        return f"a text matching {pattern}" if pattern else "a text"
    if "array" in kinds:
        return f"a list of {spec.get('minItems', 0)} non-empty strings"
    noun = (
        "an even integer"
        if spec.get("multipleOf") == 2
        else ("an integer" if "integer" in kinds else "a number")
    )
    bounds = []
    for key, word in (
        ("minimum", ">="),
        ("exclusiveMinimum", ">"),
        ("maximum", "<="),
        ("exclusiveMaximum", "<"),
    ):
        if key in spec:
            bounds.append(f"{word} {spec[key]:g}")
    text = f"{noun} {' and '.join(bounds)}".strip()
    return text + (" or null" if "null" in kinds else "")


@functools.lru_cache(maxsize=256)
def _validator(schema_text: str):

    return jsonschema.Draft202012Validator(json.loads(schema_text))


MAX_MAGNITUDE = 1e9
"""No number of a config or robot file is larger than this in its unit: a value beyond it (1e308,
a 400-digit integer) is a typo or an attack, and would switch a limit off or exhaust memory."""

_UNITS = (
    ("_mm_s2", "mm/s²"),
    ("_mm_s", "mm/s"),
    ("_Nm", "N·m"),
    ("_mm", "mm"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_deg", "degrees"),
    ("_rad", "rad"),
    ("_N", "N"),
    ("_s", "s"),
)


def unit_of(key: str) -> str:
    """The unit a key's name says (``max_cable_speed_mm_s`` -> ``mm/s``), or ``""``.

    >>> unit_of("max_cable_speed_mm_s"), unit_of("mz_Nm"), unit_of("r2_min")
    ('mm/s', 'N·m', '')
    """
    return next((unit for suffix, unit in _UNITS if str(key).endswith(suffix)), "")


def number_fault(value: Any) -> str | None:
    """Why a number cannot be used although a JSON schema lets it through: ``"not finite"`` (NaN
    and infinities pass every range, as comparisons with NaN are false), ``"too large"`` (beyond
    :data:`MAX_MAGNITUDE`, or an integer too long for a float); None for a usable number and for
    anything that is not a number (booleans included: the schema's type check refuses those).

    >>> number_fault(float("nan")), number_fault(10**400), number_fault(1e308), number_fault(3)
    ('not finite', 'too large', 'too large', None)
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        number = float(value)
    except OverflowError:
        return "too large"
    if not math.isfinite(number):
        return "not finite"
    return None if abs(number) <= MAX_MAGNITUDE else "too large"


def shown_number(value: Any) -> str:
    """A number as a message shows it: a very long integer by its length, not its 400 digits."""
    if isinstance(value, numbers.Integral) and len(str(value)) > 20:
        return f"a {len(str(abs(int(value))))}-digit integer"
    return str(value)


def _non_finite(value: Any, path: str, schema: dict) -> list[str]:
    """What a JSON schema cannot say: NaN and infinities pass every range (comparisons with NaN
    are false), and numbers beyond :data:`MAX_MAGNITUDE` would switch a limit off; both are
    refused here, in mappings and lists alike."""
    if isinstance(value, dict):
        return [
            p
            for k, v in value.items()
            for p in _non_finite(
                v, f"{path}.{k}" if path else str(k), (schema.get("properties") or {}).get(k) or {}
            )
        ]
    if isinstance(value, list):
        items = schema.get("items") if isinstance(schema.get("items"), dict) else {}
        return [p for k, v in enumerate(value) for p in _non_finite(v, f"{path}[{k}]", items)]
    fault = number_fault(value)
    if fault is None:
        return []
    allowed = f"; use {_allowed(schema)}" if schema.get("type") else ""
    if fault == "not finite":
        return [f"{path}: {value} is not a finite number{allowed}"]
    return [f"{path}: {shown_number(value)} is too large (beyond ±{MAX_MAGNITUDE:g}){allowed}"]


def problems(values: Any, schema: dict, where: str = "") -> list[str]:
    """Every violation of ``schema`` by ``values``, one line each naming the key path (prefixed
    with ``where``), the value and what is allowed, sorted; ``[]`` when valid.

    >>> problems({"r2_min": 1.5}, {"properties": {"r2_min": {"type": "number", "maximum": 1}}})
    ['r2_min: 1.5 is not allowed; use a number <= 1']
    """
    found: list[str] = []
    for error in _validator(json.dumps(schema, sort_keys=True)).iter_errors(values):
        parts = [where] if where else []
        path = ".".join(parts + [str(p) for p in error.absolute_path])
        prefix = f"{path}." if path else ""
        if error.validator == "additionalProperties":
            known = sorted(error.schema.get("properties", {}))
            missing = set(error.schema.get("required", [])) - set(error.instance)
            for key in sorted(set(error.instance) - set(known)):
                if f"{prefix}{key}" in RENAMED:
                    found.append(f"{prefix}{key}: no longer a setting; {RENAMED[prefix + key]}")
                    continue
                near = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
                if near:
                    hint = f"did you mean {near[0]}?" + (
                        " (it is required)" if near[0] in missing else ""
                    )
                else:
                    hint = f"known: {', '.join(known)}"
                found.append(f"{prefix}{key}: unknown setting; {hint}")
        elif error.validator == "required":
            key = error.message.split("'")[1] if "'" in error.message else error.message
            extra = set(error.instance) - set(error.schema.get("properties", {}))
            if not difflib.get_close_matches(key, [str(k) for k in extra], n=1, cutoff=0.6):
                found.append(f"{prefix}{key}: missing; it is required")  # a typo says it above
        else:
            shown = repr(error.instance)
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            found.append(
                f"{path or 'config'}: {shown} is not allowed; use {_allowed(error.schema)}"
            )
    found += _non_finite(values, where, schema)
    return sorted(set(found))


def check_param(name: str, value: Any, unit: str = "", **spec: Any) -> Any:
    """Check one value against a schema-style ``spec`` (``type`` default "number", ``minimum``,
    ``exclusiveMinimum``, ``maximum``, ``exclusiveMaximum``, ``enum``); return it, or raise an
    InputError naming it, what is allowed and the value.

    >>> check_param("leg_length_mm", 900.0, "mm", exclusiveMinimum=0)
    900.0
    >>> check_param("leg_length_mm", -1, "mm", exclusiveMinimum=0)
    Traceback (most recent call last):
    ...
    waistmodel.errors.InputError: leg_length_mm must be a number > 0 (mm), got -1
    """
    if "enum" not in spec:
        spec.setdefault("type", "number")
    spec = {k: v for k, v in spec.items() if k not in ("default", "description")}
    if problems({"value": value}, {"properties": {"value": spec}}):
        beyond = f" (beyond ±{MAX_MAGNITUDE:g})" if number_fault(value) == "too large" else ""
        raise InputError(
            f"{name} must be {_allowed(spec)}{f' ({unit})' if unit else ''}, got "
            f"{shown_number(value) if beyond else repr(value)}{beyond}"
        )
    return value


def check_setting(section: str, key: str, value: Any) -> Any:
    """Check one setting against the schema (``model.r2_min`` and so on); return it."""
    return check_param(f"{section}.{key}", value, **_sections()[section]["properties"][key])


def stage_settings(stage: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Return the settings of ``stage``: defaults updated with ``overrides``, checked once
    against the schema (:func:`problems`); raise an InputError naming every problem.

    >>> stage_settings("model", {"r2_min": 0.99})["r2_min"]
    0.99
    """
    if stage not in DEFAULTS:
        raise InputError(f"unknown settings section {stage!r}; use one of {sorted(DEFAULTS)}")
    merged = copy.deepcopy(DEFAULTS[stage])
    if not isinstance(overrides or {}, dict):
        raise InputError(f"{stage} settings must be a mapping of key: value, got {overrides!r}")
    unknown = sorted(set(overrides or {}) - set(merged))
    if unknown:
        raise InputError(
            f"unknown {stage} setting(s) {', '.join(unknown)}; "
            + "; ".join(RENAMED[f"{stage}.{k}"] for k in unknown if f"{stage}.{k}" in RENAMED)
            + ("; " if any(f"{stage}.{k}" in RENAMED for k in unknown) else "")
            + f"known: {', '.join(sorted(merged))}"
        )
    merged.update(overrides or {})
    found = problems(merged, _sections()[stage])
    if found:
        raise InputError(f"{stage} settings out of range: {'; '.join(found)}")
    return merged


def defaults(stage: str, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """``settings`` (already checked by :func:`stage_settings`) with the defaults of any key it
    leaves out, not checked again: for functions that take a stage's settings dict."""
    return {**DEFAULTS[stage], **(settings or {})}


def settings_digest(settings: dict[str, Any]) -> str:
    """A short stable digest of a settings dict, for provenance."""

    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- the workflow's whole config
def yaml_problem(path: str) -> str | None:
    """The syntax error of a YAML (config) file as one line with its line and column, or None
    (also when the file is absent: whoever needs it says so)."""
    import yaml

    try:
        with open(path, encoding="utf-8") as handle:
            loaded = yaml.safe_load(handle)
    except OSError:
        return None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = " ".join(str(exc.problem or exc.context or "syntax error").split())
        return f"{path}: {where}not valid YAML ({what}); fix the file there"
    except yaml.YAMLError as exc:
        return f"{path}: not valid YAML ({' '.join(str(exc).split())})"
    if loaded is not None and not isinstance(loaded, dict):
        return f"{path}: the config must be a YAML mapping of keys (see config/config.yaml)"
    return None


def _sections_of(key: str) -> list[str]:
    """The stage sections that have a setting ``key``."""
    return [name for name, spec in _sections().items() if key in spec.get("properties", {})]


def normalise_config(config: dict[str, Any]) -> dict[str, Any]:
    """Bring the notations a run's config arrives in to the schema's shape; returns ``config``.

    - ``section.key`` at the top level (``model.r2_min: 0.99``, the notation of the messages)
      moves into its section;
    - a setting of a section given at the top level (``r2_min=0.99``) is refused in one line
      naming its section (:class:`InputError`);
    - the text Snakemake's ``--config 'model={r2_min: 0.99}'`` leaves in a section (``'0.99'``)
      becomes the number, null, boolean or list the schema asks for.
    """
    import yaml

    top = _schema()["properties"]
    for name in [k for k in config if isinstance(k, str) and k not in top]:
        section, _, key = name.partition(".")
        if section in _sections() and key and isinstance(config.setdefault(section, {}), dict):
            config[section][key] = config.pop(name)
        elif found := _sections_of(name):
            value = config[name]
            raise InputError(
                f"{name} is in section {' and '.join(found)}: use CONFIG='{found[0]}.{name}="
                f"{value}' (make run), --config '{found[0]}={{{name}: {value}}}' (snakemake) or "
                f"put it under {found[0]}: in a config file"
            )
    for section, spec in top.items():
        values = config.get(section)
        if not isinstance(values, dict):
            continue
        for key, value in values.items():
            allowed = (spec.get("properties", {}).get(key) or {}).get("type")
            allowed = [allowed] if isinstance(allowed, str) else allowed or []
            if isinstance(value, str) and allowed and "string" not in allowed:
                try:
                    parsed = yaml.safe_load(value)
                except yaml.YAMLError:
                    continue
                if parsed is None or isinstance(parsed, bool | int | float):
                    values[key] = parsed
                elif "array" in allowed and isinstance(parsed, list):
                    values[key] = parsed
    return config


def config_problems(config: dict[str, Any]) -> list[str]:
    """Every problem of the workflow's config, one line each naming the key path, the value and
    what is allowed (``model.r2_min: 1.5 is not allowed; use a number >= 0 and <= 1``): the same
    validator as a stage's settings, over the whole schema."""
    return problems(config, _schema())


def config_source(problem: str, sources: list[tuple[str, dict]]) -> str:
    """Which of ``sources`` (``(label, values)`` from the lowest precedence to the highest: the
    workflow's config file, ``--configfile`` files, ``--config``) gave the key a ``problem``
    line names; the first source when none has it (a key that is missing)."""
    path = problem.split(":", 1)[0].split(".")
    for label, values in reversed(sources):
        node: Any = values
        for key in path:
            node = node.get(key, _ABSENT) if isinstance(node, dict) else _ABSENT
        if node is not _ABSENT:
            return label
    return sources[0][0]


_ABSENT = object()
