import sys

from wind_ingest.cli import main

sys.exit(main())
