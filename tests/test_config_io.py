"""The value gate (from_mapping), the hardened YAML loader and where configs/ and agents/ are found."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from smc_gym import config_io
from smc_gym.config_io import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    ConfigError,
    bounded,
    from_mapping,
    load_yaml,
)

from conftest import ROOT


@dataclass(frozen=True)
class Inner:
    x: float = 1.0


@dataclass(frozen=True)
class Cfg:
    dt: float = field(default=1e-3, metadata=bounded(0, 0.1, "s", lo_open=True))
    n: int = 1
    steps: int = field(default=1, metadata=bounded(1, 100))
    flag: bool = False
    name: str = "a"
    pair: tuple[float, float] = (0.0, 0.0)
    q0: tuple[float, float] = field(default=(0.0, 0.0), metadata=bounded(-10, 10, "rad"))
    many: tuple[float, ...] = ()
    t_off: float = field(default=math.inf, metadata={"allow_inf": True})
    weight: float = field(default=1.0, metadata=bounded(0, None, "1/rad^2", allow_inf=True))
    opt: float | None = None
    arm: str | tuple[float, ...] = "heavy"
    inner: Inner = field(default_factory=Inner)


ACCEPTED = [
    ({}, {"dt": 1e-3}),
    ({"dt": 0.1}, {"dt": 0.1}),  # the closed upper end
    ({"dt": 0.05}, {"dt": 0.05}),
    ({"weight": 3}, {"weight": 3.0}),  # an int is a number
    ({"n": -(2**63 - 1)}, {"n": -(2**63 - 1)}),
    ({"steps": 1}, {"steps": 1}),
    ({"pair": [1, 2.5]}, {"pair": (1.0, 2.5)}),
    ({"q0": [-10, 10]}, {"q0": (-10.0, 10.0)}),
    ({"many": [1, 2, 3]}, {"many": (1.0, 2.0, 3.0)}),
    ({"t_off": math.inf}, {"t_off": math.inf}),  # opted in
    ({"weight": math.inf}, {"weight": math.inf}),  # opted in through bounded()
    ({"opt": None}, {"opt": None}),
    ({"opt": 2}, {"opt": 2.0}),
    ({"arm": "light"}, {"arm": "light"}),
    ({"arm": [1, 2, 3, 4, 5]}, {"arm": (1.0, 2.0, 3.0, 4.0, 5.0)}),
    ({"inner": {"x": 3}}, {"inner": Inner(3.0)}),
]

REFUSED = [
    ({"dt": math.inf}, r"^dt: expected a finite number, got inf$"),
    ({"dt": -math.inf}, r"^dt: expected a finite number, got -inf$"),
    ({"dt": math.nan}, r"^dt: expected a finite number, got nan$"),
    ({"t_off": math.nan}, r"^t_off: expected a finite number, got nan$"),  # allow_inf never lets NaN in
    ({"dt": 10**400}, r"^dt: an integer of 1329 bits is too large; allowed: \|value\| < 2\*\*63$"),
    ({"dt": 10**5000}, r"^dt: an integer of 16610 bits is too large"),  # beyond int -> str's digit limit
    ({"dt": 0.0}, r"^dt: 0\.0 is out of range; allowed: 0 < dt <= 0\.1 \[s\]$"),
    ({"dt": 5e-324 * 0}, r"^dt: 0\.0 is out of range"),
    ({"dt": 0.2}, r"^dt: 0\.2 is out of range; allowed: 0 < dt <= 0\.1 \[s\]$"),
    ({"dt": "fast"}, r"^dt: expected a number, got 'fast'$"),
    ({"dt": True}, r"^dt: expected a number, got True$"),
    ({"n": 2**63}, r"^n: an integer of 64 bits is too large; allowed: \|value\| < 2\*\*63$"),
    ({"n": -(2**63)}, r"^n: an integer of 64 bits is too large"),
    ({"n": 1.5}, r"^n: expected an integer, got 1\.5$"),
    ({"steps": 0}, r"^steps: 0 is out of range; allowed: 1 <= steps <= 100$"),
    ({"flag": 1}, r"^flag: expected true or false, got 1$"),
    ({"name": 3}, r"^name: expected a string, got 3$"),
    ({"pair": [1.0]}, r"^pair: expected a list of 2 values, got \[1\.0\]$"),
    ({"pair": 1.0}, r"^pair: expected a list, got 1\.0$"),
    ({"pair": [1.0, math.inf]}, r"^pair\[1\]: expected a finite number, got inf$"),
    ({"q0": [0.0, 1e308]}, r"^q0: 1e\+308 in \[0\.0, 1e\+308\] is out of range; allowed: -10 <= q0 <= 10 \[rad\]$"),
    ({"many": [1.0, -math.inf]}, r"^many\[1\]: expected a finite number, got -inf$"),
    ({"weight": -1.0}, r"^weight: -1\.0 is out of range; allowed: weight >= 0 \[1/rad\^2\]$"),
    ({"opt": math.inf}, r"^opt: expected a finite number, got inf$"),
    ({"arm": [1.0, math.nan]}, r"^arm\[1\]: expected a finite number, got nan$"),
    ({"inner": {"x": math.inf}}, r"^inner\.x: expected a finite number, got inf$"),
    ({"inner": {"y": 1}}, r"^inner\.y: unknown key; allowed: x$"),
    ({"inner": 3}, r"^inner: expected a mapping, got 3$"),
    ({"nope": 1}, r"^nope: unknown key; allowed: dt, n, steps, "),
    ({1: 1}, r"^1: unknown key; allowed: "),
]


@pytest.mark.parametrize(("data", "expected"), ACCEPTED)
def test_from_mapping_accepts(data, expected):
    cfg = from_mapping(Cfg, data)
    for key, value in expected.items():
        assert getattr(cfg, key) == value


@pytest.mark.parametrize(("data", "message"), REFUSED)
def test_from_mapping_refuses_with_one_line(data, message):
    with pytest.raises(ConfigError, match=message) as info:
        from_mapping(Cfg, data)
    assert "\n" not in str(info.value)


def test_nested_where_prefixes_the_field():
    with pytest.raises(ConfigError, match=r"^scenario 'x'\.dt: 0\.5 is out of range; allowed: 0 < dt <= 0\.1 \[s\]$"):
        from_mapping(Cfg, {"dt": 0.5}, "scenario 'x'")


def test_check_type_stays_simple():
    """Each annotation kind has its own small checker (McCabe <= 15 is ruff's gate; this pins the dispatch)."""
    assert config_io._kind(float) is config_io._check_float
    assert config_io._kind(tuple[float, ...]) is config_io._check_tuple
    assert config_io._kind(float | None) is config_io._check_union
    assert config_io._kind(Inner) is config_io._check_dataclass
    assert config_io._kind(dict) is None  # passed through unchecked


# ------------------------------------------------------------------------------------------------
# The YAML loader

BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True))
DEEP_OK = "a: " + "[" * (MAX_YAML_DEPTH - 2) + "]" * (MAX_YAML_DEPTH - 2) + "\n"
DEEP_LIMIT = "a: " + "[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH + "\n"

LOADER_REFUSES = [
    (b"name: \xff\xfe\n", r": not valid UTF-8 \(byte 0xff at offset 6\)$"),
    (b"#" * (MAX_YAML_BYTES + 1), rf": larger than {MAX_YAML_BYTES} bytes"),
    (("[" * 100_000).encode(), r": malformed YAML: nested"),  # the parser recurses: RecursionError or depth
    (DEEP_LIMIT.encode(), rf": malformed YAML: nested deeper than {MAX_YAML_DEPTH} levels$"),
    (BOMB.encode(), rf": malformed YAML: more than {MAX_YAML_NODES} nodes with aliases expanded$"),
    (b"a: 1\nb: 2\na: 3\n", r": line 3, column 1: malformed YAML: duplicate key 'a' \(first at line 1\)$"),
    (b"n: {x: 1, x: 2}\n", r": line 1, column 11: malformed YAML: duplicate key 'x' \(first at line 1\)$"),
    (b"a: [1,\n", r": line 2, column 1: malformed YAML: "),
    (b"- 1\n- 2\n", r": expected a mapping at the top level, got list$"),
    (b"a: !!python/object:os.system x\n", r": line 1, column 4: malformed YAML: "),
]


@pytest.mark.parametrize(("content", "message"), LOADER_REFUSES,
                         ids=["utf8", "size", "recursion", "depth", "alias-bomb", "duplicate", "duplicate-nested",
                              "malformed", "not-a-mapping", "python-tag"])
def test_load_yaml_refuses_with_one_line(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=message) as info:
        load_yaml(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


LOADER_ACCEPTS = [
    (b"", {}),
    (b"\xef\xbb\xbfa: 1\n", {"a": 1}),  # a UTF-8 byte-order mark
    ("name: caf\u00e9\n".encode(), {"name": "caf\u00e9"}),
    (b"base: &b {x: 1, y: 2}\nderived:\n  <<: *b\n  y: 3\n", {"base": {"x": 1, "y": 2}, "derived": {"x": 1, "y": 3}}),
    (b"a: &a [1, 2]\nb: *a\nc: *a\n", {"a": [1, 2], "b": [1, 2], "c": [1, 2]}),
    (b"a: .inf\n", {"a": math.inf}),  # the loader reads it; the value gate decides
    (DEEP_OK.encode(), None),
]


@pytest.mark.parametrize(("content", "expected"), LOADER_ACCEPTS)
def test_load_yaml_accepts(tmp_path, content, expected):
    path = tmp_path / "ok.yaml"
    path.write_bytes(content)
    data = load_yaml(path)
    if expected is not None:
        assert data == expected
    else:
        assert isinstance(data["a"], list)


def test_load_yaml_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.yaml: cannot read \(No such file or directory\)$"):
        load_yaml(tmp_path / "nope.yaml")


def test_every_shipped_config_loads():
    paths = sorted(config_io.CONFIG_DIR.glob("*/*.yaml"))
    assert len(paths) >= 10
    for path in paths:
        assert isinstance(load_yaml(path), dict)


# ------------------------------------------------------------------------------------------------
# Where configs/ and agents/ are found


def test_data_dirs_in_a_checkout_are_the_top_level_folders():
    assert config_io._data_dir("SMC_GYM_TEST_UNSET_DIR", "configs", "_configs") == ROOT / "configs"
    assert config_io._data_dir("SMC_GYM_TEST_UNSET_DIR", "agents", "_agents") == ROOT / "agents"


def test_data_dir_env_var_wins(monkeypatch, tmp_path):
    monkeypatch.setenv("SMC_GYM_TEST_DIR", str(tmp_path))
    assert config_io._data_dir("SMC_GYM_TEST_DIR", "configs", "_configs") == tmp_path


def test_data_dir_outside_a_checkout_is_the_package_data(monkeypatch, tmp_path):
    monkeypatch.setattr(config_io, "_CHECKOUT", tmp_path)  # no pyproject.toml, no configs/ there
    got = config_io._data_dir("SMC_GYM_TEST_UNSET_DIR", "configs", "_configs")
    assert got == Path(config_io.__file__).resolve().parent / "_configs"
