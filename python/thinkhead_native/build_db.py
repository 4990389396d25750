"""`python -m thinkhead_native.build_db`: build a motion database (see build.builder)."""

import sys

from .build.builder import main

if __name__ == "__main__":
    sys.exit(main())
