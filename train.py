#!/usr/bin/env python
"""Train the obstacle-walking policy: ``python train.py --help``."""

import sys

from mjx_biped.cli import main

if __name__ == "__main__":
    sys.exit(main())
