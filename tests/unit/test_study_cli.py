"""``demcal study`` CLI: bad input exits non-zero with nothing on stdout."""

from demcal.cli.main import main


def test_bad_margin(capsys, tmp_path):
    rc = main(["study", "reproduce", "--out", str(tmp_path), "--margin", "0", "--json"])
    out = capsys.readouterr()
    assert rc == 2 and out.out == "" and "--margin" in out.err


def test_no_figures_json(capsys, tmp_path):
    import json

    rc = main(["study", "reproduce", "--out", str(tmp_path), "--no-figures", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["n_compared"] > 50 and not (tmp_path / "figures").exists()
