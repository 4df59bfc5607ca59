"""``demcal doe`` CLI: analyze JSON shape, design CSVs, bad-input exits."""

import io
import json

import numpy as np
import pandas as pd
import pytest

from demcal.cli.main import main
from demcal.doe import box_behnken


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture
def bbd_csv(tmp_path):
    D = box_behnken(3, 3)
    rng = np.random.default_rng(0)
    y = 30 + D @ [1.0, -0.5, 0.2] + 0.8 * D[:, 0] * D[:, 1] - D[:, 2] ** 2 + rng.normal(0, .1, 15)
    df = pd.DataFrame(D, columns=["A", "B", "C"])
    df["angle"] = y
    p = tmp_path / "runs.csv"
    df.to_csv(p, index=False)
    return p, D, y


def test_analyze_quadratic_json(capsys, bbd_csv):
    p, D, y = bbd_csv
    rc, out, _ = run(capsys, "doe", "analyze", p, "--factors", "A,B,C", "--response", "angle",
                     "--model", "quadratic", "--json")
    assert rc == 0
    d = json.loads(out)
    for k in ("terms", "r2", "adj_r2", "pred_r2", "F", "p", "df_resid", "ms_resid"):
        assert k in d
    names = [t["term"] for t in d["terms"]]
    assert {"A", "B", "C", "A:B", "A:C", "B:C", "A^2", "B^2", "C^2"} <= set(names)
    for t in d["terms"]:
        assert {"term", "coef", "std_err", "t", "p", "sum_sq", "df", "F"} <= set(t)
    M = np.column_stack([np.ones(15), D, D[:, 0] * D[:, 1], D[:, 0] * D[:, 2], D[:, 1] * D[:, 2],
                         D**2])
    b, *_ = np.linalg.lstsq(M, y, rcond=None)
    coef = {t["term"]: t["coef"] for t in d["terms"]}
    assert np.isclose(coef["A:B"], b[4]) and np.isclose(coef["C^2"], b[9])
    assert d["df_resid"] == 5


def test_analyze_linear_json(capsys, bbd_csv):
    p, _, _ = bbd_csv
    rc, out, _ = run(capsys, "doe", "analyze", p, "--factors", "A,B", "--response", "angle",
                     "--model", "linear", "--json")
    assert rc == 0 and [t["term"] for t in json.loads(out)["terms"]][1:] == ["A", "B"]


def test_bad_inputs_exit_nonzero_and_print_nothing(capsys, bbd_csv, tmp_path):
    p, D, y = bbd_csv
    base = ["doe", "analyze", p, "--response", "angle", "--model", "quadratic", "--json"]
    rc, out, err = run(capsys, *base, "--factors", "A,B,Z")
    assert rc != 0 and out == "" and "Z" in err
    df = pd.read_csv(p)
    df["angle"] = df["angle"].astype(object)
    df.loc[4, "angle"] = "n/a"
    bad = tmp_path / "bad.csv"
    df.to_csv(bad, index=False)
    rc, out, err = run(capsys, "doe", "analyze", bad, "--factors", "A,B,C", "--response",
                       "angle", "--json")
    assert rc != 0 and out == "" and "non-numeric" in err and "row 5" in err
    small = tmp_path / "small.csv"
    pd.read_csv(p).head(8).to_csv(small, index=False)
    rc, out, err = run(capsys, "doe", "analyze", small, "--factors", "A,B,C", "--response",
                       "angle", "--model", "quadratic", "--json")
    assert rc != 0 and out == "" and "more runs than terms" in err
    one = tmp_path / "one.csv"
    d1 = pd.read_csv(p)
    d1["C"] = 0.0
    d1.to_csv(one, index=False)
    rc, out, err = run(capsys, "doe", "analyze", one, "--factors", "A,B,C", "--response",
                       "angle", "--model", "linear", "--json")
    assert rc != 0 and out == "" and "C: factor has a single level" in err


def test_design_csvs(capsys):
    rc, out, _ = run(capsys, "doe", "pb", "--runs", "12", "--factors", "6")
    X = pd.read_csv(io.StringIO(out)).drop(columns="run").to_numpy()
    assert rc == 0 and X.shape == (12, 6)
    np.testing.assert_array_equal(X.T @ X, 12 * np.eye(6))
    rc, out, _ = run(capsys, "doe", "bbd", "--factors", "A,B,C", "--center", "3", "--low",
                     "0.470,0.492,0.111", "--high", "0.474,0.496,0.115")
    df = pd.read_csv(io.StringIO(out))
    assert rc == 0 and len(df) == 15 and sorted(df["A"].unique()) == [0.47, 0.472, 0.474]
    rc, out, _ = run(capsys, "doe", "path", "--coefs", "2,1", "--center", "0.5,0.1",
                     "--half-range", "0.1,0.05", "--steps", "3")
    df = pd.read_csv(io.StringIO(out))
    assert rc == 0 and np.allclose(df["x2"], [0.1, 0.125, 0.15])


def test_analyze_code_option_gives_coded_coefficients(capsys, bbd_csv, tmp_path):
    p, D, y = bbd_csv
    df = pd.read_csv(p)
    df["A"] = 0.472 + 0.002 * df["A"]  # natural units
    nat = tmp_path / "nat.csv"
    df.to_csv(nat, index=False)
    rc, out, _ = run(capsys, "doe", "analyze", nat, "--factors", "A,B,C", "--response",
                     "angle", "--model", "linear", "--code", "--json")
    coded = {t["term"]: t["coef"] for t in json.loads(out)["terms"]}
    rc2, out2, _ = run(capsys, "doe", "analyze", p, "--factors", "A,B,C", "--response",
                       "angle", "--model", "linear", "--json")
    ref = {t["term"]: t["coef"] for t in json.loads(out2)["terms"]}
    assert rc == rc2 == 0 and np.isclose(coded["A"], ref["A"])


def test_screen_json(capsys, tmp_path):
    from demcal.doe import plackett_burman

    X = plackett_burman(12)[:, :4]
    y = 10 + 2 * X[:, 0] + np.linspace(0, 0.1, 12)
    df = pd.DataFrame(X, columns=list("ABCD"))
    df["y"] = y
    f = tmp_path / "pb.csv"
    df.to_csv(f, index=False)
    rc, out, _ = run(capsys, "doe", "screen", f, "--factors", "A,B,C,D", "--response", "y",
                     "--json")
    d = json.loads(out)
    eff = y[X[:, 0] > 0].mean() - y[X[:, 0] < 0].mean()
    assert rc == 0 and np.isclose(d["factors"][0]["effect"], eff) and d["significant"][0] == "A"


def test_select_json(capsys):
    rc, out, _ = run(capsys, "doe", "select", "--responses", "25,27.9,29.5", "--target",
                     "28.3", "--json")
    d = json.loads(out)
    assert rc == 0 and d["nearest"] == 1 and d["stop"] == 1 and not d["go_on"]
