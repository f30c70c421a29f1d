import sys

from interval_planner.cli import main

sys.exit(main())
