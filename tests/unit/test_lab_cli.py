"""``demcal lab`` CLI: JSON values against the formulas by hand."""

import json
import math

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
