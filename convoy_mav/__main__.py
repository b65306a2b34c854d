import sys

from convoy_mav.cli import main

sys.exit(main())
