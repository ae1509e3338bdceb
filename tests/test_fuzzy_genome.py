"""Genome codec of Table 4.3 (fmus/controller_fuzzy/genome.py)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fmus.controller_fuzzy import genome as G
from fmus.controller_fuzzy.thesis_data import APPENDIX_B_GAINS, APPENDIX_B_RULES, APPENDIX_B_TIMING_S

# Table 4.3 bases by 1-based position range.
TABLE_4_3 = [((1, 192), 2), ((193, 204), 10), ((205, 222), 4)]


def base_at(pos: int) -> int:
    for (lo, hi), b in TABLE_4_3:
        if lo <= pos <= hi:
            return b
    raise AssertionError(pos)


def random_valid_string(rng) -> str:
    digits = [str(int(rng.integers(0, base_at(p)))) for p in range(1, 223)]
    for start in (0, 6):  # timing codes 10..63
        t = int(rng.integers(10, 64))
        digits[start:start + 6] = list(format(t, "06b"))
    return "".join(digits)


def test_layout_matches_table_4_3():
    assert sum(f.length for f in G.LAYOUT) == 222
    by = {f.name: (f.start + 1, f.start + f.length, f.base) for f in G.LAYOUT}
    assert by["t_on_s"] == (1, 6, 2)
    assert by["t_off_s"] == (7, 12, 2)
    assert by["p.input_q.mf1_right"] == (13, 18, 2)
    assert by["p.input_q.mf3_left"] == (37, 42, 2)
    assert by["p.input_omega.mf1_right"] == (43, 48, 2)
    assert by["p.output.mf2_centre"] == (73, 78, 2)
    assert by["p.output.half_widths[2]"] == (89, 93, 2)
    assert by["d.input_q.mf1_right"] == (94, 99, 2)
    assert by["d.output.half_widths[2]"] == (170, 174, 2)
    assert by["p.gain_q.exponent_code"] == (175, 177, 2)
    assert by["d.gain_out.exponent_code"] == (190, 192, 2)
    assert by["p.gain_q.mantissa_tenths"] == (193, 194, 10)
    assert by["d.gain_out.mantissa_tenths"] == (203, 204, 10)
    assert by["p.rules[0]"] == (205, 205, 4)
    assert by["d.rules[8]"] == (222, 222, 4)
    for f in G.LAYOUT:
        for p in range(f.start + 1, f.start + f.length + 1):
            assert base_at(p) == f.base, f


def test_round_trip_random_strings():
    rng = np.random.default_rng(0)
    for _ in range(300):
        s = random_valid_string(rng)
        d = G.decode(s)
        assert G.encode(d) == s
        assert G.decode(G.encode(d)) == d
        assert G.from_json(G.to_json(d)) == d


def test_round_trip_extreme_strings():
    lo = "".join("0" for _ in range(222))
    hi = "".join(str(base_at(p) - 1) for p in range(1, 223))
    d_hi = G.decode(hi)
    assert G.encode(d_hi) == hi
    assert d_hi.t_on_s == 63 and d_hi.p.gain_out.mantissa_tenths == 99
    assert d_hi.p.gain_q.exponent == G.NOMINAL_EXPONENTS["p"]["gain_q"] + 4
    d_lo = G.decode(lo)  # timing 0 clipped to 10 s
    assert (d_lo.t_on_s, d_lo.t_off_s) == (10, 10)
    assert G.encode(d_lo) == "001010001010" + lo[12:]
    assert d_lo.p.gain_q.exponent == G.NOMINAL_EXPONENTS["p"]["gain_q"] - 3
    with pytest.raises(ValueError, match="below the minimum 10"):
        G.decode(lo, strict=True)


def test_whitespace_ignored():
    s = G.THESIS_GENOMES[90]
    wrapped = s[:78] + "\n" + s[78:156] + "\n " + s[156:] + "\n"
    assert G.decode(wrapped) == G.decode(s)


@pytest.mark.parametrize("n", [0, 1, 221, 223, 444])
def test_wrong_length(n):
    with pytest.raises(ValueError, match=f"expected 222 digits, got {n}"):
        G.decode("0" * n)


@pytest.mark.parametrize(
    "pos, digit, field, base",
    [
        (1, "2", "t_on_s", 2),
        (20, "5", r"p.input_q.mf2_vertices\[0\]", 2),
        (93, "2", r"p.output.half_widths\[2\]", 2),
        (176, "9", "p.gain_q.exponent_code", 2),
        (193, "a", "p.gain_q.mantissa_tenths", 10),
        (204, "-", "d.gain_out.mantissa_tenths", 10),
        (205, "4", r"p.rules\[0\]", 4),
        (222, "9", r"d.rules\[8\]", 4),
    ],
)
def test_digit_out_of_base(pos, digit, field, base):
    s = list(G.THESIS_GENOMES[90])
    s[pos - 1] = digit
    with pytest.raises(ValueError, match=rf"position {pos} \(field {field}, base {base}.*digit '{digit}'"):
        G.decode("".join(s))


def test_not_a_string():
    with pytest.raises(ValueError, match="must be a str"):
        G.decode(12345)


def test_gen90_appendix_b():
    d = G.decode(G.THESIS_GENOMES[90])
    assert (d.t_on_s, d.t_off_s) == (APPENDIX_B_TIMING_S["t_on_s"], APPENDIX_B_TIMING_S["t_off_s"]) == (26, 45)
    gains = d.gains()
    assert gains == APPENDIX_B_GAINS  # exact: 9.8e-5 is parsed from the decimal digits
    assert gains == {"c_P_q": 0.0, "c_P_omega": 5.3e3, "c_P": 9.8e-5, "c_D_q": 0.0, "c_D_omega": 4.7e6, "c_D": 3.5e-2}
    names = {0: None, 1: "small", 2: "med", 3: "large"}
    for f in ("p", "d"):
        rules = getattr(d, f).rules
        table = tuple(tuple(names[rules[3 * i_w + i_q]] for i_q in range(3)) for i_w in range(3))
        assert table == APPENDIX_B_RULES[f.upper()]


def test_gen90_membership_functions():
    d = G.decode(G.THESIS_GENOMES[90])
    # P FIS input 1: MF1 right 17/63; MF2 codes (32, 23, 29) sorted; MF3 left 59/63
    np.testing.assert_allclose(
        d.p.input_q.triangles(),
        [[-17 / 63, 0, 17 / 63], [23 / 63, 29 / 63, 32 / 63], [59 / 63, 1, 2 - 59 / 63]],
    )
    assert d.p.input_q.mf2_vertices == (32, 23, 29)  # kept in string order
    np.testing.assert_allclose(
        d.p.output.triangles(),
        [[-27 / 63, 0, 27 / 63], [5 / 63 - 18 / 63, 5 / 63, 23 / 63], [1 - 28 / 63, 1, 1 + 28 / 63]],
    )
    np.testing.assert_allclose(d.d.output.triangles()[1], [6 / 63 - 9 / 63, 6 / 63, 15 / 63])


@pytest.mark.parametrize("gen", sorted(G.THESIS_GENOMES))
def test_all_thesis_genomes_decode(gen):
    s = G.THESIS_GENOMES[gen]
    assert len(s) == 222
    d = G.decode(s, strict=True)
    assert G.encode(d) == s
    assert 10 <= d.t_on_s <= 63 and 10 <= d.t_off_s <= 63
    text = G.describe(d)
    assert "t_on" in text and "P FIS" in text and "D FIS" in text
    for f in ("p", "d"):
        fis = getattr(d, f).fis()
        y = fis.evaluate(np.linspace(0, 1, 11), np.linspace(0, 1, 11))
        assert np.all((y >= -1e-12) & (y <= 1 + 1e-12))


def test_thesis_genomes_published_values():
    assert sorted(G.THESIS_GENOMES) == [1, 18, 36, 54, 72, 90]
    # gen 72 and gen 90 differ only in t_off and the c_P,omega mantissa
    d72, d90 = G.decode(G.THESIS_GENOMES[72]), G.decode(G.THESIS_GENOMES[90])
    assert d72.t_off_s == 33 and d90.t_off_s == 45
    assert d72.gains()["c_P_omega"] == 7.3e3


def test_describe_gen90():
    text = G.describe(G.decode(G.THESIS_GENOMES[90]))
    assert "t_on = 26 s" in text and "t_off = 45 s" in text
    assert "5.3e+3" in text and "9.8e-5" in text and "4.7e+6" in text and "3.5e-2" in text


def test_json_forms():
    d = G.decode(G.THESIS_GENOMES[90])
    text = G.to_json(d, indent=2)
    obj = json.loads(text)
    assert obj["format"] == G.FORMAT_TAG and obj["t_on_s"] == 26
    assert obj["p"]["gain_omega"] == {"mantissa_tenths": 53, "exponent": 3}
    assert G.from_json(text) == d
    assert G.from_json(json.dumps({"genome": G.THESIS_GENOMES[90]})) == d
    assert G.from_json(json.dumps(G.THESIS_GENOMES[90])) == d


@pytest.mark.parametrize(
    "mutate, msg",
    [
        (lambda o: o.update(t_on_s=9), "t_on_s=9"),
        (lambda o: o.update(t_off_s=64), "t_off_s=64"),
        (lambda o: o["p"]["output"].update(half_widths=[1, 32, 1]), r"half_widths\[1\]=32"),
        (lambda o: o["d"]["input_q"].update(mf1_right=64), "mf1_right=64"),
        (lambda o: o["p"]["gain_out"].update(exponent=0), r"p.gain_out.exponent=0"),
        (lambda o: o["d"]["gain_q"].update(mantissa_tenths=100), "mantissa_tenths=100"),
        (lambda o: o["d"].update(rules=[0] * 8), "rules"),
        (lambda o: o["d"].update(rules=[0] * 8 + [4]), r"rules\[8\]=4"),
        (lambda o: o["p"].pop("gain_q"), "missing or malformed"),
        (lambda o: o.update(format="v0"), "format"),
        (lambda o: o.update(t_on_s=20.0), "must be an integer"),
    ],
)
def test_json_bad(mutate, msg):
    obj = json.loads(G.to_json(G.decode(G.THESIS_GENOMES[90])))
    mutate(obj)
    with pytest.raises(ValueError, match=msg):
        G.from_json(json.dumps(obj))


def test_from_json_not_json():
    with pytest.raises(ValueError, match="JSON"):
        G.from_json("{not json")
