import sys

from demcal.cli.main import main

sys.exit(main())
