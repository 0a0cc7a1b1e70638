"""Parameter schema, shipped sets, overrides and validation (MODEL.md section 7)."""

import math

import pytest

from casadi_tyre import SCHEMA, ParameterError, available_sets, load_parameters
from casadi_tyre.parameters import parse_assignment

MODEL_MD_SECTION_7 = {
    "R": 0.30, "b": 0.152, "d": 3.1e-3, "E": 10.4e9, "rho": 8100, "P": 2.2e5, "k_r": 1.712e6,
    "k_theta": 0.625e6, "beta": 1.0e-4, "R_w": 0.19, "l_string": 0.123, "l_tread": 0.010,
    "k_tread_r": 4.2e8, "c_tread_r": 1.05e6, "k_tread_t": 1.4e8, "c_tread_t": 3.5e5, "mu": 1.0, "alpha": 1.0,
    "I_wheel": 0.3,
    "n_nodes": 400,
}


def test_default_set_holds_model_md_values(params):
    assert "tsotras2009" in available_sets()
    assert set(SCHEMA) == set(MODEL_MD_SECTION_7)
    assert params.to_dict() == pytest.approx(MODEL_MD_SECTION_7, rel=0, abs=0)
    assert isinstance(params.n_nodes, int)


def test_derived_ring_quantities(params):
    assert params.D == pytest.approx(10.4e9 * 0.152 * 3.1e-3**3 / 12)
    assert params.K == pytest.approx(10.4e9 * 0.152 * 3.1e-3)
    assert params.N == pytest.approx(2.2e5 * 0.152 * 0.30)
    assert params.m == pytest.approx(3.817, rel=1e-3)  # MODEL.md: m ~ 3.8 kg/m
    assert params.ds == pytest.approx(2 * math.pi * 0.30 / 400)
    assert params.n_max == 100


def test_flat_file_and_grouped_file_are_equivalent(tmp_path, params):
    flat = tmp_path / "flat.toml"
    flat.write_text("\n".join(f"{k} = {v!r}" for k, v in params.to_dict().items()))
    assert load_parameters(flat) == params
    grouped = tmp_path / "grouped.toml"
    items = list(params.to_dict().items())
    grouped.write_text("[a]\n" + "\n".join(f"{k} = {v!r}" for k, v in items[:9])
                       + "\n[b.c]\n" + "\n".join(f"{k} = {v!r}" for k, v in items[9:]))
    assert load_parameters(str(grouped)) == params


def test_overrides_python(params):
    p = params.with_overrides(k_r=1.5e6)
    assert p.k_r == 1.5e6 and params.k_r == 1.712e6
    assert load_parameters(overrides={"k_r": 1.5e6}) == p


@pytest.mark.parametrize(
    "override, fragment",
    [
        ({"k_r": -1.0}, "'k_r' = -1 is out of range; valid range is [0, 1e+11]"),
        ({"rho": 0.0}, "'rho' = 0 is out of range; valid range is (0, 100000]"),
        ({"n_nodes": 4}, "'n_nodes' = 4 is out of range; valid range is [8, 4096]"),
        ({"n_nodes": 400.5}, "'n_nodes' must be an integer"),
        ({"l_string": 0.10}, "'l_string' = 0.1 m is not longer than the rim-to-belt gap"),
        ({"R_w": 0.35}, "'R_w' = 0.35 m must be smaller than the belt radius"),
        ({"E": math.nan}, "'E' = nan is out of range"),
        ({"mu": "dry"}, "'mu' must be a number"),
        ({"k_rr": 1.0}, "unknown parameter 'k_rr' (did you mean 'k_r'?); valid names are: R, b,"),
    ],
)
def test_bad_values_name_parameter_and_range(params, override, fragment):
    with pytest.raises(ParameterError) as err:
        params.with_overrides(override)
    assert fragment in str(err.value)


def test_bad_files(tmp_path, params):
    with pytest.raises(ParameterError, match="unknown parameter set 'nonexistent'"):
        load_parameters("nonexistent")
    bad = tmp_path / "bad.toml"
    bad.write_text("R = = 1")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_parameters(bad)
    partial = tmp_path / "partial.toml"
    partial.write_text("R = 0.3\n")
    with pytest.raises(ParameterError, match="lacks: b, d, E"):
        load_parameters(partial)
    typo = tmp_path / "typo.toml"
    typo.write_text("\n".join(f"{k} = {v!r}" for k, v in params.to_dict().items()) + "\nkr = 1.0\n")
    with pytest.raises(ParameterError, match="unknown parameter 'kr'"):
        load_parameters(typo)
    twice = tmp_path / "twice.toml"
    twice.write_text("\n".join(f"{k} = {v!r}" for k, v in params.to_dict().items()) + "\n[x]\nR = 0.3\n")
    with pytest.raises(ParameterError, match="'R' is given twice"):
        load_parameters(twice)


def test_parse_assignment():
    assert parse_assignment("k_r=1.5e6") == ("k_r", 1.5e6)
    for text, fragment in [("k_r", "NAME=VALUE"), ("k_r=abc", "not a number"), ("x=1", "unknown parameter 'x'")]:
        with pytest.raises(ParameterError, match=fragment):
            parse_assignment(text)


# --- base = inheritance --------------------------------------------------------------------------
def test_base_chain_relative_to_the_file(tmp_path, params, monkeypatch):
    sub = tmp_path / "sets"
    sub.mkdir()
    (sub / "soft.toml").write_text('base = "tsotras2009"\n[sidewall]\nk_r = 1.5e6\nk_theta = 5e5\n')
    (tmp_path / "mine.toml").write_text('base = "sets/soft.toml"  # relative to this file\nmu = 0.8\nk_theta = 4e5\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the base is found relative to the file, not to the working directory
    p = load_parameters(tmp_path / "mine.toml")
    assert p == params.with_overrides(k_r=1.5e6, k_theta=4e5, mu=0.8)  # the nearest file wins
    assert p.source == f"{tmp_path / 'mine.toml'} (base {sub / 'soft.toml'} (base tsotras2009))"
    assert load_parameters(sub / "soft.toml").source == f"{sub / 'soft.toml'} (base tsotras2009)"


def test_base_absolute_path_and_overrides(tmp_path, params):
    first = tmp_path / "a" / "first.toml"
    first.parent.mkdir()
    first.write_text("\n".join(f"{k} = {v!r}" for k, v in params.with_overrides(P=2.5e5).items()))
    second = tmp_path / "b.toml"
    second.write_text(f'base = "{first}"\n[tread]\nmu = 0.5\n')
    p = load_parameters(second, {"n_nodes": 200})
    assert p == params.with_overrides(P=2.5e5, mu=0.5, n_nodes=200)
    assert p.source.startswith(f"{second} (base {first})")


def test_base_errors(tmp_path):
    (tmp_path / "x.toml").write_text('base = "y.toml"\nmu = 0.5\n')
    (tmp_path / "y.toml").write_text('base = "x.toml"\n')
    with pytest.raises(ParameterError, match="inherit in a cycle") as err:
        load_parameters(tmp_path / "x.toml")
    assert f"{tmp_path / 'x.toml'} -> {tmp_path / 'y.toml'} -> {tmp_path / 'x.toml'}" in str(err.value)
    (tmp_path / "self.toml").write_text('base = "self.toml"\n')
    with pytest.raises(ParameterError, match="inherit in a cycle"):
        load_parameters(tmp_path / "self.toml")
    cases = {
        'base = "tsotras2090"\n': "unknown parameter set 'tsotras2090', named as base in .*did you mean 'tsotras2009'",
        'base = "tsotras2009"\nkr = 1.0\n': "unknown parameter 'kr' \\(did you mean 'k_r'\\?\\)",
        'base = "tsotras2009"\nk_r = -1.0\n': "'k_r' = -1 is out of range",
        'base = 3\n': "base in .* must be a set name or a file path in quotes",
        'base = "missing.toml"\n': "cannot read parameter file .*missing.toml.* \\(base of ",
        '[belt]\nbase = "tsotras2009"\n': "unknown parameter 'base'",  # only at the top
        'R = 0.3\n': 'lacks: b, d, E, .* or start from a set with base = "tsotras2009"',
    }
    for text, pattern in cases.items():
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ParameterError, match=pattern):
            load_parameters(bad)


# --- the set as a TOML file to edit --------------------------------------------------------------
def test_to_toml_round_trip(tmp_path, params):
    awkward = params.with_overrides(R=0.1 + 0.2, k_r=1.712e6 + 1e-7, beta=1e-7 / 3, E=2.0**40, P=0.0, n_nodes=401)
    for p in (params, awkward):
        path = tmp_path / "set.toml"
        path.write_text(p.to_toml())
        back = load_parameters(path)
        assert back == p and all(type(back[k]) is type(p[k]) for k in p)  # exact, ints stay ints
    lines = [line for line in params.to_toml().splitlines() if line and not line.startswith("#")]
    assert [line.split()[0] for line in lines] == list(SCHEMA)  # one line per parameter, schema order
    k_r = next(line for line in lines if line.startswith("k_r "))
    assert k_r.startswith("k_r = 1.712e6 ") and "# N/m^2, valid [0, 1e+11]: radial sidewall" in k_r
