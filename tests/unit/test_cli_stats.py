"""CLI: JSON shapes and bad-input exits, in process via demcal.cli.main.main."""

import json
import math

import numpy as np
from scipy import stats

from demcal.cli.main import main


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_ttest_json_shape_and_values(capsys):
    rc, out, _ = run(capsys, "stats", "ttest", "--sample", "1.0,2.0,3.0", "--ref-mean", "2.5",
                     "--ref-sd", "0.5", "--ref-n", "10", "--json")
    assert rc == 0
    d = json.loads(out)
    for k in ("one_sample", "welch"):
        assert {"t", "df", "p"} <= set(d[k])
    t = (2.0 - 2.5) / (1.0 / math.sqrt(3))
    assert np.isclose(d["one_sample"]["t"], t)
    assert np.isclose(d["one_sample"]["p"], 2 * stats.t.sf(abs(t), 2))
    assert "verdict" in d


def test_ttest_with_margin(capsys):
    rc, out, _ = run(capsys, "stats", "ttest", "--sample", "27.57,27.25,26.83", "--ref-mean",
                     "28.30", "--ref-sd", "0.25", "--ref-n", "10", "--margin", "0.5", "--json")
    d = json.loads(out)
    assert rc == 0 and d["tost"]["equivalent"] is False


def test_ttest_bad_sample_exits_nonzero_without_output(capsys):
    rc, out, err = run(capsys, "stats", "ttest", "--sample", "1.0,abc", "--ref-mean", "2",
                       "--ref-sd", "1", "--ref-n", "5", "--json")
    assert rc == 2 and out == "" and "--sample" in err


def test_ttest_bad_reference_sd(capsys):
    rc, out, err = run(capsys, "stats", "ttest", "--sample", "1,2,3", "--ref-mean", "2",
                       "--ref-sd", "0", "--ref-n", "5")
    assert rc == 2 and out == "" and "ref_sd" in err


def test_text_output_has_verdict(capsys):
    rc, out, _ = run(capsys, "stats", "ttest", "--sample", "1,2,3", "--ref-mean", "2",
                     "--ref-sd", "1", "--ref-n", "5", "--margin", "2")
    assert rc == 0 and "TOST" in out and "Equivalence" in out


def test_real_entry_point_subprocess():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "demcal", "stats", "ttest", "--sample",
                        "1.0,2.0,3.0", "--ref-mean", "2", "--ref-sd", "1", "--ref-n", "4",
                        "--json"], capture_output=True, text=True)
    assert r.returncode == 0 and set(json.loads(r.stdout)) >= {"one_sample", "welch"}
    r = subprocess.run([sys.executable, "-m", "demcal", "stats", "ttest", "--sample", "1",
                        "--ref-mean", "2", "--ref-sd", "1", "--ref-n", "4", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "" and "sample" in r.stderr


def test_welch_subcommand(capsys):
    rc, out, _ = run(capsys, "stats", "welch", "--mean1", "27.2", "--sd1", "0.37", "--n1", "3",
                     "--mean2", "28.3", "--sd2", "0.25", "--n2", "10", "--margin", "0.5",
                     "--json")
    d = json.loads(out)
    v1, v2 = 0.37**2 / 3, 0.25**2 / 10
    assert rc == 0 and np.isclose(d["welch"]["t"], -1.1 / math.sqrt(v1 + v2))
    assert d["tost"]["equivalent"] is False
