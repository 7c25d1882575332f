import sys

from hyon.cli import main

sys.exit(main())
