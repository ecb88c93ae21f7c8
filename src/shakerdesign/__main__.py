import sys

from shakerdesign.cli import main

sys.exit(main())
