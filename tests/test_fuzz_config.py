"""Property: a mission config is either taken with the meaning of every value, or refused in one
line that names the key; never a traceback, never a wrong meaning.

Documents are generated as TOML text: known keys (and some unknown ones) with values of every
TOML type (booleans, integers, floats with nan/inf and huge values, strings that look like
numbers or booleans, arrays, tables), plus files that are not text at all. `UAVGCS_FUZZ_CASES`
sets the number of cases (see tests/fuzzing.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
from fuzzing import CASES, FUZZ, OUTCOMES, no_hang
from hypothesis import given
from hypothesis import strategies as st

from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError

FIELDS = {f.name: f.type for f in dataclasses.fields(EngineConfig)}


def _toml(value: object) -> str:
    """A TOML literal for a generated value (floats keep nan and inf, which TOML spells so)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value) if "." in repr(value) or "e" in repr(value) else f"{value!r}.0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string for these characters
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


HUGE_FLOATS = st.sampled_from([1e308, -1e308, 1e9, -1e9, 5e-324, 1e-300, 2.0**63, -0.0])
SCALARS = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | HUGE_FLOATS
    | st.sampled_from(["no", "yes", "true", "false", "", "1", "nan", "inf", "abc", "15.0"])
    | st.text(max_size=12)
)
VALUES = (
    SCALARS
    | st.lists(SCALARS, max_size=3)
    | st.dictionaries(st.sampled_from(["a", "b"]), SCALARS, max_size=2)
)
KEYS = st.sampled_from(sorted(FIELDS)) | st.sampled_from(["speed", "altitude_m", "Seed"])


def _plausible(key: str) -> st.SearchStrategy:
    """A value of the key's own type, most of them in range: so that many documents load."""
    kind = FIELDS.get(key, "float")
    if kind == "bool":
        return st.booleans()
    if kind == "int":
        return st.integers(-2, 2**33)
    if kind == "str":
        return st.sampled_from(["aco", "exact", "greedy", "ant"])
    return st.floats(0.0, 50.0) | st.integers(0, 50)


@st.composite
def documents(draw: st.DrawFn) -> str | bytes:
    kind = draw(st.sampled_from(("table", "table", "table", "top level", "bytes")))
    if kind == "bytes":
        return draw(st.binary(max_size=64))
    keys = draw(st.lists(KEYS, min_size=1, max_size=4, unique=True))
    settings = {k: draw(_plausible(k) | VALUES) for k in keys}
    body = "\n".join(f"{k} = {_toml(v)}" for k, v in settings.items()) + "\n"
    return f"[mission]\n{body}" if kind == "table" else body


def _means_what_it_says(config: EngineConfig) -> None:
    for name, kind in FIELDS.items():
        value = getattr(config, name)
        if kind == "bool":
            assert isinstance(value, bool), name
        elif kind == "int":
            assert type(value) is int, name
        elif kind == "float":
            assert type(value) in (int, float), name
            assert math.isfinite(value), name


@pytest.mark.timeout(max(120, CASES // 5))
def test_configs_are_taken_as_meant_or_refused_in_one_line(tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("fuzz-config") / "mission.toml"

    @FUZZ
    @given(documents())
    def load(doc: str | bytes) -> None:
        path.write_bytes(doc if isinstance(doc, bytes) else doc.encode())
        try:
            with no_hang(10.0):
                config = EngineConfig.from_toml(path)
        except ConfigError as exc:
            message = str(exc)
            assert "\n" not in message
            assert str(path) in message
            OUTCOMES["config: refused in one line"] += 1
        else:
            _means_what_it_says(config)
            OUTCOMES["config: taken"] += 1

    load()
    print(f"\nconfig fuzz cases: {dict(sorted(o for o in OUTCOMES.items() if 'config' in o[0]))}")


@pytest.mark.parametrize(
    ("line", "key"),
    [
        ('use_velocity = "no"', "use_velocity"),
        ('land_at_home = "false"', "land_at_home"),
        ("auto_start = 1", "auto_start"),
        ("altitude = nan", "altitude"),
        ("altitude = inf", "altitude"),
        ("altitude = 1e9", "altitude"),
        ("replan_drift = -1.0", "replan_drift"),
        ("commit_s = nan", "commit_s"),
        ("hysteresis_ratio = -0.5", "hysteresis_ratio"),
        ("hysteresis_s = nan", "hysteresis_s"),
        ("lost_confidence = 2", "lost_confidence"),
        ('seed = "abc"', "seed"),
        ("seed = 1.5", "seed"),
        ("seed = -1", "seed"),
        ("drone_speed = 1e308", "drone_speed"),
        ('drone_speed = "15"', "drone_speed"),
        ("planner_time_limit = 0", "planner_time_limit"),
    ],
)
def test_a_value_with_the_wrong_type_or_range_names_its_key(
    line: str, key: str, tmp_path: Path
) -> None:
    path = tmp_path / "m.toml"
    path.write_text(f"[mission]\n{line}\n")
    with pytest.raises(ConfigError, match=rf"^mission config .*m\.toml: {key} must be "):
        EngineConfig.from_toml(path)


def test_a_binary_config_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_bytes(b"\x00\xff\xfe\x89PNG")
    with pytest.raises(ConfigError, match="is not text"):
        EngineConfig.from_toml(path)


def test_integers_are_numbers_and_good_values_are_kept(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text("[mission]\ndrone_speed = 12\nuse_velocity = false\nseed = 7\n")
    config = EngineConfig.from_toml(path)
    assert (config.drone_speed, config.use_velocity, config.seed) == (12, False, 7)
