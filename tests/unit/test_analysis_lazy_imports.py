"""Importing the statistics packages and their CLI modules stays cheap (ARCHITECTURE.md)."""

import subprocess
import sys


def test_no_heavy_imports_at_package_import():
    code = (
        "import sys\n"
        "import demcal.analysis, demcal.doe, demcal.lab, demcal.study, demcal.campaign\n"
        "import demcal.analysis.bayes, demcal.campaign.bayes\n"
        "import demcal.cli.doe, demcal.cli.stats, demcal.cli.study, demcal.cli.lab\n"
        "heavy = [m for m in ('statsmodels', 'matplotlib', 'numba', 'dask', 'sklearn')\n"
        "         if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
