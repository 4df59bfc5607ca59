"""``demcal lab`` CLI: JSON values against the formulas by hand."""

import json
import math

from hypothesis import given
from hypothesis import strategies as st

from demcal.cli.main import main


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_slip_json(capsys):
    rc, out, _ = run(capsys, "lab", "slip", "--angles", "26.3,26.5", "--json")
    d = json.loads(out)
    mean = (math.tan(math.radians(26.3)) + math.tan(math.radians(26.5))) / 2
    assert rc == 0 and math.isclose(d["mean"], mean) and d["n"] == 2


def test_roll_and_drop(capsys):
    rc, out, _ = run(capsys, "lab", "roll", "--theta", "5", "--slope", "20", "--distance",
                     "30", "--json")
    t = math.radians(5)
    assert rc == 0 and math.isclose(json.loads(out)["mean"],
                                    20 * math.sin(t) / (20 * math.cos(t) + 30))
    rc, out, err = run(capsys, "lab", "drop", "--drop", "50", "--rebound", "200")
    assert rc == 2 and out == "" and "swapped" in err


def test_grain_warns_on_bulk_density(capsys):
    rc, out, err = run(capsys, "lab", "grain", "--mass-1000", "39.8", "--length", "7.02",
                       "--width", "3.5", "--thickness", "3.12", "--particle-density", "870",
                       "--json")
    d = json.loads(out)
    assert rc == 0 and 985 < d["true_density_kg_m3"]["mean"] < 995
    assert "bulk density" in err


def test_alias_names(capsys):
    rc, out, _ = run(capsys, "lab", "static-friction", "--angles", "30", "--json")
    assert rc == 0 and math.isclose(json.loads(out)["mean"], math.tan(math.radians(30)))


# --------------------------------------------------------------------------- any text
@given(text=st.one_of(st.text(max_size=12),
                      st.lists(st.sampled_from(["30", "nan", "inf", "-inf", "1e400", "95",
                                                "0", "-3", "abc", "", " 45 "]),
                               min_size=1, max_size=4).map(",".join)),
       action=st.sampled_from(["slip", "drop", "roll"]))
def test_property_any_text_on_the_command_line_is_a_result_or_an_error_naming_the_flag(
        text, action):
    import contextlib
    import io

    args = {"slip": ["--angles", text],
            "drop": ["--drop", "100", "--rebound", text],
            "roll": ["--theta", "15", "--slope", text, "--distance", "3"]}[action]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(["lab", action, *args, "--json"])
        except SystemExit as e:  # argparse: a value that looks like an option
            rc = e.code
    if rc == 0:
        d = json.loads(out.getvalue())
        assert math.isfinite(d["mean"])
    else:
        assert rc == 2 and "Traceback" not in err.getvalue()
        assert (f"demcal lab: error: {args[-2]}:" in err.getvalue()
                or "demcal lab: error: --" in err.getvalue()
                or "usage:" in err.getvalue()), err.getvalue()
