import sys

from dwmr.cli import main

sys.exit(main())
