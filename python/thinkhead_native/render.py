"""`python -m thinkhead_native.render --pictures DIR`: pictures of the rendered face."""

import sys

from .cli import main_guard
from .face.render.renderer import main

if __name__ == "__main__":
    sys.exit(main_guard(main)())
