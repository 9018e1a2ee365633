import sys

from uavnav.cli import main

sys.exit(main())
