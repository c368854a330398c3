"""``python -m zisvfm_lite.scenes.synthetic``: regenerate / check the bundled scenes, render a recipe."""
import sys

from .bundled import main

sys.exit(main())
